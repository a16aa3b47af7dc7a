//! `[sensors]` and the sampled-only `[actuators]` keys in the closed loop:
//! an ideal model is the ideal sampled run bit for bit, the torque limit is
//! never exceeded, the noise is the seed's, the replay of an external
//! engine's run sees the same measurements, and the continuous loop refuses
//! the keys by name. (Each model against its definition: src/sensors.rs,
//! src/actuators.rs; delay d shifting u by d periods in the loop:
//! tests/test_sensors.py, with an open-loop Python controller.)

use nnadapt_sim::closed_loop::replay;
use nnadapt_sim::{run, Scenario};

fn sampled(extra: &[&str]) -> Scenario {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3c.toml")).unwrap();
    let mut sets: Vec<String> = ["sim.loop=\"sampled\"", "sim.control_period=0.002", "sim.horizon=22.0"].iter().map(|s| s.to_string()).collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Scenario::from_toml(&text, &sets, "3c").unwrap()
}

fn trace(sc: &Scenario) -> Vec<f64> {
    run(&sc.build().unwrap(), true).unwrap().trace.unwrap().data
}

const ALL_ON: [&str; 9] = [
    "sensors.encoder_bits=14",
    "sensors.position_noise=1e-4",
    "sensors.velocity=\"filtered\"",
    "sensors.velocity_cutoff=100.0",
    "sensors.delay=2",
    "actuators.delay=1",
    "actuators.bandwidth=200.0",
    "actuators.torque_noise=0.05",
    "actuators.torque_limit=[40.0, 45.0]",
];

#[test]
fn ideal_models_give_the_ideal_sampled_run_bit_for_bit() {
    let ideal = trace(&sampled(&[]));
    for sets in [
        vec!["sensors.encoder_bits=inf", "sensors.position_noise=0.0"],
        vec!["sensors.resolution=0.0", "sensors.velocity=\"exact\"", "sensors.delay=0"],
        vec!["actuators.delay=0", "actuators.torque_noise=0.0"],
        vec!["sensors.position_noise=[0.0, 0.0]", "actuators.delay=0", "seed=99"],
    ] {
        let sc = sampled(&sets);
        let exp = sc.build().unwrap();
        assert!(exp.sim.sensors.is_some() || exp.sim.actuators.is_some(), "{sets:?}: the models' path is the one tested");
        let got = trace(&sc);
        assert_eq!(got.len(), ideal.len());
        let same = got.iter().zip(&ideal).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{sets:?}: not the ideal run bit for bit");
    }
}

#[test]
fn every_model_on_changes_the_run_and_never_exceeds_the_torque_limit() {
    let sc = sampled(&ALL_ON);
    let res = run(&sc.build().unwrap(), true).unwrap();
    let tr = res.trace.unwrap();
    let (u1, u2) = (tr.columns.iter().position(|c| c == "u1").unwrap(), tr.columns.iter().position(|c| c == "u2").unwrap());
    let mut hit = [false; 2];
    for row in tr.data.chunks(tr.ncol()) {
        assert!(row[u1].abs() <= 40.0 && row[u2].abs() <= 45.0, "t = {}: u = ({}, {})", row[0], row[u1], row[u2]);
        hit[0] |= row[u1].abs() == 40.0;
        hit[1] |= row[u2].abs() == 45.0;
    }
    assert!(hit[0] && hit[1], "the limits are reached (else this checks nothing)");
    assert!(res.metrics.saturation_fraction.iter().all(|&f| f > 0.0));
    assert_ne!(tr.data, trace(&sampled(&["actuators.torque_limit=[40.0, 45.0]"])));
}

#[test]
fn noise_is_reproducible_per_seed_and_differs_across_seeds() {
    let a = trace(&sampled(&[&ALL_ON[..], &["seed=1"]].concat()));
    assert_eq!(a, trace(&sampled(&[&ALL_ON[..], &["seed=1"]].concat())));
    assert_ne!(a, trace(&sampled(&[&ALL_ON[..], &["seed=2"]].concat())));
    // Without noise the seed changes nothing.
    let quiet = ["sensors.encoder_bits=12", "actuators.delay=1"];
    assert_eq!(trace(&sampled(&[&quiet[..], &["seed=1"]].concat())), trace(&sampled(&[&quiet[..], &["seed=2"]].concat())));
}

#[test]
fn a_replay_of_the_true_state_and_applied_torque_gives_back_the_run() {
    // What the MuJoCo engine relies on: the replay measures and actuates through the same models.
    let exp = sampled(&ALL_ON).build().unwrap();
    let native = run(&exp, true).unwrap();
    let tr = native.trace.as_ref().unwrap();
    let col = |name: &str| tr.columns.iter().position(|c| c == name).unwrap();
    let (mut q, mut qd, mut u) = (vec![], vec![], vec![]);
    for row in tr.data.chunks(tr.ncol()) {
        for i in 1..=2 {
            q.push(row[col(&format!("q{i}"))]);
            qd.push(row[col(&format!("qd{i}"))]);
            u.push(row[col(&format!("u{i}"))]);
        }
    }
    let again = replay(&exp, &q, &qd, &u, true).unwrap();
    assert_eq!(again.trace.unwrap().data, tr.data);
    assert_eq!(again.metrics.to_json(), native.metrics.to_json());
    // Another seed's noise is not this run's: the replay says so.
    let other = sampled(&[&ALL_ON[..], &["seed=5"]].concat()).build().unwrap();
    let err = replay(&other, &q, &qd, &u, false).unwrap_err();
    assert!(err.reason.contains("do not belong to this controller"), "{err}");
}

#[test]
fn the_continuous_loop_refuses_sampled_only_keys_by_name() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3c.toml")).unwrap();
    for (set, key) in [
        ("sensors.position_noise=0.001", "sensors.position_noise"),
        ("sensors.delay=1", "sensors.delay"),
        ("actuators.delay=1", "actuators.delay"),
        ("actuators.bandwidth=50.0", "actuators.bandwidth"),
        ("actuators.torque_noise=0.1", "actuators.torque_noise"),
    ] {
        let err = Scenario::from_toml(&text, &[set.to_string()], "3c").unwrap().build().unwrap_err();
        assert_eq!(err.path, key, "{set}");
        assert!(err.message.contains("sim.loop = \"sampled\""), "{set}: {}", err.message);
    }
    // The torque limit is valid in both loops.
    Scenario::from_toml(&text, &["actuators.torque_limit=50.0".to_string()], "3c").unwrap().build().unwrap();
}

#[test]
fn bad_values_are_refused_with_the_key_and_what_was_expected() {
    for (sets, key, expected) in [
        (vec!["sensors.encoder_bits=12.5"], "sensors.encoder_bits", "whole number of bits"),
        (vec!["sensors.encoder_bits=[12, 0]"], "sensors.encoder_bits[1]", "whole number of bits"),
        (vec!["sensors.encoder_bits=12", "sensors.resolution=0.001"], "sensors.resolution", "not both"),
        (vec!["sensors.position_noise=-1.0"], "sensors.position_noise", ">= 0"),
        (vec!["sensors.position_noise=[0.1]"], "sensors.position_noise", "2"),
        (vec!["sensors.velocity=\"filtered\""], "sensors.velocity_cutoff", "cutoff"),
        (vec!["sensors.velocity_cutoff=10.0"], "sensors.velocity_cutoff", "only used with"),
        (vec!["sensors.delay=100000"], "sensors.delay", "at most"),
        (vec!["actuators.bandwidth=0.0"], "actuators.bandwidth", "> 0"),
        (vec!["actuators.torque_noise=nan"], "actuators.torque_noise", "finite"),
    ] {
        let err = sampled(&sets).build().unwrap_err();
        assert_eq!(err.path, key, "{sets:?}: {}", err.message);
        assert!(err.message.contains(expected), "{sets:?}: {}", err.message);
    }
    let err = Scenario::from_toml("[sensors]\nvelocity = \"derivative\"\n", &[], "x").unwrap_err();
    assert!(err.path.contains("sensors.velocity"), "{err}");
}
