//! URDF → [`ChainDescription`], with urdf-rs. Errors name the file and the
//! element (`link 'panda_link3'`, `joint 'panda_joint2'`).

use nnadapt_core::plant::chain::spatial::rpy;
use nnadapt_core::plant::{ChainDescription, JointKind, JointLimits, LinkDescription};
use nnadapt_core::ConfigError;

/// Elements that say nothing about dynamics: dropped before parsing, so that
/// their own quirks (a mesh without a file name, the `<joint>` inside a
/// `<transmission>`) cannot spoil the kinematic tree.
const IGNORED: [&[u8]; 6] = [b"visual", b"collision", b"material", b"transmission", b"gazebo", b"sensor"];

/// The joint types of URDF; of these, revolute, continuous, prismatic and fixed make a serial arm.
const JOINT_TYPES: [&str; 7] = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "spherical"];

/// The deepest element nesting read. URDF needs 4 (robot, link, inertial, inertia); urdf-rs's parser
/// recurses once per level, so a file of 20,000 nested elements would overflow its stack (SIGSEGV).
pub const MAX_XML_DEPTH: usize = 256;

/// `text` without the [`IGNORED`] elements (at any depth), and every `<joint type>` checked; also
/// refused here, before any recursive parser: nesting past [`MAX_XML_DEPTH`] and a second root element.
pub fn without_ignored(text: &str) -> Result<String, String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut cuts = Vec::new();
    let mut open: Option<(usize, usize)> = None; // (start offset, nesting depth inside the dropped element)
    let (mut depth, mut root) = (0usize, None::<String>);
    loop {
        let before = reader.buffer_position() as usize;
        let ev = reader.read_event().map_err(|e| {
            let at = reader.error_position() as usize;
            format!("not a valid XML document at line {} (byte {at}): {e}", line_of(text, at))
        })?;
        let after = reader.buffer_position() as usize;
        if let Event::Start(e) | Event::Empty(e) = &ev {
            if depth == 0 {
                let name = describe(e);
                if let Some(first) = &root {
                    return Err(format!("two root elements, {first} and {name} (a URDF file holds one <robot>)"));
                }
                root = Some(name);
            }
        }
        match &ev {
            Event::Start(_) if depth == MAX_XML_DEPTH => {
                return Err(format!("elements nested more than {MAX_XML_DEPTH} deep (at byte {before}); a URDF needs 4"))
            }
            Event::Start(_) => depth += 1,
            Event::End(_) => depth = depth.saturating_sub(1),
            _ => {}
        }
        match (&ev, &mut open) {
            (Event::Eof, _) => break,
            (Event::Start(_), Some((_, depth))) => *depth += 1,
            (Event::End(_), Some((start, depth))) => {
                if *depth == 0 {
                    cuts.push((*start, after));
                    open = None;
                } else {
                    *depth -= 1;
                }
            }
            (Event::Start(e), None) if IGNORED.contains(&e.local_name().as_ref()) => open = Some((before, 0)),
            (Event::Empty(e), None) if IGNORED.contains(&e.local_name().as_ref()) => cuts.push((before, after)),
            (Event::Start(e) | Event::Empty(e), None) if e.local_name().as_ref() == b"joint" => {
                let attr = |key: &[u8]| {
                    e.attributes().flatten().find(|a| a.key.as_ref() == key).map(|a| String::from_utf8_lossy(&a.value).into_owned())
                };
                if let Some(kind) = attr(b"type") {
                    if !JOINT_TYPES.contains(&kind.as_str()) {
                        let name = attr(b"name").unwrap_or_default();
                        return Err(format!("joint '{name}' has the unknown type '{kind}' (a serial arm has revolute, continuous, prismatic and fixed joints)"));
                    }
                }
            }
            _ => {}
        }
    }
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for (a, b) in cuts {
        out.push_str(&text[at..a]);
        // The dropped element's line breaks kept: lines in messages are the file's.
        out.extend(std::iter::repeat_n('\n', text[a..b].matches('\n').count()));
        at = b;
    }
    out.push_str(&text[at..]);
    Ok(out)
}

/// The line (from 1) of a byte offset.
fn line_of(text: &str, at: usize) -> usize {
    1 + text.as_bytes()[..at.min(text.len())].iter().filter(|&&b| b == b'\n').count()
}

/// The first `<link>` or `<joint>` (children of the root) that urdf-rs refuses when read alone, as
/// `joint 'j' (line 12): missing field `xyz``: urdf-rs's own errors name a field, not where it is.
fn locate(text: &str) -> Option<String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let (mut depth, mut root, mut open) = (0usize, "", None::<(usize, String)>);
    let probe = |root: &str, start: usize, end: usize, what: String| -> Option<String> {
        let alone = format!("{root}{}</robot>", &text[start..end]);
        // (serde's "custom: " prefix says nothing to a reader of the file.)
        urdf_rs::read_from_string(&alone).err().map(|e| {
            let e = e.to_string();
            format!("{what} (line {}): {}", line_of(text, start), e.strip_prefix("custom: ").unwrap_or(&e))
        })
    };
    loop {
        let before = reader.buffer_position() as usize;
        let ev = reader.read_event().ok()?;
        let after = reader.buffer_position() as usize;
        let element = |e: &quick_xml::events::BytesStart| {
            let tag = e.local_name();
            (tag.as_ref() == b"link" || tag.as_ref() == b"joint").then(|| describe(e).replace(['<', '>'], "").replacen(" name=", " ", 1))
        };
        match &ev {
            Event::Eof => return None,
            Event::Start(e) if depth == 0 => {
                if e.name().as_ref() != b"robot" {
                    return None;
                }
                root = &text[before..after];
                depth = 1;
            }
            Event::Empty(e) if depth == 1 => {
                if let Some(found) = element(e).and_then(|what| probe(root, before, after, what)) {
                    return Some(found);
                }
            }
            Event::Start(e) => {
                if depth == 1 {
                    open = element(e).map(|what| (before, what));
                }
                depth += 1;
            }
            Event::End(_) => {
                depth = depth.saturating_sub(1);
                if depth == 1 {
                    if let Some(found) = open.take().and_then(|(start, what)| probe(root, start, after, what)) {
                        return Some(found);
                    }
                }
            }
            _ => {}
        }
    }
}

/// An element as a message shows it: `<robot name='a'>`.
fn describe(e: &quick_xml::events::BytesStart) -> String {
    let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    match e.attributes().flatten().find(|a| a.key.as_ref() == b"name") {
        Some(a) => format!("<{tag} name='{}'>", String::from_utf8_lossy(&a.value)),
        None => format!("<{tag}>"),
    }
}

/// The first name given twice, if any.
fn duplicate<'a>(names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut seen = std::collections::HashSet::new();
    names.into_iter().find(|n| !seen.insert(*n))
}

/// The links of a URDF document, each with the joint that attaches it to its parent.
pub fn parse(text: &str, file: &str) -> Result<ChainDescription, ConfigError> {
    let bad = |m: String| ConfigError::new("file", format!("{file}: {m}"));
    let text = without_ignored(text).map_err(bad)?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| match locate(&text) {
        Some(found) => bad(format!("not a valid URDF document: {found}")),
        None => bad(format!("not a valid URDF document: {e}")),
    })?;
    // Names are how joints are picked and links found: two of one name would make either one silently.
    if let Some(n) = duplicate(robot.links.iter().map(|l| l.name.as_str())) {
        return Err(bad(format!("two links are named '{n}' (names must be unique)")));
    }
    if let Some(n) = duplicate(robot.joints.iter().map(|j| j.name.as_str())) {
        return Err(bad(format!("two joints are named '{n}' (names must be unique)")));
    }
    // Checked as written: rotated into the link frame, an inf would turn into NaN (inf × 0).
    for l in &robot.links {
        let i = &l.inertial.inertia;
        if let Some((k, v)) = [("ixx", i.ixx), ("ixy", i.ixy), ("ixz", i.ixz), ("iyy", i.iyy), ("iyz", i.iyz), ("izz", i.izz)].into_iter().find(|(_, v)| !v.is_finite()) {
            return Err(bad(format!("link '{}', inertia {k}: expected a finite number, got {}", l.name, nnadapt_core::error::num(v))));
        }
    }
    let mut links: Vec<LinkDescription> = robot
        .links
        .iter()
        .map(|l| {
            let inertial = &l.inertial;
            let i = &inertial.inertia;
            // The inertia is given in the inertial frame (rpy): I_link = R I Rᵀ.
            let r = rpy(inertial.origin.rpy.0);
            let ic = r * nnadapt_core::plant::chain::spatial::M3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz) * r.transpose();
            LinkDescription {
                name: l.name.clone(),
                parent: String::new(),
                joint: String::new(),
                kind: JointKind::Fixed,
                axis: [0.0, 0.0, 1.0],
                xyz: [0.0; 3],
                rpy: [0.0; 3],
                mass: inertial.mass.value,
                com: inertial.origin.xyz.0,
                inertia: [ic[(0, 0)], ic[(0, 1)], ic[(0, 2)], ic[(1, 1)], ic[(1, 2)], ic[(2, 2)]],
                ..Default::default()
            }
        })
        .collect();
    for j in &robot.joints {
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            ref other => {
                return Err(bad(format!(
                    "joint '{}' is of type {other:?}; a serial arm has revolute, continuous, prismatic and fixed joints",
                    j.name
                )))
            }
        };
        let child = links.iter_mut().find(|l| l.name == j.child.link).ok_or_else(|| bad(format!("joint '{}': its child link '{}' is not defined", j.name, j.child.link)))?;
        if !child.parent.is_empty() {
            return Err(bad(format!("link '{}' is the child of two joints ('{}' and '{}'): a kinematic loop", child.name, child.joint, j.name)));
        }
        child.parent = j.parent.link.clone();
        child.joint = j.name.clone();
        child.kind = kind;
        child.axis = j.axis.xyz.0;
        child.xyz = j.origin.xyz.0;
        child.rpy = j.origin.rpy.0;
        // <limit effort velocity lower upper>: effort and velocity 0 (urdf-rs's default when
        // absent) mean none; a continuous joint has no position limits.
        let l = &j.limit;
        let some = |v: f64| (v > 0.0 && v.is_finite()).then_some(v);
        let positional = kind != JointKind::Fixed && !matches!(j.joint_type, urdf_rs::JointType::Continuous) && l.lower < l.upper;
        child.limits = JointLimits {
            effort: some(l.effort),
            velocity: some(l.velocity),
            lower: positional.then_some(l.lower),
            upper: positional.then_some(l.upper),
        };
    }
    Ok(ChainDescription { links })
}

/// A [`ChainModel`](nnadapt_core::plant::ChainModel) error in the URDF's words.
pub fn in_file_terms(e: ConfigError, desc: &ChainDescription, file: &str) -> ConfigError {
    // Paths are `links[k] (name).field` for a link's own numbers and joint.
    let msg = match e.path.strip_prefix("links[").and_then(|r| r.split_once(']')) {
        Some((k, rest)) => {
            let field = rest.rsplit('.').next().unwrap_or("");
            let link = k.parse::<usize>().ok().and_then(|k| desc.links.get(k));
            match link {
                Some(l) if ["parent", "axis", "xyz", "rpy"].contains(&field) => format!("joint '{}' (of link '{}'), {field}: {}", l.joint, l.name, e.message),
                Some(l) => format!("link '{}', {}: {}", l.name, if field == "com" { "inertial origin" } else { field }, e.message),
                None => e.to_string(),
            }
        }
        None => e.to_string(),
    };
    ConfigError::new("file", format!("{file}: {msg}"))
}
