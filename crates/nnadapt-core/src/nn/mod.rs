//! Radial-basis-function networks with fixed centres and widths (SPEC §2).

pub mod rbf;

pub use rbf::{Axis, RbfBank, Signal};
