//! Identities of the recursive algorithms on random trees of 2 … 32 bodies:
//! M symmetric positive definite and equal to RNEA's columns, ABA(RNEA(q̈)) = q̈,
//! Y π = RNEA, C q̇ = c and Ṁ − 2C skew, energy conserved by the passive chain,
//! merging of fixed and locked joints, and the errors of bad trees.

use nnadapt_core::plant::{ChainData, ChainDescription, ChainModel, ChainOptions, ChainParam, ChainPlant, JointKind, LinkDescription, Plant};
use std::sync::Arc;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn v3(&mut self, s: f64) -> [f64; 3] {
        [self.uniform(-s, s), self.uniform(-s, s), self.uniform(-s, s)]
    }
}

/// A random physical link: principal moments obeying the triangle inequality, rotated.
fn random_link(r: &mut Rng, name: String, parent: String, kind: JointKind) -> LinkDescription {
    let (a, b) = (r.uniform(0.01, 0.1), r.uniform(0.01, 0.1));
    let c = r.uniform((a - b).abs() + 1e-3, a + b);
    let rot = nnadapt_core::plant::chain::spatial::rpy(r.v3(3.0));
    let i = rot * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(a, b, c)) * rot.transpose();
    LinkDescription {
        joint: format!("j_{name}"),
        name,
        parent,
        kind,
        axis: r.v3(1.0),
        xyz: r.v3(0.3),
        rpy: r.v3(3.0),
        mass: r.uniform(0.2, 3.0),
        com: r.v3(0.2),
        inertia: [i[(0, 0)], i[(0, 1)], i[(0, 2)], i[(1, 1)], i[(1, 2)], i[(2, 2)]],
        ..Default::default()
    }
}

/// n moving bodies; a tree when `branch` (parents drawn among earlier links), else serial.
fn random_chain(seed: u64, n: usize, branch: bool) -> ChainDescription {
    let mut r = Rng(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1);
    let mut links = vec![LinkDescription { name: "base".into(), parent: String::new(), joint: String::new(), kind: JointKind::Fixed, axis: [0.0, 0.0, 1.0], xyz: [0.0; 3], rpy: [0.0; 3], mass: 0.0, com: [0.0; 3], inertia: [0.0; 6], ..Default::default() }];
    for k in 0..n {
        let parent = if branch && k > 0 { (r.next() * (k + 1) as f64) as usize } else { k };
        let kind = if r.next() < 0.2 { JointKind::Prismatic } else { JointKind::Revolute };
        let pname = links[parent].name.clone();
        links.push(random_link(&mut r, format!("l{k}"), pname, kind));
    }
    ChainDescription { links }
}

fn model(desc: &ChainDescription) -> ChainModel {
    ChainModel::build(desc, &ChainOptions { gravity: [0.0, 0.0, -9.81], ..Default::default() }).unwrap()
}

fn state(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut r = Rng(seed | 1);
    let mut v = || (0..n).map(|_| r.uniform(-2.0, 2.0)).collect::<Vec<_>>();
    (v(), v(), v())
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * scale, "{what}[{i}]: {x} vs {y} (scale {scale})");
    }
}

fn sizes() -> impl Iterator<Item = (usize, bool, u64)> {
    [2usize, 3, 4, 7, 8, 16, 32].into_iter().flat_map(|n| [(n, false, n as u64), (n, true, 1000 + n as u64)])
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_matches_rnea() {
    for (n, branch, seed) in sizes() {
        let m = model(&random_chain(seed, n, branch));
        let mut d = m.make_data();
        let (q, _, _) = state(seed, n);
        let mut mm = vec![0.0; n * n];
        m.crba(&mut d, &q, &mut mm);
        let zero = vec![0.0; n];
        for k in 0..n {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            let mut col = vec![0.0; n];
            m.rnea(&mut d, &q, &zero, Some(&e), false, &mut col);
            let mk: Vec<f64> = (0..n).map(|i| mm[i * n + k]).collect();
            close(&mk, &col, 1e-12, &format!("n={n} M col {k}"));
            for i in 0..n {
                assert_eq!(mm[i * n + k], mm[k * n + i]);
            }
        }
        let mut b = vec![1.0; n];
        assert!(nnadapt_core::plant::cholesky_solve_in_place(&mut mm.clone(), n, &mut b), "n={n}: M not positive definite");
    }
}

/// ABA(RNEA(q̈)) = q̈ to 1e-9 on the random trees and chains, each description changed by `edit`
/// (given the seed) first; `what` names the change.
fn aba_inverts_rnea_on(what: &str, edit: impl Fn(&mut ChainDescription, u64)) {
    for (n, branch, seed) in sizes() {
        let mut desc = random_chain(seed, n, branch);
        edit(&mut desc, seed);
        let m = model(&desc);
        let mut d = m.make_data();
        let (q, qd, qdd) = state(seed + 7, n);
        let mut tau = vec![0.0; n];
        m.rnea(&mut d, &q, &qd, Some(&qdd), true, &mut tau);
        let mut back = vec![0.0; n];
        assert!(m.aba(&mut d, &q, &qd, &tau, &mut back));
        close(&back, &qdd, 1e-9, &format!("n={n} branch={branch} {what}: ABA(RNEA(qdd))"));
    }
}

/// [`aba_inverts_rnea_on`] with the first body at `first` (None: where drawn).
fn aba_inverts_rnea_with(first: Option<[f64; 3]>) {
    aba_inverts_rnea_on(&format!("first body at {first:?}"), |desc, _| {
        if let Some(xyz) = first {
            desc.links[1].xyz = xyz;
        }
    });
}

#[test]
fn aba_inverts_rnea() {
    aba_inverts_rnea_with(None);
}

/// ABA(RNEA(q̈)) = q̈ where every joint axis is a frame axis (±x, ±y, ±z: e_k takes the kinematics'
/// and the ABA's short forms, −e_k the general ones).
#[test]
fn aba_inverts_rnea_with_joint_axes_along_frame_axes() {
    aba_inverts_rnea_on("axes along frame axes", |desc, seed| {
        for (k, l) in desc.links.iter_mut().skip(1).enumerate() {
            let mut axis = [0.0; 3];
            axis[(k + seed as usize) % 3] = if k % 4 == 3 { -1.0 } else { 1.0 };
            l.axis = axis;
        }
    });
}

#[test]
fn regressor_times_parameters_is_rnea_and_split_rnea_agrees() {
    for (n, branch, seed) in sizes() {
        let m = model(&random_chain(seed, n, branch));
        let mut d = m.make_data();
        let (q, qd, qdd) = state(seed + 11, n);
        let mut y = vec![0.0; n * 10 * n];
        m.regressor(&mut d, &q, &qd, &qd, &qdd, true, &mut y);
        let mut pi = vec![0.0; 10 * n];
        m.params(&d, &mut pi);
        let ypi: Vec<f64> = (0..n).map(|i| (0..10 * n).map(|c| y[i * 10 * n + c] * pi[c]).sum()).collect();
        let (mut tau, mut split) = (vec![0.0; n], vec![0.0; n]);
        m.rnea(&mut d, &q, &qd, Some(&qdd), true, &mut tau);
        m.rnea_split(&mut d, &q, &qd, &qd, &qdd, true, &mut split);
        close(&ypi, &tau, 1e-11, &format!("n={n} Y pi"));
        close(&split, &tau, 1e-12, &format!("n={n} split RNEA"));
        // With w ≠ q̇ too: Y(q, q̇, w, α) π = rnea_split.
        let (w, alpha, _) = state(seed + 13, n);
        m.regressor(&mut d, &q, &qd, &w, &alpha, true, &mut y);
        m.rnea_split(&mut d, &q, &qd, &w, &alpha, true, &mut split);
        let ypi: Vec<f64> = (0..n).map(|i| (0..10 * n).map(|c| y[i * 10 * n + c] * pi[c]).sum()).collect();
        close(&ypi, &split, 1e-11, &format!("n={n} Y(w, alpha) pi"));
    }
}

/// C(q, q̇) column by column from the two-velocity RNEA (α = 0, no gravity).
fn coriolis(m: &ChainModel, d: &mut ChainData, q: &[f64], qd: &[f64]) -> Vec<f64> {
    let n = m.nq();
    let mut c = vec![0.0; n * n];
    let zero = vec![0.0; n];
    for k in 0..n {
        let mut e = vec![0.0; n];
        e[k] = 1.0;
        let mut col = vec![0.0; n];
        m.rnea_split(d, q, qd, &e, &zero, false, &mut col);
        for i in 0..n {
            c[i * n + k] = col[i];
        }
    }
    c
}

#[test]
fn coriolis_matrix_gives_c_and_mdot_minus_2c_is_skew() {
    for (n, branch, seed) in sizes().filter(|s| s.0 <= 16) {
        let m = model(&random_chain(seed, n, branch));
        let mut d = m.make_data();
        let (q, qd, _) = state(seed + 17, n);
        let c = coriolis(&m, &mut d, &q, &qd);
        let cqd: Vec<f64> = (0..n).map(|i| (0..n).map(|k| c[i * n + k] * qd[k]).sum()).collect();
        let (mut bias, mut g) = (vec![0.0; n], vec![0.0; n]);
        m.rnea(&mut d, &q, &qd, None, true, &mut bias);
        m.gravity(&mut d, &q, &mut g);
        let cor: Vec<f64> = bias.iter().zip(&g).map(|(b, g)| b - g).collect();
        close(&cqd, &cor, 1e-11, &format!("n={n} C qd"));
        // Ṁ by central differences along q̇ (error O(h²) ≈ 1e-10 relative).
        let h = 1e-5;
        let shifted = |s: f64| -> Vec<f64> {
            let qs: Vec<f64> = q.iter().zip(&qd).map(|(q, v)| q + s * v).collect();
            let mut mm = vec![0.0; n * n];
            m.crba(&mut m.make_data(), &qs, &mut mm);
            mm
        };
        let (mp, mn) = (shifted(h), shifted(-h));
        let scale = mp.iter().fold(1.0f64, |a, x| a.max(x.abs())) * qd.iter().fold(1.0f64, |a, x| a.max(x.abs()));
        for i in 0..n {
            for k in 0..n {
                let s = |i: usize, k: usize| (mp[i * n + k] - mn[i * n + k]) / (2.0 * h) - 2.0 * c[i * n + k];
                assert!((s(i, k) + s(k, i)).abs() < 1e-6 * scale, "n={n} (Mdot - 2C) not skew at ({i},{k}): {}", s(i, k) + s(k, i));
            }
        }
    }
}

#[test]
fn passive_chain_conserves_energy_under_rk4() {
    for (n, branch, seed) in [(2usize, false, 3u64), (5, true, 5), (8, false, 8)] {
        let plant = ChainPlant::build(Arc::new(model(&random_chain(seed, n, branch))), vec![]).unwrap();
        let mut d = plant.make_data();
        let (q0, qd0, _) = state(seed + 19, n);
        let (mut q, mut qd) = (q0.clone(), qd0.iter().map(|v| 0.3 * v).collect::<Vec<_>>());
        let e0 = plant.energy(&mut d, &q, &qd);
        let zero = vec![0.0; n];
        let dt = 2e-4;
        let mut acc = |q: &[f64], qd: &[f64]| {
            let mut a = vec![0.0; n];
            assert!(plant.forward_dynamics(&mut d, 0.0, q, qd, &zero, &mut a));
            a
        };
        let mut worst = 0.0f64;
        for _ in 0..2500 {
            let add = |x: &[f64], k: &[f64], s: f64| x.iter().zip(k).map(|(x, k)| x + s * k).collect::<Vec<_>>();
            let (k1q, k1v) = (qd.clone(), acc(&q, &qd));
            let (q2, v2) = (add(&q, &k1q, dt / 2.0), add(&qd, &k1v, dt / 2.0));
            let (k2q, k2v) = (v2.clone(), acc(&q2, &v2));
            let (q3, v3) = (add(&q, &k2q, dt / 2.0), add(&qd, &k2v, dt / 2.0));
            let (k3q, k3v) = (v3.clone(), acc(&q3, &v3));
            let (q4, v4) = (add(&q, &k3q, dt), add(&qd, &k3v, dt));
            let (k4q, k4v) = (v4.clone(), acc(&q4, &v4));
            for i in 0..n {
                q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
                qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
            }
            let mut d2 = plant.make_data();
            worst = worst.max((plant.energy(&mut d2, &q, &qd) - e0).abs());
        }
        // RK4's energy error over 0.5 s at dt = 2e-4 is far below 1e-6 of the energy scale.
        let mut d2 = plant.make_data();
        let scale = e0.abs().max(plant.energy(&mut d2, &q0, &zero).abs()).max(1.0);
        assert!(worst < 1e-6 * scale, "n={n}: energy drift {worst} (scale {scale})");
    }
}

#[test]
fn a_fixed_joint_or_a_locked_joint_is_merged_exactly() {
    let desc = random_chain(42, 5, false);
    let n = 5;
    // Lock joint 2 at 0.7: same as a chain where that joint is fixed with its motion folded into the origin.
    let opts = ChainOptions { joints: Some(desc.links[1..].iter().filter(|l| l.name != "l2").map(|l| l.joint.clone()).collect()), locked_q: vec![("j_l2".into(), 0.0)], gravity: [0.0, 0.0, -9.81] };
    let locked = ChainModel::build(&desc, &opts).unwrap();
    let mut fixed_desc = desc.clone();
    fixed_desc.links[3].kind = JointKind::Fixed;
    fixed_desc.links[3].axis = [0.0, 0.0, 0.0]; // a fixed joint's axis is meaningless (real files write 0 0 0)
    let fixed = model(&fixed_desc);
    assert_eq!(locked.nq(), n - 1);
    let (q, qd, qdd) = state(5, n - 1);
    let (mut a, mut b) = (vec![0.0; n - 1], vec![0.0; n - 1]);
    locked.rnea(&mut locked.make_data(), &q, &qd, Some(&qdd), true, &mut a);
    fixed.rnea(&mut fixed.make_data(), &q, &qd, Some(&qdd), true, &mut b);
    close(&a, &b, 1e-12, "locked at 0 = fixed");
    // Locked at 0.7: M is the full chain's M at that position without the locked row and column,
    // and gravity the full chain's gravity there (q̇ = q̈ = 0 on the locked joint).
    let opts2 = ChainOptions { locked_q: vec![("j_l2".into(), 0.7)], ..opts.clone() };
    let locked2 = ChainModel::build(&desc, &opts2).unwrap();
    let full = model(&desc);
    let qf: Vec<f64> = vec![q[0], q[1], 0.7, q[2], q[3]];
    let keep = [0usize, 1, 3, 4];
    let (mut mf, mut ml) = (vec![0.0; 25], vec![0.0; 16]);
    full.crba(&mut full.make_data(), &qf, &mut mf);
    locked2.crba(&mut locked2.make_data(), &q, &mut ml);
    let sub: Vec<f64> = keep.iter().flat_map(|&i| keep.iter().map(move |&j| (i, j))).map(|(i, j)| mf[i * 5 + j]).collect();
    close(&ml, &sub, 1e-12, "locked M = the full M's block");
    let (mut gf, mut gl) = (vec![0.0; 5], vec![0.0; 4]);
    full.gravity(&mut full.make_data(), &qf, &mut gf);
    locked2.gravity(&mut locked2.make_data(), &q, &mut gl);
    close(&gl, &keep.iter().map(|&i| gf[i]).collect::<Vec<_>>(), 1e-12, "locked g = the full g's entries");
    // And it is not the lock at 0.
    locked2.rnea(&mut locked2.make_data(), &q, &qd, Some(&qdd), true, &mut b);
    assert!(a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-6));
}

#[test]
fn a_payload_event_adds_a_point_mass() {
    let desc = random_chain(9, 3, false);
    let plant = ChainPlant::build(Arc::new(model(&desc)), vec![]).unwrap();
    let (body, com) = plant.model.payload_site("l2", [0.1, 0.0, 0.0]).unwrap();
    let mut d = plant.make_data();
    let (q, _, _) = state(1, 3);
    let (mut g0, mut g1) = ([0.0; 3], [0.0; 3]);
    plant.gravity(&mut d, &q, &mut g0);
    plant.set_param(&mut d, ChainParam::Payload { body, com }, 2.0).unwrap();
    plant.gravity(&mut d, &q, &mut g1);
    // The same mass as an extra link fixed at that point.
    let mut with = desc.clone();
    with.links.push(LinkDescription { name: "load".into(), parent: "l2".into(), joint: "jl".into(), kind: JointKind::Fixed, axis: [0.0, 0.0, 1.0], xyz: [0.1, 0.0, 0.0], rpy: [0.0; 3], mass: 2.0, com: [0.0; 3], inertia: [0.0; 6], ..Default::default() });
    let m2 = model(&with);
    let mut g2 = [0.0; 3];
    m2.gravity(&mut m2.make_data(), &q, &mut g2);
    close(&g1, &g2, 1e-12, "payload = fixed point mass");
    assert!(g0.iter().zip(&g1).any(|(a, b)| (a - b).abs() > 1e-3));
    assert!(plant.model.payload_site("base", [0.0; 3]).unwrap_err().contains("fixed to the base"));
    assert!(plant.model.payload_site("nope", [0.0; 3]).unwrap_err().contains("no link is named 'nope'"));
}

#[test]
fn bad_trees_are_refused_naming_the_link() {
    let desc = random_chain(1, 3, false);
    let err = |d: &ChainDescription| ChainModel::build(d, &ChainOptions::default()).unwrap_err().to_string();
    let mut d = desc.clone();
    d.links[0].parent = "l2".into();
    assert!(err(&d).contains("loop"), "{}", err(&d));
    let mut d = desc.clone();
    d.links[2].parent = "ghost".into();
    assert!(err(&d).contains("links[2] (l1).parent") && err(&d).contains("ghost"), "{}", err(&d));
    let mut d = desc.clone();
    d.links[2].parent = String::new();
    assert!(err(&d).contains("one root link"), "{}", err(&d));
    let mut d = desc.clone();
    d.links[1].inertia = [1.0, 0.0, 0.0, -1.0, 0.0, 1.0];
    assert!(err(&d).contains("links[1] (l0).inertia") && err(&d).contains("positive semi-definite"), "{}", err(&d));
    // Rounding in a file's numbers is not an error; a clearly negative moment is.
    let mut d = desc.clone();
    d.links[1].inertia = [1.0, 0.0, 0.0, 1.0, 0.0, -1e-8];
    ChainModel::build(&d, &ChainOptions::default()).unwrap();
    let mut d = desc.clone();
    d.links[2].mass = -1.0;
    assert!(err(&d).contains("links[2] (l1).mass"), "{}", err(&d));
    let mut d = desc.clone();
    for l in &mut d.links[1..] {
        l.mass = 0.0;
        l.inertia = [0.0; 6];
    }
    assert!(err(&d).contains("not positive definite"), "{}", err(&d));
    let e = ChainModel::build(&desc, &ChainOptions { joints: Some(vec!["j_l9".into()]), ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("joints[0]") && e.contains("j_l9") && e.contains("j_l0"), "{e}");
}

/// A link frame given as a quaternion is the same frame as its roll–pitch–yaw (any scale of the
/// quaternion; q and −q alike), and a quaternion that is zero, not finite or given beside rpy is refused.
#[test]
fn a_link_frame_given_as_a_quaternion_is_the_same_as_its_rpy() {
    use nnadapt_core::plant::chain::spatial::{quat, rpy};
    let desc = random_chain(5, 6, true);
    let (q, qd, _) = state(9, 6);
    let mut as_quat = desc.clone();
    for (k, l) in as_quat.links.iter_mut().enumerate().skip(1) {
        // The rotation's quaternion by Shepperd's method (from the largest of w, x, y, z).
        let r = rpy(l.rpy);
        let t = [r[(0, 0)] + r[(1, 1)] + r[(2, 2)], r[(0, 0)], r[(1, 1)], r[(2, 2)]];
        let big = (0..4).max_by(|&a, &b| (if a == 0 { t[0] } else { 2.0 * t[a] - t[0] }).total_cmp(&(if b == 0 { t[0] } else { 2.0 * t[b] - t[0] }))).unwrap();
        let (w, x, y, z) = match big {
            0 => { let w = 0.5 * (1.0 + t[0]).sqrt(); (w, (r[(2, 1)] - r[(1, 2)]) / (4.0 * w), (r[(0, 2)] - r[(2, 0)]) / (4.0 * w), (r[(1, 0)] - r[(0, 1)]) / (4.0 * w)) }
            1 => { let x = 0.5 * (1.0 + 2.0 * t[1] - t[0]).sqrt(); ((r[(2, 1)] - r[(1, 2)]) / (4.0 * x), x, (r[(0, 1)] + r[(1, 0)]) / (4.0 * x), (r[(0, 2)] + r[(2, 0)]) / (4.0 * x)) }
            2 => { let y = 0.5 * (1.0 + 2.0 * t[2] - t[0]).sqrt(); ((r[(0, 2)] - r[(2, 0)]) / (4.0 * y), (r[(0, 1)] + r[(1, 0)]) / (4.0 * y), y, (r[(1, 2)] + r[(2, 1)]) / (4.0 * y)) }
            _ => { let z = 0.5 * (1.0 + 2.0 * t[3] - t[0]).sqrt(); ((r[(1, 0)] - r[(0, 1)]) / (4.0 * z), (r[(0, 2)] + r[(2, 0)]) / (4.0 * z), (r[(1, 2)] + r[(2, 1)]) / (4.0 * z), z) }
        };
        let (w, v) = (w, [x, y, z]);
        let s = if k % 2 == 0 { 3.0 } else { -0.5 };
        l.quat = Some([s * w, s * v[0], s * v[1], s * v[2]]);
        assert!((quat(l.quat.unwrap()) - r).amax() < 1e-15);
        l.rpy = [0.0; 3];
    }
    let (a, b) = (model(&desc), model(&as_quat));
    let (mut ma, mut mb) = (vec![0.0; 36], vec![0.0; 36]);
    let (mut ca, mut cb) = (vec![0.0; 6], vec![0.0; 6]);
    a.crba(&mut a.make_data(), &q, &mut ma);
    b.crba(&mut b.make_data(), &q, &mut mb);
    a.rnea(&mut a.make_data(), &q, &qd, None, true, &mut ca);
    b.rnea(&mut b.make_data(), &q, &qd, None, true, &mut cb);
    close(&mb, &ma, 1e-13, "M");
    close(&cb, &ca, 1e-13, "c + g");
    let opts = ChainOptions::default();
    for (bad, expected) in [
        (Some([0.0; 4]), "quat: expected a non-zero quaternion"),
        (Some([1.0, f64::NAN, 0.0, 0.0]), "quat: expected finite values"),
        (Some([1.0, 0.0, 0.0, 0.0]), "quat: give the link frame's rotation as rpy or as quat, not both"),
    ] {
        let mut d = desc.clone();
        d.links[1].quat = bad;
        let e = ChainModel::build(&d, &opts).unwrap_err().to_string();
        assert!(e.contains(expected), "{e}");
    }
}

/// The articulated-body algorithm works in world coordinates from the first joint's origin, so its
/// rounding grows with the bodies' distance from that point (as m |p|² against the inertias), not with
/// the arm's distance from the root link's origin: with the first body 12 m from it (and so, in the
/// trees, 12 m from the other bodies on the base), ABA(RNEA(q̈)) = q̈ still holds to 1e-9 (8e-13
/// measured, as at 0 m; docs/arms.md).
#[test]
fn aba_inverts_rnea_on_an_arm_far_from_the_root_origin() {
    aba_inverts_rnea_with(Some([10.0, -6.0, 3.0]));
}
