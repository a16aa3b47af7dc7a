//! Radial-basis-function networks with fixed centres and widths (docs/method.md §2).

pub mod rbf;

pub use rbf::{Axis, RbfBank, Signal};
