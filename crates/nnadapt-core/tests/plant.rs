//! Structural checks of the two-link arm (docs/method.md §1.1, §6).

use nnadapt_core::plant::{Plant, TwoLinkArm, TwoLinkParam, TwoLinkPlant};
use proptest::prelude::*;

fn arm() -> TwoLinkArm {
    TwoLinkArm::default()
}

fn mass(a: &TwoLinkArm, q: &[f64]) -> [f64; 4] {
    let mut m = [0.0; 4];
    a.mass_matrix(q, &mut m);
    m
}

fn kinetic(a: &TwoLinkArm, q: &[f64], qd: &[f64]) -> f64 {
    let m = mass(a, q);
    0.5 * (qd[0] * (m[0] * qd[0] + m[1] * qd[1]) + qd[1] * (m[2] * qd[0] + m[3] * qd[1]))
}

#[test]
fn mass_matrix_closed_forms() {
    // Reference: docs/method.md §1.1 with l1 = l2 = 1 m, m1 = m2 = 1 kg:
    // M = [[2, cos δ], [cos δ, 1]], δ = q1 − q2. Exact in floating point.
    assert_eq!(mass(&arm(), &[0.3, 0.3]), [2.0, 1.0, 1.0, 1.0]);
    let m = mass(&arm(), &[std::f64::consts::FRAC_PI_2, 0.0]);
    assert_eq!((m[0], m[3]), (2.0, 1.0));
    assert!(m[1].abs() < 1e-16 && m[2].abs() < 1e-16);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    #[test]
    fn mass_matrix_symmetric_positive_definite(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64, m2 in 0.1..5.0f64) {
        let a = TwoLinkArm { m2, ..arm() };
        let m = mass(&a, &[q1, q2]);
        prop_assert_eq!(m[1], m[2]);
        // 2 × 2 SPD: positive leading minors.
        prop_assert!(m[0] > 0.0);
        prop_assert!(m[0] * m[3] - m[1] * m[2] > 0.0);
    }

    /// c and g from the Lagrangian L = T − V by central differences:
    /// c = Ṁ(q) q̇ − ∂T/∂q, g = ∂V/∂q (Euler–Lagrange with τ on the right).
    #[test]
    fn bias_equals_lagrangian_derivatives(q1 in -4.0..4.0f64, q2 in -4.0..4.0f64, v1 in -5.0..5.0f64, v2 in -5.0..5.0f64) {
        let a = TwoLinkArm { m1: 1.3, m2: 0.7, l1: 0.9, l2: 1.1, gravity: 9.81 };
        let (q, qd) = ([q1, q2], [v1, v2]);
        let h = 1e-6;
        let mut mdot = [0.0; 4];
        let mut dt_dq = [0.0; 2];
        let mut dv_dq = [0.0; 2];
        for k in 0..2 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += h;
            qm[k] -= h;
            let (mp, mm) = (mass(&a, &qp), mass(&a, &qm));
            for j in 0..4 {
                mdot[j] += (mp[j] - mm[j]) / (2.0 * h) * qd[k];
            }
            dt_dq[k] = (kinetic(&a, &qp, &qd) - kinetic(&a, &qm, &qd)) / (2.0 * h);
            dv_dq[k] = (a.potential_energy(&qp) - a.potential_energy(&qm)) / (2.0 * h);
        }
        let mut bias = [0.0; 2];
        let mut grav = [0.0; 2];
        a.bias(&q, &qd, &mut bias);
        a.gravity_torques(&q, &mut grav);
        for i in 0..2 {
            let c_fd = mdot[2 * i] * qd[0] + mdot[2 * i + 1] * qd[1] - dt_dq[i];
            // Central differences: error O(h²)·|third derivative| plus rounding ~1e-10/h.
            prop_assert!((grav[i] - dv_dq[i]).abs() < 1e-6, "g{} = {} vs dV/dq = {}", i, grav[i], dv_dq[i]);
            prop_assert!((bias[i] - grav[i] - c_fd).abs() < 1e-6, "c{} = {} vs Lagrangian {}", i, bias[i] - grav[i], c_fd);
        }
    }
}

#[test]
fn coulomb_sign_of_zero_is_zero() {
    use nnadapt_core::plant::Term;
    let t = Term::Coulomb(nnadapt_core::plant::terms::Coeffs { coeff: vec![0.2, 0.1] });
    let mut out = [0.0; 2];
    t.add_into(0.0, &[0.0, 0.0], &[0.0, -3.0], &mut out);
    assert_eq!(out, [0.0, -0.1]);
}

/// The linear solve behind forward dynamics, checked against A x = b for
/// the 2 × 2 closed form and the general Cholesky path (n = 3, 5).
#[test]
fn spd_solve_matches_its_definition() {
    use nnadapt_core::plant::cholesky_solve_in_place;
    let mut s = 12345u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for n in [2usize, 3, 5] {
        for _ in 0..50 {
            let g: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
            // A = G Gᵀ + I is symmetric positive definite.
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| g[i * n + k] * g[j * n + k]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let (mut fact, mut x) = (a.clone(), b.clone());
            assert!(cholesky_solve_in_place(&mut fact, n, &mut x));
            for i in 0..n {
                let ax: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
                assert!((ax - b[i]).abs() < 1e-12, "n = {n}: residual {}", ax - b[i]);
            }
        }
    }
    let mut not_spd = [1.0, 2.0, 2.0, 1.0];
    assert!(!cholesky_solve_in_place(&mut not_spd, 2, &mut [1.0, 1.0]));
}

/// An event changes the plant's data, not its shared model, and is checked like the model.
#[test]
fn events_change_the_data_not_the_model() {
    let plant = TwoLinkPlant::build(arm(), vec![]).unwrap();
    let mut d = plant.make_data();
    plant.set_param(&mut d, TwoLinkParam::M2, 3.0).unwrap();
    let mut m = [0.0; 4];
    plant.mass_matrix(&mut d, &[0.3, 0.3], &mut m);
    // M = [[(m1+m2) l1², m2 l1 l2], [·, m2 l2²]] at δ = 0 with m2 = 3.
    assert_eq!(m, [4.0, 3.0, 3.0, 3.0]);
    assert_eq!(plant.arm.m2, 1.0);
    assert_eq!(plant.set_param(&mut d, TwoLinkParam::M1, -1.0).unwrap_err().to_string(), "m1: expected a finite value > 0, got -1");
}

/// The regressor times the base parameters is M a + C v + g, and C q̇ = c (Slotine–Li's requirement).
#[test]
fn regressor_reproduces_the_dynamics() {
    let a = TwoLinkArm { m1: 1.3, m2: 0.7, l1: 0.9, l2: 1.1, gravity: 9.81 };
    let p = a.base_params();
    let (q, qd) = ([0.4, -1.3], [0.7, -0.2]);
    let mut y = [0.0; 10];
    // v = q̇, a = 0: Y p = c + g.
    TwoLinkArm::regressor(&q, &qd, &qd, &[0.0, 0.0], &mut y);
    let mut bias = [0.0; 2];
    a.bias(&q, &qd, &mut bias);
    for i in 0..2 {
        let yp: f64 = (0..5).map(|k| y[5 * i + k] * p[k]).sum();
        assert!((yp - bias[i]).abs() < 1e-12, "row {i}: {yp} vs {}", bias[i]);
    }
    // v = 0, q̇ = 0, a = e_j: Y p = M e_j + g.
    let mut g = [0.0; 2];
    a.gravity_torques(&q, &mut g);
    let mm = mass(&a, &q);
    for j in 0..2 {
        let mut acc = [0.0; 2];
        acc[j] = 1.0;
        TwoLinkArm::regressor(&q, &[0.0, 0.0], &[0.0, 0.0], &acc, &mut y);
        for i in 0..2 {
            let yp: f64 = (0..5).map(|k| y[5 * i + k] * p[k]).sum();
            assert!((yp - (mm[2 * i + j] + g[i])).abs() < 1e-12);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

    /// Y(q, q̇, v, a) p = M(q) a + C(q, q̇) v + g(q) for any v ≠ q̇ (the term Slotine–Li needs),
    /// with C = m2 l1 l2 sin δ [[0, q̇2], [−q̇1, 0]]; and Ṁ − 2C is skew (Ṁ by central differences).
    #[test]
    fn regressor_with_any_v_and_skew_symmetry(q1 in -4.0..4.0f64, q2 in -4.0..4.0f64, w1 in -3.0..3.0f64, w2 in -3.0..3.0f64,
                                              v1 in -3.0..3.0f64, v2 in -3.0..3.0f64, a1 in -5.0..5.0f64, a2 in -5.0..5.0f64) {
        let a = TwoLinkArm { m1: 1.3, m2: 0.7, l1: 0.9, l2: 1.1, gravity: 9.81 };
        let (q, qd, v, acc) = ([q1, q2], [w1, w2], [v1, v2], [a1, a2]);
        let p = a.base_params();
        let mut y = [0.0; 10];
        TwoLinkArm::regressor(&q, &qd, &v, &acc, &mut y);
        let k = a.m2 * a.l1 * a.l2 * (q1 - q2).sin();
        let c = [0.0, k * w2, -k * w1, 0.0];
        let (m, mut g) = (mass(&a, &q), [0.0; 2]);
        a.gravity_torques(&q, &mut g);
        for i in 0..2 {
            let yp: f64 = (0..5).map(|j| y[5 * i + j] * p[j]).sum();
            let rhs = m[2 * i] * acc[0] + m[2 * i + 1] * acc[1] + c[2 * i] * v[0] + c[2 * i + 1] * v[1] + g[i];
            prop_assert!((yp - rhs).abs() < 1e-11, "row {}: {} vs {}", i, yp, rhs);
        }
        let h = 1e-6;
        let (mp, mm) = (mass(&a, &[q1 + h * w1, q2 + h * w2]), mass(&a, &[q1 - h * w1, q2 - h * w2]));
        let n: Vec<f64> = (0..4).map(|j| (mp[j] - mm[j]) / (2.0 * h) - 2.0 * c[j]).collect();
        prop_assert!((n[1] + n[2]).abs() < 1e-6 && n[0].abs() < 1e-6 && n[3].abs() < 1e-6, "Ṁ − 2C = {:?}", n);
    }
}
