//! # nnadapt-sim
//!
//! The simulator: one closed loop generic over [`Plant`](nnadapt_core::plant::Plant)
//! × [`Controller`](nnadapt_core::control::Controller) with one RK4, for the
//! paper's continuous loop and the sampled-data loop; timed events; the
//! scenario schema (serde, tables tagged by `kind`); metrics, traces and
//! parallel batches (rayon).
//!
//! ```
//! use nnadapt_sim::Scenario;
//! let sc = Scenario::from_toml("[sim]\nhorizon = 1.0\n[initial]\nq = [0.5, -0.5]\nqd = [2.0, 1.0]", &[], "demo").unwrap();
//! let exp = sc.build().unwrap();
//! let res = nnadapt_sim::run(&exp, false).unwrap();
//! assert!(res.metrics.bounds_held);
//! assert_eq!(res.metrics.rms_e.len(), 2);
//!
//! let pd = sc.with_overrides(&["controller={kind = \"pd\"}".to_string()]).unwrap();
//! assert!(nnadapt_sim::run(&pd.build().unwrap(), false).is_ok());
//! ```

pub mod actuators;
pub mod batch;
mod build;
pub mod cancel;
pub mod chain_load;
pub mod closed_loop;
pub mod de;
pub mod error;
pub mod event;
pub mod experiment;
pub mod external;
pub mod foreign;
pub mod input;
pub mod metrics;
pub mod pack;
pub mod mujoco;
pub mod plant_config;
pub mod plugin;
pub mod reference;
pub mod registry;
pub mod rk4;
pub mod scenario;
pub mod sensors;
pub mod step_check;
pub mod task_space;
pub mod torque_check;
pub mod stepper;
pub mod trace;
pub mod urdf;

pub use closed_loop::{run, RunResult};
pub use error::{ConfigError, Error, SimError};
pub use experiment::{AnyController, Event, Experiment, LoopKind, SimSettings};
pub use metrics::Metrics;
pub use scenario::{Resolved, Scenario};
pub use stepper::Stepper;
pub use trace::Trace;
