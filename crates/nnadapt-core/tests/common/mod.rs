//! What several test files build.

use nnadapt_core::nn::{Axis, RbfBank};
use std::f64::consts::PI;

/// The paper's bank: x = [q1, q2, qd1, qd2]; f_i(q1, q2, qd_i), g_ii(q1, q2).
pub fn paper_bank(normalized: bool) -> RbfBank {
    let pos = Axis { min: -PI, max: PI, centres: 3, width: 2.0 * PI / 3.0 };
    let vel = Axis { min: -2.0 * PI, max: 2.0 * PI, centres: 3, width: 4.0 * PI / 3.0 };
    let nets = vec![
        vec![(0, pos.clone()), (1, pos.clone()), (2, vel.clone())],
        vec![(0, pos.clone()), (1, pos.clone()), (3, vel.clone())],
        vec![(0, pos.clone()), (1, pos.clone())],
        vec![(0, pos.clone()), (1, pos.clone())],
    ];
    RbfBank::build(&nets, normalized).unwrap()
}
