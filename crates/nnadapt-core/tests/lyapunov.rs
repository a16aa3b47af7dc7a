//! The Lyapunov equation (12).

use nalgebra::DMatrix;
use nnadapt_core::lyap::{residual, solve_lyapunov, spectral_abscissa};

#[test]
fn paper_gains_closed_form() {
    // Reference: docs/method.md §4 (K_i = [16, 8], Q_i = 100·I); P solved by hand from AᵀP + PA = −Q:
    //   −32·p12 = −100; 2·p12 − 16·p22 = −100; p11 − 8·p12 − 16·p22 = 0
    // giving P = [[131.25, 3.125], [3.125, 6.640625]], exact in binary floating point.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -16.0, -8.0]);
    let q = DMatrix::identity(2, 2) * 100.0;
    let p = solve_lyapunov(&a, &q).unwrap();
    let expect = [[131.25, 3.125], [3.125, 6.640625]];
    for i in 0..2 {
        for j in 0..2 {
            assert!((p[(i, j)] - expect[i][j]).abs() < 1e-12, "P[{i}{j}] = {}", p[(i, j)]);
        }
    }
}

/// Small deterministic generator (xorshift), so the test needs no seed file.
fn rng(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

#[test]
fn random_hurwitz_residual() {
    let mut s = 0x9E3779B97F4A7C15u64;
    for trial in 0..200 {
        let n = 2 + trial % 5;
        let m = DMatrix::from_fn(n, n, |_, _| rng(&mut s) * 3.0);
        // Shift the spectrum left of the imaginary axis by a random margin.
        let a = &m - DMatrix::identity(n, n) * (spectral_abscissa(&m) + 0.1 + rng(&mut s).abs());
        let b = DMatrix::from_fn(n, n, |_, _| rng(&mut s));
        let q = &b * b.transpose() + DMatrix::identity(n, n) * 0.5;
        let p = solve_lyapunov(&a, &q).unwrap();
        let r = residual(&a, &p, &q) / q.amax().max(1.0);
        assert!(r < 1e-10, "trial {trial} (n = {n}): residual {r:e}");
        assert!(p.clone().cholesky().is_some(), "P not positive definite");
    }
}

#[test]
fn non_hurwitz_rejected() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 16.0, -8.0]);
    let q = DMatrix::identity(2, 2);
    let e = solve_lyapunov(&a, &q).unwrap_err();
    assert!(e.message.contains("must be Hurwitz"), "{e}");
}
