//! Chain plants through the scenario schema: loading errors, the engine
//! setting, and the replay of a recorded run (through the loop of an externally
//! integrated plant, the MuJoCo engine's): a native run's own measurements
//! replayed give back its trace and metrics exactly.

use nnadapt_sim::closed_loop::replay;
use nnadapt_sim::{run, Scenario};

fn file(rel: &str) -> String {
    std::fs::read_to_string(format!("{}/../../{rel}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// (q, q̇, u) of every control sample, from a trace recorded at every sample.
fn measurements(tr: &nnadapt_sim::Trace, nq: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let col = |name: &str| tr.columns.iter().position(|c| c == name).unwrap();
    let (mut q, mut qd, mut u) = (vec![], vec![], vec![]);
    for r in 0..tr.nrow() {
        let row = &tr.data[r * tr.ncol()..(r + 1) * tr.ncol()];
        for i in 1..=nq {
            q.push(row[col(&format!("q{i}"))]);
            qd.push(row[col(&format!("qd{i}"))]);
            u.push(row[col(&format!("u{i}"))]);
        }
    }
    (q, qd, u)
}

#[test]
fn replaying_a_runs_own_measurements_gives_back_its_trace_and_metrics() {
    for (text, sets, nq) in [
        (file("scenarios/paper/3c.toml"), vec!["sim.loop=\"sampled\"", "sim.control_period=0.005", "sim.horizon=25.0"], 2),
        (file("scenarios/panda/payload.toml"), vec!["sim.horizon=0.5", "events.0.t=0.2", "sim.trace_every=1"], 7),
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let exp = Scenario::from_toml(&text, &sets, "x").unwrap().build().unwrap();
        let native = run(&exp, true).unwrap();
        let tr = native.trace.as_ref().unwrap();
        let (q, qd, u) = measurements(tr, nq);
        let again = replay(&exp, &q, &qd, &u, true).unwrap();
        assert_eq!(again.trace.as_ref().unwrap().data, tr.data, "nq = {nq}: the replayed trace differs");
        assert_eq!(again.metrics.to_json(), native.metrics.to_json());
        assert_eq!(again.final_state, native.final_state);
        // Torques that this controller did not compute are refused.
        let mut foreign = u.clone();
        foreign[3 * nq] += 1e-9;
        let e = replay(&exp, &q, &qd, &foreign, false).unwrap_err();
        assert!(e.signal == "u1" && e.reason.contains("not the applied"), "{e}");
        let e = replay(&exp, &q[nq..], &qd, &u, false).unwrap_err();
        assert!(e.signal == "q" && e.reason.contains("expected"), "{e}");
    }
}

#[test]
fn the_mujoco_engine_is_the_python_packages_and_needs_the_sampled_loop() {
    let text = file("scenarios/panda/tracking.toml");
    // (control_period = dt, as the continuous loop requires.)
    let sets = ["sim.engine=\"mujoco\"".to_string(), "sim.loop=\"continuous\"".into(), "sim.control_period=0.00025".into()];
    let e = Scenario::from_toml(&text, &sets, "x").unwrap().build().unwrap_err();
    assert!(e.to_string().starts_with("sim.engine: engine = \"mujoco\" steps the plant between control samples"), "{e}");
    let exp = Scenario::from_toml(&text, &["sim.engine=\"mujoco\"".into()], "x").unwrap().build().unwrap();
    let e = run(&exp, false).unwrap_err();
    assert!(e.signal == "sim.engine" && e.reason.contains("Python"), "{e}");
}

#[test]
fn plant_files_are_checked_with_the_file_and_element_named() {
    let err = |plant: &str| Scenario::from_toml(&format!("[plant]\n{plant}"), &[], "x").unwrap().build().unwrap_err().to_string();
    assert_eq!(err("model = \"urdf\"\nfile = \"/no/such/arm.urdf\""), "plant.file: /no/such/arm.urdf: no such file");
    assert!(err("model = \"urdf\"\nfile = \"pnada\"").contains("'pnada' is neither a file path nor a bundled urdf model (panda, ur5, two_link)"));
    assert!(err("model = \"mjcf\"\nfile = \"two_link\"").contains("MJCF files are read by the Python package"));
    let e = err("model = \"urdf\"\nfile = \"panda\"\njoints = [\"panda_joint9\"]");
    assert!(e.starts_with("plant.joints[0]: no joint is named 'panda_joint9'") && e.contains("panda_joint7"), "{e}");
    let e = err("model = \"urdf\"\nfile = \"panda\"\nlocked_q = {panda_joint1 = 0.5}");
    assert!(e.starts_with("plant.locked_q.panda_joint1") && e.contains("actuated"), "{e}");
    // An inline chain names the link by its index and name.
    let e = err("model = \"chain\"\n[[plant.links]]\nname = \"base\"\n[[plant.links]]\nname = \"arm\"\nparent = \"base\"\njoint = \"j\"\nmass = -1.0");
    assert_eq!(e, "plant.links[1] (arm).mass: expected a finite mass >= 0, got -1");
}

#[test]
fn show_names_the_joints_of_a_chain() {
    let sc = Scenario::from_toml(&file("scenarios/ur5/tracking.toml"), &[], "x").unwrap();
    let shown = sc.to_toml().unwrap();
    assert!(shown.contains("joints = [\"shoulder_pan_joint\", \"shoulder_lift_joint\", \"elbow_joint\", \"wrist_1_joint\", \"wrist_2_joint\", \"wrist_3_joint\"]"), "{shown}");
    // What show prints reads back to the same experiment.
    let again = Scenario::from_toml(&shown, &[], "x").unwrap();
    assert_eq!(again.resolve().unwrap().scenario(), sc.resolve().unwrap().scenario());
}

/// A payload on a link merged into its carrier through fixed joints with a rotation (the Panda's
/// hand: link8, then −π/4 about z, fused into link 7) is the same as that mass as one more fixed link there.
#[test]
fn a_payload_on_a_merged_rotated_link_is_a_fixed_point_mass_there() {
    use nnadapt_core::plant::{ChainModel, ChainOptions, ChainParam, ChainPlant, JointKind, LinkDescription, Plant};
    let desc = nnadapt_sim::urdf::parse(nnadapt_sim::chain_load::bundled("panda", "urdf").unwrap(), "panda").unwrap();
    let opts = ChainOptions { gravity: [0.0, 0.0, -9.81], ..Default::default() };
    let plant = ChainPlant::build(std::sync::Arc::new(ChainModel::build(&desc, &opts).unwrap()), vec![]).unwrap();
    let com = [0.03, -0.02, 0.05];
    let (body, at) = plant.model.payload_site("panda_hand", com).unwrap();
    assert_eq!(body, 6);
    let mut d = plant.make_data();
    plant.set_param(&mut d, ChainParam::Payload { body, com: at }, 2.5).unwrap();
    let mut with = desc.clone();
    with.links.push(LinkDescription { name: "load".into(), parent: "panda_hand".into(), joint: "load_joint".into(), kind: JointKind::Fixed, axis: [0.0; 3], xyz: com, rpy: [0.0; 3], mass: 2.5, com: [0.0; 3], inertia: [0.0; 6], ..Default::default() });
    let heavy = ChainModel::build(&with, &opts).unwrap();
    let (q, qd, qdd) = ([0.3, -0.5, 0.2, -1.9, 0.4, 1.2, -0.7], [0.5, -0.2, 0.3, 0.1, -0.4, 0.6, 0.9], [1.0, 0.5, -0.3, 0.2, -1.0, 0.7, 0.4]);
    let (mut a, mut b) = ([0.0; 7], [0.0; 7]);
    plant.model.rnea(&mut d, &q, &qd, Some(&qdd), true, &mut a);
    heavy.rnea(&mut heavy.make_data(), &q, &qd, Some(&qdd), true, &mut b);
    for i in 0..7 {
        assert!((a[i] - b[i]).abs() < 1e-12 * b[i].abs().max(1.0), "joint {i}: {} vs {}", a[i], b[i]);
    }
}

/// Slotine–Li on a chain (UR5, nominal plant, continuous loop, p̂(0) 20 % off in every one of the 60
/// parameters): V = ½ sᵀM(q)s + ½ p̃ᵀΓ⁻¹p̃ has V̇ = −sᵀK_D s ≤ 0 exactly when Ṁ − 2C is skew for the
/// regressor's C — so V never rises beyond RK4's error, and it falls.
#[test]
fn slotine_li_lyapunov_function_never_increases_on_a_chain() {
    use nnadapt_core::plant::RigidModel;
    let text = file("scenarios/ur5/tracking.toml");
    let base = Scenario::from_toml(&text, &[], "x").unwrap();
    let RigidModel::Chain(m) = base.rigid_model().unwrap() else { unreachable!("a chain") };
    let n = m.nq();
    let pi = RigidModel::Chain(m.clone()).params();
    let p0: Vec<String> = pi.iter().map(|p| format!("{:?}", 1.2 * p)).collect();
    let gamma = 0.5;
    let sets = vec![
        format!("controller={{kind = \"slotine_li\", gamma = {gamma}, p_hat0 = [{}]}}", p0.join(", ")),
        "sim.loop=\"continuous\"".into(),
        "sim.control_period=0.0005".into(),
        "sim.horizon=2.0".into(),
    ];
    let exp = Scenario::from_toml(&text, &sets, "x").unwrap().build().unwrap();
    let tr = run(&exp, true).unwrap().trace.unwrap();
    let col = |name: &str| tr.columns.iter().position(|c| c == name).unwrap_or_else(|| panic!("{name}"));
    let lambda = 5.0;
    let idx = |p: &str, k: usize| -> Vec<usize> { (1..=k).map(|i| col(&format!("{p}{i}"))).collect() };
    let (iq, iqd, ir, ird, ip) = (idx("q", n), idx("qd", n), idx("q_ref", n), idx("qd_ref", n), idx("p_hat", 10 * n));
    let mut d = m.make_data();
    let mut mm = vec![0.0; n * n];
    let v: Vec<f64> = (0..tr.nrow())
        .map(|r| {
            let row = &tr.data[r * tr.ncol()..(r + 1) * tr.ncol()];
            let q: Vec<f64> = iq.iter().map(|&c| row[c]).collect();
            let s: Vec<f64> = (0..n).map(|i| row[ird[i]] - row[iqd[i]] + lambda * (row[ir[i]] - row[iq[i]])).collect();
            m.crba(&mut d, &q, &mut mm);
            let kin: f64 = (0..n).map(|i| s[i] * (0..n).map(|j| mm[i * n + j] * s[j]).sum::<f64>()).sum::<f64>() * 0.5;
            let par: f64 = (0..10 * n).map(|k| (pi[k] - row[ip[k]]).powi(2)).sum::<f64>() * 0.5 / gamma;
            kin + par
        })
        .collect();
    let rise = v.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(rise < 1e-9 * v[0], "V rose by {rise:e} in one step (V(0) = {})", v[0]);
    assert!(v[v.len() - 1] < 0.999 * v[0], "V did not fall: {} -> {}", v[0], v[v.len() - 1]);
}

#[test]
fn an_index_into_a_list_that_is_not_there_says_so() {
    let text = file("scenarios/paper/3a.toml");
    let e = Scenario::from_toml(&text, &["events.0.t=3.0".into()], "x").unwrap_err();
    assert_eq!(e.to_string(), "--set events.0.t=3.0: `events` is not set, so it has no element 0 (set the whole list: events=[...])");
}

/// A URDF element urdf-rs refuses ("missing field `xyz`") is named with its line in the file, the
/// lines of dropped elements (visuals) counted; a malformed document gives its line too.
#[test]
fn urdf_parse_errors_name_the_element_and_its_line() {
    let text = "<robot name='r'>\n<link name='a'>\n  <visual>\n    <geometry><box size='1 1 1'/></geometry>\n  </visual>\n</link>\n\
                <link name='b'/>\n<joint name='elbow' type='revolute'>\n  <parent link='a'/><child link='b'/>\n  <axis xzy='0 0 1'/>\n</joint>\n</robot>\n";
    let e = nnadapt_sim::urdf::parse(text, "arm.urdf").unwrap_err().to_string();
    assert!(e.contains("arm.urdf: not a valid URDF document: joint 'elbow' (line 8): ") && e.contains("xyz"), "{e}");
    let e = nnadapt_sim::urdf::parse("<robot name='r'>\n<link name='a'>\n</robot>", "arm.urdf").unwrap_err().to_string();
    assert!(e.contains("at line 3"), "{e}");
}

/// A URDF whose last two links have no <inertial>: both joints named at once, with the links, and
/// the advice works — the arm without those two joints loads.
#[test]
fn joints_that_move_no_mass_are_named_together_with_advice_that_works() {
    let inertial = "<inertial><mass value='1'/><origin xyz='0.1 0 0'/><inertia ixx='0.1' ixy='0' ixz='0' iyy='0.1' iyz='0' izz='0.1'/></inertial>";
    let joint = |n: &str, p: &str, c: &str| format!("<joint name='{n}' type='revolute'><parent link='{p}'/><child link='{c}'/><axis xyz='0 0 1'/><origin xyz='0.2 0 0'/></joint>");
    let text = format!("<robot name='r'><link name='base'/><link name='l1'>{inertial}</link><link name='l2'/><link name='l3'/>{}{}{}</robot>",
                       joint("j1", "base", "l1"), joint("j2", "l1", "l2"), joint("j3", "l2", "l3"));
    let path = std::env::temp_dir().join(format!("nnadapt_massless_{}.urdf", std::process::id()));
    std::fs::write(&path, &text).unwrap();
    let err = |extra: &str| {
        let toml = format!("[plant]\nmodel = \"urdf\"\nfile = {:?}\n{extra}", path.to_str().unwrap());
        Scenario::from_toml(&toml, &[], "x").unwrap().build().err().map(|e| e.to_string())
    };
    let e = err("").unwrap();
    assert!(e.contains("joints 'j2', 'j3' move no mass or inertia (the links 'l2', 'l3' have none): give those links a mass and an inertia (in a URDF, an <inertial>")
            && e.contains("or make those joints fixed (or leave 'j2', 'j3' out of joints)"), "{e}");
    let locked = err("joints = [\"j1\"]");
    // Only j1 actuated: the reference and initial state are for one joint.
    assert!(locked.as_deref().map_or(true, |e| !e.contains("mass matrix")), "{locked:?}");
    std::fs::remove_file(&path).ok();
}
