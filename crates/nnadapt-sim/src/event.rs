//! A timed change of a plant parameter (the payload change); the loop applies it at a step boundary.

/// A plant parameter step: `param` becomes `value` at the first step boundary at or after `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event<P> {
    pub t: f64,
    pub param: P,
    pub value: f64,
}
