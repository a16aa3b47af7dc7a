//! Any serial (or tree-shaped) arm of revolute and prismatic joints:
//! Featherstone's recursive algorithms on a model/data split.
//!
//! [`ChainModel`] is built once from a [`ChainDescription`] (what URDF and
//! MJCF loaders produce): links attached by fixed joints, and moving joints
//! that are not actuated (locked at `locked_q`), are merged into the moving
//! body that carries them, so the model holds one body per actuated joint.
//! [`ChainData`] holds every buffer and the current inertias (a payload
//! event changes the data, never the model); no algorithm allocates.
//!
//! - [`ChainModel::rnea`]: inverse dynamics M q̈ + c + g (`rnea.rs`)
//! - [`ChainModel::crba`]: the mass matrix M(q) (`crba.rs`)
//! - [`ChainModel::aba`]: forward dynamics in O(n) (`aba.rs`)
//! - [`ChainModel::regressor`]: Y with Y π = M a + C(q, q̇) v + g, π the
//!   ten inertial parameters per body (`regressor.rs`)
//! - [`ChainModel::forward_kinematics`], [`ChainModel::frame_jacobian`],
//!   [`ChainModel::frame_acceleration_bias`]: frames (`kinematics.rs`)

mod aba;
mod crba;
pub mod description;
mod kinematics;
mod regressor;
mod rnea;
pub mod spatial;

use std::sync::Arc;

pub use description::{ChainDescription, JointKind, JointLimits, LinkDescription};
pub use kinematics::FrameAxes;
use spatial::{axis_angle, m3_r, v3_r, Inertia6, RigidInertia, SpatialReal, Sv, Xform, M3, V3};
use crate::fastmath::Elementary;

use super::{Plant, Term};
use crate::error::{num, ConfigError};

/// How a chain is cut from its description.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChainOptions {
    /// The actuated joints, by name; `None` = every revolute and prismatic joint.
    pub joints: Option<Vec<String>>,
    /// Positions of the moving joints left out of `joints` (default 0).
    pub locked_q: Vec<(String, f64)>,
    /// Gravity in the root link's frame \[m/s²\].
    pub gravity: [f64; 3],
}

/// A link's place in the merged model: the body that carries it (`None`:
/// the fixed base) and the transform from that body's frame to the link's.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    pub link: String,
    pub body: Option<usize>,
    pub x: Xform,
    /// The site of the parent link (`None` for the root).
    pub parent: Option<usize>,
}

/// A kinematic tree with one body per actuated joint; parents come first.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainModel {
    pub joint_names: Vec<String>,
    /// The link moved by each joint.
    pub link_names: Vec<String>,
    /// `parent[i] < i`, or `usize::MAX` for a body on the fixed base.
    pub parent: Vec<usize>,
    /// Parent body frame → joint frame at q = 0.
    pub tree: Vec<Xform>,
    pub axis: Vec<V3>,
    /// k where `axis[i]` is e_k exactly (`spatial::unit_axis`): set by `build` from `axis`.
    unit_axis: Vec<Option<usize>>,
    pub prismatic: Vec<bool>,
    /// Each body's inertia (everything merged into it), about its frame's origin.
    pub inertia: Vec<RigidInertia>,
    /// The base's spatial acceleration that stands for gravity: (0, −g).
    pub a0: Sv,
    /// Every link of the description (payload sites).
    pub sites: Vec<Site>,
    /// Each actuated joint's limits.
    pub limits: Vec<JointLimits>,
}

pub const ROOT: usize = usize::MAX;

/// Most links a description may have (the largest robots have a few hundred; Slotine–Li's
/// regressor is nq × 10 nq).
pub const MAX_LINKS: usize = 1000;

/// Buffers of the recursive algorithms, and the current inertias; R: f64, or trajectories
/// in lanes for the articulated-body algorithm (`ChainModel::aba_r`).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainData<R = f64> {
    /// The bodies' inertias now (the model's plus payloads).
    pub inertia: Vec<RigidInertia<R>>,
    x: Vec<Xform<R>>,
    v: Vec<Sv<R>>,
    a: Vec<Sv<R>>,
    f: Vec<Sv<R>>,
    c: Vec<Sv<R>>,
    /// The articulated-body algorithm's per body: pose (rotation, origin from the first joint's
    /// origin) and joint motion subspace, in world coordinates.
    world: Vec<(M3<R>, V3<R>)>,
    s: Vec<Sv<R>>,
    ia: Vec<Inertia6<R>>,
    pa: Vec<Sv<R>>,
    u6: Vec<Sv<R>>,
    /// Per body, 1 / D_i of the articulated-body algorithm.
    d_inv: Vec<R>,
    uu: Vec<R>,
    /// (nq) forward dynamics' effective torque.
    tau: Vec<R>,
    /// Per body, the 10 columns of its force regressor (6 × 10).
    k: Vec<[Sv<R>; 10]>,
    /// Per body, world pose (rotation, origin), velocity (ω, ṗ) and its rate at q̈ = 0.
    pose: Vec<(M3<R>, V3<R>)>,
    vel: Vec<(V3<R>, V3<R>)>,
    acc: Vec<(V3<R>, V3<R>)>,
}

impl ChainModel {
    /// Merges fixed and locked joints, checks the tree. Errors name the link
    /// (`links[3]` or the key of `options`).
    pub fn build(desc: &ChainDescription, options: &ChainOptions) -> Result<Self, ConfigError> {
        let links = &desc.links;
        let n = links.len();
        if n == 0 {
            return Err(ConfigError::new("links", "expected at least one link"));
        }
        if n > MAX_LINKS {
            return Err(ConfigError::new("links", format!("{n} links, more than the {MAX_LINKS} a chain may have")));
        }
        let at = |k: usize| format!("links[{k}] ({})", links[k].name);
        let mut index = std::collections::HashMap::new();
        for (k, l) in links.iter().enumerate() {
            l.validate().map_err(|e| e.within(&at(k)))?;
            if l.name.is_empty() {
                return Err(ConfigError::new(format!("links[{k}].name"), "expected a non-empty name"));
            }
            if index.insert(l.name.as_str(), k).is_some() {
                return Err(ConfigError::new(format!("{}.name", at(k)), "this link name appears twice"));
            }
        }
        let mut parent = vec![ROOT; n];
        let mut roots = Vec::new();
        for (k, l) in links.iter().enumerate() {
            if l.parent.is_empty() {
                roots.push(k);
            } else {
                parent[k] = *index.get(l.parent.as_str()).ok_or_else(|| {
                    ConfigError::new(format!("{}.parent", at(k)), format!("no link is named '{}'", l.parent))
                })?;
            }
        }
        let root = match roots[..] {
            [r] => r,
            [] => {
                // Every link has a parent: follow parents from the first link until one repeats.
                let (mut k, mut seen) = (0, vec![false; n]);
                while !seen[k] {
                    seen[k] = true;
                    k = parent[k];
                }
                let (start, mut cycle) = (k, vec![links[k].name.as_str()]);
                k = parent[k];
                while k != start {
                    cycle.push(links[k].name.as_str());
                    k = parent[k];
                }
                return Err(ConfigError::new("links", format!("every link has a parent: links {} form a loop (a serial arm needs one root link)", cycle.join(" <- "))));
            }
            _ => {
                let names: Vec<_> = roots.iter().map(|&k| links[k].name.as_str()).collect();
                return Err(ConfigError::new("links", format!("expected one root link (without parent), found {}: {}", roots.len(), names.join(", "))));
            }
        };
        // Depth-first order from the root, children in file order; links not reached are on a loop.
        let mut children = vec![Vec::new(); n];
        for k in 0..n {
            if parent[k] != ROOT {
                children[parent[k]].push(k);
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack = vec![root];
        while let Some(k) = stack.pop() {
            order.push(k);
            stack.extend(children[k].iter().rev());
        }
        if order.len() != n {
            let k = (0..n).find(|k| !order.contains(k)).unwrap_or(0);
            return Err(ConfigError::new(format!("{}.parent", at(k)), "this link is on a loop of parents (a kinematic loop is not a serial arm)"));
        }

        let moving = |k: usize| k != root && links[k].kind != JointKind::Fixed;
        let actuated: Vec<bool> = match &options.joints {
            None => (0..n).map(moving).collect(),
            Some(names) => {
                let mut act = vec![false; n];
                for (j, name) in names.iter().enumerate() {
                    let k = (0..n).find(|&k| k != root && links[k].joint == *name).ok_or_else(|| {
                        let known: Vec<_> = (0..n).filter(|&k| moving(k)).map(|k| links[k].joint.as_str()).collect();
                        ConfigError::new(format!("joints[{j}]"), format!("no joint is named '{name}' (moving joints: {})", known.join(", ")))
                    })?;
                    if !moving(k) {
                        return Err(ConfigError::new(format!("joints[{j}]"), format!("joint '{name}' is fixed; only revolute and prismatic joints can be actuated")));
                    }
                    if act[k] {
                        return Err(ConfigError::new(format!("joints[{j}]"), format!("joint '{name}' is listed twice")));
                    }
                    act[k] = true;
                }
                act
            }
        };
        let mut locked = vec![0.0; n];
        for (name, value) in &options.locked_q {
            let k = (0..n).find(|&k| k != root && links[k].joint == *name && moving(k)).ok_or_else(|| {
                ConfigError::new(format!("locked_q.{name}"), "no revolute or prismatic joint has this name")
            })?;
            if actuated[k] {
                return Err(ConfigError::new(format!("locked_q.{name}"), "this joint is actuated (listed in joints); it cannot be locked"));
            }
            if !value.is_finite() {
                return Err(ConfigError::new(format!("locked_q.{name}"), format!("expected a finite position, got {}", num(*value))));
            }
            locked[k] = *value;
        }
        if !actuated.iter().any(|&a| a) {
            return Err(ConfigError::new("joints", "no joint is actuated: the arm has no revolute or prismatic joint"));
        }

        let mut m = ChainModel {
            joint_names: Vec::new(),
            link_names: Vec::new(),
            parent: Vec::new(),
            tree: Vec::new(),
            axis: Vec::new(),
            unit_axis: Vec::new(),
            prismatic: Vec::new(),
            inertia: Vec::new(),
            a0: Sv::new(V3::zeros(), -V3::from(options.gravity)),
            sites: Vec::new(),
            limits: Vec::new(),
        };
        let mut site_of = vec![(None::<usize>, Xform::IDENTITY); n];
        let mut site_index = vec![0usize; n];
        for &k in &order {
            let l = &links[k];
            if k != root {
                let (carrier, xp) = site_of[parent[k]];
                let origin = xp.then(&Xform::from_pose(&l.rotation(), &V3::from(l.xyz)));
                // (A fixed joint's axis is meaningless and may be zero: never normalised.)
                // Scaled by its largest component first: an axis of 1e200s would overflow its length to inf.
                let axis = if l.kind == JointKind::Fixed { V3::z() } else { (V3::from(l.axis) / V3::from(l.axis).amax()).normalize() };
                site_of[k] = if actuated[k] {
                    m.joint_names.push(l.joint.clone());
                    m.link_names.push(l.name.clone());
                    m.limits.push(l.limits);
                    m.parent.push(carrier.unwrap_or(ROOT));
                    m.tree.push(origin);
                    m.axis.push(axis);
                    m.unit_axis.push(spatial::unit_axis(&axis));
                    m.prismatic.push(l.kind == JointKind::Prismatic);
                    m.inertia.push(RigidInertia::ZERO);
                    (Some(m.tree.len() - 1), Xform::IDENTITY)
                } else if l.kind == JointKind::Fixed {
                    (carrier, origin)
                } else {
                    let motion = joint_motion(l.kind == JointKind::Prismatic, &axis, locked[k]);
                    (carrier, origin.then(&motion))
                };
            }
            let (carrier, x) = site_of[k];
            let [ixx, ixy, ixz, iyy, iyz, izz] = l.inertia;
            let ic = M3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
            if let Some(b) = carrier {
                l.check_inertia().map_err(|e| e.within(&at(k)))?;
                let own = RigidInertia::from_com(l.mass, &V3::from(l.com), &ic);
                m.inertia[b] = m.inertia[b].add(&own.to_parent(&x));
            }
            site_index[k] = m.sites.len();
            let parent_site = (k != root).then(|| site_index[parent[k]]);
            m.sites.push(Site { link: l.name.clone(), body: carrier, x, parent: parent_site });
        }
        // A body that carries nothing and has nothing beyond it makes M singular.
        let mut d = m.make_data();
        let nq = m.nq();
        let mut mm = vec![0.0; nq * nq];
        m.crba(&mut d, &vec![0.0; nq], &mut mm);
        let mut b = vec![1.0; nq];
        if !super::cholesky_solve_in_place(&mut mm, nq, &mut b) || b.iter().any(|x| !x.is_finite()) {
            // Every joint that moves nothing, named at once: the advice for one alone (lock it)
            // would only move the error to the next (a file without inertias has many).
            let empty: Vec<usize> = (0..nq).filter(|&i| m.subtree_mass(i) <= 0.0).collect();
            let why = if empty.is_empty() {
                "two joints move the same inertia the same way (or an inertia is degenerate)".to_string()
            } else {
                let list = |v: Vec<&str>| v.iter().map(|s| format!("'{s}'")).collect::<Vec<_>>().join(", ");
                let joints = list(empty.iter().map(|&i| m.joint_names[i].as_str()).collect());
                let links = list(m.sites.iter().filter(|s| s.body.is_some_and(|b| empty.contains(&b))).map(|s| s.link.as_str()).collect());
                let (joint, moves) = if empty.len() == 1 { ("joint", "moves") } else { ("joints", "move") };
                let give = "give those links a mass and an inertia (in a URDF, an <inertial> with <mass> and <inertia>)";
                let or_fix = if empty.len() < nq { format!(", or make those {joint} fixed (or leave {joints} out of joints)") } else { String::new() };
                format!("{joint} {joints} {moves} no mass or inertia (the links {links} have none): {give}{or_fix}")
            };
            return Err(ConfigError::new("links", format!("the mass matrix is not positive definite at q = 0: {why}")));
        }
        Ok(m)
    }

    pub fn nq(&self) -> usize {
        self.tree.len()
    }

    fn subtree_mass(&self, i: usize) -> f64 {
        let i0 = &self.inertia[i];
        let own = i0.m + i0.i.trace();
        own + (i + 1..self.nq()).filter(|&j| self.parent[j] == i).map(|j| self.subtree_mass(j)).sum::<f64>()
    }

    pub fn make_data(&self) -> ChainData {
        self.make_data_r()
    }

    /// [`Self::make_data`] for R values (each lane the model's inertias).
    pub fn make_data_r<R: SpatialReal>(&self) -> ChainData<R> {
        let n = self.nq();
        let (zero, z3) = (R::splat(0.0), V3::zeros());
        ChainData {
            inertia: self.inertia.iter().map(|i| RigidInertia { m: R::splat(i.m), h: v3_r(&i.h), i: m3_r(&i.i) }).collect(),
            x: vec![Xform { e: M3::identity(), r: z3 }; n],
            v: vec![Sv::zero(); n],
            a: vec![Sv::zero(); n],
            f: vec![Sv::zero(); n],
            c: vec![Sv::zero(); n],
            world: vec![(M3::identity(), z3); n],
            s: vec![Sv::zero(); n],
            ia: vec![Inertia6::default(); n],
            pa: vec![Sv::zero(); n],
            u6: vec![Sv::zero(); n],
            d_inv: vec![zero; n],
            uu: vec![zero; n],
            tau: vec![zero; n],
            k: vec![[Sv::zero(); 10]; n],
            pose: vec![(M3::identity(), z3); n],
            vel: vec![(z3, z3); n],
            acc: vec![(z3, z3); n],
        }
    }

    /// The motion subspace of joint i, S_i (a unit axis, angular or linear).
    #[inline(always)]
    fn s(&self, i: usize) -> Sv {
        if self.prismatic[i] {
            Sv::new(V3::zeros(), self.axis[i])
        } else {
            Sv::new(self.axis[i], V3::zeros())
        }
    }

    /// Parent → body transforms at q into `d.x`.
    #[inline(always)]
    fn kinematics<R: SpatialReal + Elementary>(&self, d: &mut ChainData<R>, q: &[R]) {
        let n = self.nq();
        // Four joints' sines and cosines per call (one vector pass, not n calls of libm).
        for i0 in (0..n).step_by(4) {
            let m = (n - i0).min(4);
            let mut angles = [R::splat(0.0); 4];
            angles[..m].copy_from_slice(&q[i0..i0 + m]);
            let (sn, cs) = R::sin_cos4_of(angles, m);
            for j in 0..m {
                let i = i0 + j;
                let t = &self.tree[i];
                let (e, r) = (m3_r::<R>(&t.e), v3_r::<R>(&t.r));
                d.x[i] = if self.prismatic[i] {
                    Xform { e, r: r + spatial::tmv(&e, &(v3_r::<R>(&self.axis[i]) * q[i])) }
                } else {
                    Xform { e: joint_rotation_t(&self.axis[i], self.unit_axis[i], sn[j], cs[j], &e), r }
                };
            }
        }
    }

    /// Where a payload on `link` at `com` (link frame) sits: the carrying body and the point in its frame.
    pub fn payload_site(&self, link: &str, com: [f64; 3]) -> Result<(usize, [f64; 3]), String> {
        let s = self.sites.iter().find(|s| s.link == link).ok_or_else(|| {
            let names: Vec<_> = self.sites.iter().map(|s| s.link.as_str()).collect();
            format!("no link is named '{link}' (links: {})", names.join(", "))
        })?;
        let Some(b) = s.body else {
            return Err(format!("link '{link}' is fixed to the base: a payload there moves nothing"));
        };
        // The point in the link's frame, seen in the carrier's: p = r + Eᵀ c.
        let p = s.x.r + s.x.rot() * V3::from(com);
        Ok((b, [p.x, p.y, p.z]))
    }

    /// Kinetic plus potential energy of the bodies at the data's inertias.
    pub fn energy(&self, d: &mut ChainData, q: &[f64], qd: &[f64]) -> f64 {
        let n = self.nq();
        self.forward_kinematics(d, q);
        let g = -self.a0.lin;
        let mut e = 0.0;
        for i in 0..n {
            let vp = match self.parent[i] {
                ROOT => Sv::ZERO,
                p => d.v[p],
            };
            let v = d.x[i].apply_motion(&vp) + self.s(i).scale(qd[i]);
            d.v[i] = v;
            let inertia = &d.inertia[i];
            e += 0.5 * v.dot(&inertia.mul(&v));
            let (rot, pos) = d.pose[i];
            e -= g.dot(&(pos * inertia.m + rot * inertia.h));
        }
        e
    }
}

/// R(a, q)ᵀ E for the rotation R = c I + s [a]× + (1 − c) a aᵀ about the unit
/// axis a (Rodrigues, with [a]×² = a aᵀ − I): column by column,
/// c e − s (a × e) + (1 − c)(a · e) a — a third of the products of forming R.
/// For a = e_k (most arms' joints: the Panda's are all z) the products by a's zeros and one are
/// left out: the same values, to the sign of a zero (`unit_axis`).
#[inline(always)]
fn joint_rotation_t<R: SpatialReal>(axis: &V3, unit: Option<usize>, s: R, c: R, e: &M3<R>) -> M3<R> {
    match unit {
        Some(0) => return about_unit::<R, 0>(s, c, e),
        Some(1) => return about_unit::<R, 1>(s, c, e),
        Some(2) => return about_unit::<R, 2>(s, c, e),
        _ => {}
    }
    let mut out = M3::zeros();
    let a = v3_r::<R>(axis);
    for j in 0..3 {
        let col = e.column(j).into_owned();
        out.set_column(j, &(col * c - a.cross(&col) * s + a * ((R::splat(1.0) - c) * a.dot(&col))));
    }
    out
}

/// [`joint_rotation_t`] for a = e_K: c e − s (e_K × e) + (1 − c) e_K e_K, written out (K a constant,
/// so that the matrix stays in registers).
#[inline(always)]
fn about_unit<R: SpatialReal, const K: usize>(s: R, c: R, e: &M3<R>) -> M3<R> {
    let (k1, k2) = ((K + 1) % 3, (K + 2) % 3);
    let mut out = M3::zeros();
    for j in 0..3 {
        let col = e.column(j);
        out[(K, j)] = col[K] * c + (R::splat(1.0) - c) * col[K];
        out[(k1, j)] = col[k1] * c + col[k2] * s;
        out[(k2, j)] = col[k2] * c - col[k1] * s;
    }
    out
}

/// The joint's own motion at position `q`: rotation about or translation along `axis`.
fn joint_motion(prismatic: bool, axis: &V3, q: f64) -> Xform {
    if prismatic {
        Xform::from_pose(&M3::identity(), &(axis * q))
    } else {
        Xform::from_pose(&axis_angle(axis, q), &V3::zeros())
    }
}

/// A parameter of a chain that a timed event may change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChainParam {
    /// A point mass (the event's value, kg) at `com` in body `body`'s frame,
    /// replacing any earlier payload on that body.
    Payload { body: usize, com: [f64; 3] },
}

/// The complete plant of eq. (1) for a chain: the model plus the unmodelled terms.
#[derive(Debug, Clone)]
pub struct ChainPlant {
    pub model: Arc<ChainModel>,
    pub terms: Vec<Term>,
}

impl ChainPlant {
    pub fn build(model: Arc<ChainModel>, mut terms: Vec<Term>) -> Result<Self, ConfigError> {
        for (k, t) in terms.iter_mut().enumerate() {
            t.validate(model.nq()).map_err(|e| e.within(&format!("terms[{k}]")))?;
        }
        Ok(Self { model, terms })
    }
}

impl Plant for ChainPlant {
    type Data = ChainData;
    type Param = ChainParam;

    fn nq(&self) -> usize {
        self.model.nq()
    }
    fn joint_names(&self) -> Vec<String> {
        self.model.joint_names.clone()
    }
    fn rigid(&self) -> Self {
        Self { model: self.model.clone(), terms: Vec::new() }
    }
    fn make_data(&self) -> ChainData {
        self.model.make_data()
    }
    fn set_param(&self, d: &mut ChainData, p: ChainParam, value: f64) -> Result<(), ConfigError> {
        let ChainParam::Payload { body, com } = p;
        if !(value.is_finite() && value >= 0.0) {
            return Err(ConfigError::new("mass", format!("expected a finite payload mass >= 0, got {}", num(value))));
        }
        d.inertia[body] = self.model.inertia[body].add(&RigidInertia::point(value, &V3::from(com)));
        Ok(())
    }
    fn mass_matrix(&self, d: &mut ChainData, q: &[f64], m: &mut [f64]) {
        self.model.crba(d, q, m);
    }
    fn bias(&self, d: &mut ChainData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        self.model.rnea(d, q, qd, None, true, out);
    }
    fn gravity(&self, d: &mut ChainData, q: &[f64], out: &mut [f64]) {
        self.model.gravity(d, q, out);
    }
    #[inline(always)]
    fn forward_dynamics(&self, d: &mut ChainData, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        let mut tau = std::mem::take(&mut d.tau);
        tau.fill(0.0);
        for term in &self.terms {
            term.add_into(t, q, qd, &mut tau);
        }
        for i in 0..tau.len() {
            tau[i] = u[i] - tau[i];
        }
        let ok = self.model.aba(d, q, qd, &tau, qdd);
        d.tau = tau;
        ok
    }
    fn energy(&self, d: &mut ChainData, q: &[f64], qd: &[f64]) -> f64 {
        self.model.energy(d, q, qd)
    }
}

#[cfg(test)]
mod unit_axis_tests {
    use super::*;

    /// About e_k, the short form of R(a, q)ᵀ E gives the general form's values (== holds ±0 equal:
    /// only a zero's sign may differ), and R e_k is R's column k, for rotations and angles drawn.
    #[test]
    fn short_forms_about_frame_axes_give_the_general_values() {
        let mut seed = 0x2545F4914F6CDD1Du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        };
        for _ in 0..2000 {
            let e = spatial::rpy([next(), next(), next()]);
            let (s, c) = next().sin_cos();
            for k in 0..3 {
                let a = V3::from_fn(|r, _| if r == k { 1.0 } else { 0.0 });
                assert_eq!(spatial::unit_axis(&a), Some(k));
                assert_eq!(joint_rotation_t(&a, Some(k), s, c, &e), joint_rotation_t(&a, None, s, c, &e), "axis e_{k}");
                assert_eq!(spatial::mv(&e, &a), e.column(k).into_owned(), "R e_{k}");
            }
        }
        assert_eq!(spatial::unit_axis(&V3::new(0.0, 0.0, -1.0)), None);
        assert_eq!(spatial::unit_axis(&V3::new(1e-17, 0.0, 1.0)), None);
    }
}
