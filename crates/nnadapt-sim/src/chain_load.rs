//! `[plant]` → the rigid model: the two-link arm, or a chain read from a
//! URDF file, a bundled model or inline links, cut to its actuated joints.

use std::path::Path;
use std::sync::Arc;

use nnadapt_core::plant::RigidModel;
use nnadapt_core::plant::{ChainDescription, ChainModel, ChainOptions};
use nnadapt_core::ConfigError;

use crate::plant_config::PlantConfig;

/// Models shipped with nnadapt: (name, format, text). Panda and UR5 are from
/// example-robot-data (BSD-3-Clause; meshes dropped, inertias kept), the
/// paper's arm is ours (models/README.md).
pub const BUNDLED: [(&str, &str, &str); 4] = [
    ("panda", "urdf", include_str!("../models/panda.urdf")),
    ("ur5", "urdf", include_str!("../models/ur5.urdf")),
    ("two_link", "urdf", include_str!("../models/two_link.urdf")),
    ("two_link", "mjcf", include_str!("../models/two_link.xml")),
];

/// Largest model file read (64 MiB).
pub const MAX_FILE_BYTES: u64 = crate::input::MAX_INPUT_BYTES;

/// A bundled model's text, if `name` is one (a name has no `.` or path separator).
pub fn bundled(name: &str, format: &str) -> Option<&'static str> {
    BUNDLED.iter().find(|(n, f, _)| *n == name && *f == format).map(|(_, _, t)| *t)
}

/// The text of `file` (a path or a bundled name) and how messages should name it.
pub fn read_model_file(file: &str, format: &str) -> Result<(String, String), ConfigError> {
    if let Some(text) = bundled(file, format) {
        return Ok((text.to_string(), format!("bundled model '{file}'")));
    }
    if !file.contains(['.', '/', '\\']) {
        let names: Vec<_> = BUNDLED.iter().filter(|b| b.1 == format).map(|b| b.0).collect();
        return Err(ConfigError::new("file", format!("'{file}' is neither a file path nor a bundled {format} model ({})", names.join(", "))));
    }
    // Through the one input opener: a FIFO, a device or a loop is refused before anything is read.
    let text = crate::input::read_input(Path::new(file), MAX_FILE_BYTES).map_err(|why| ConfigError::new("file", format!("{file}: {why}")))?;
    Ok((text, file.to_string()))
}

/// The rigid arm a scenario's `[plant]` describes.
pub fn rigid_model(p: &PlantConfig) -> Result<RigidModel, ConfigError> {
    let (desc, options, file) = match p {
        PlantConfig::TwoLink(a) => return Ok(RigidModel::TwoLink(*a)),
        PlantConfig::Mjcf(_) => {
            return Err(ConfigError::new("model", "MJCF files are read by the Python package (nnadapt with mujoco installed), which turns them into model = \"chain\""))
        }
        PlantConfig::Urdf(f) => {
            let (text, name) = read_model_file(&f.file, "urdf")?;
            let desc = crate::urdf::parse(&text, &name)?;
            (desc, ChainOptions { joints: f.joints.clone(), locked_q: f.locked_q.clone().into_iter().collect(), gravity: f.gravity() }, Some(name))
        }
        PlantConfig::Chain(c) => (
            ChainDescription { links: c.links.clone() },
            ChainOptions { joints: c.joints.clone(), locked_q: c.locked_q.clone().into_iter().collect(), gravity: c.gravity },
            (!c.source.is_empty()).then(|| c.source.clone()),
        ),
    };
    if let Some(x) = options.gravity.iter().find(|x| !x.is_finite()) {
        return Err(ConfigError::new("gravity", format!("expected a finite vector, got {x}")));
    }
    let model = ChainModel::build(&desc, &options).map_err(|e| match (&file, e.path.starts_with("links")) {
        (Some(f), true) => crate::urdf::in_file_terms(e, &desc, f),
        _ => e,
    })?;
    Ok(RigidModel::Chain(Arc::new(model)))
}
