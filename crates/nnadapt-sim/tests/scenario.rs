//! Scenario parsing and validation errors: the literal messages users see.

use nnadapt_sim::scenario::{ControllerConfig, NnAdaptiveConfig};
use nnadapt_sim::{AnyController, Experiment, Scenario};

fn nn(sc: &Scenario) -> &NnAdaptiveConfig {
    match &sc.controller {
        ControllerConfig::NnAdaptive(c) => c,
        other => panic!("not the paper's controller: {}", other.tag()),
    }
}

fn bank_sizes(exp: &Experiment) -> (usize, usize) {
    match &exp.controller {
        AnyController::NnAdaptive(c) => (c.bank().size(0), c.bank().size(1)),
        _ => panic!("not the paper's controller"),
    }
}

fn parse_err(text: &str) -> String {
    Scenario::from_toml(text, &[], "t").unwrap_err().to_string()
}

fn build_err(text: &str) -> String {
    Scenario::from_toml(text, &[], "t").unwrap().build().unwrap_err().to_string()
}

#[test]
fn schema_errors_name_the_key() {
    assert_eq!(
        parse_err("[sim]\nhorzon = 3.0"),
        "sim.horzon: unknown key `horzon`; did you mean `horizon`? (valid keys: horizon, dt, loop, engine, control_period, trace_every, metrics_window, max_steps, max_trace_bytes, check_plausibility, check_step)"
    );
    assert_eq!(parse_err("[sim]\nhorizon = \"long\""), "sim.horizon: expected a number, got \"long\"");
    assert_eq!(parse_err("[sim]\ntrace_every = -2"), "sim.trace_every: expected a whole number >= 0, got -2");
    assert_eq!(parse_err("[sim]\ntrace_every = 2.0"), "sim.trace_every: expected a whole number >= 0, got 2.0");
    // A table where a plain choice goes, a string where a tagged table goes, a term without its kind.
    assert_eq!(parse_err("[controller]\nprojection = {}"), "controller.projection: expected one of per_joint, stacked, box, got a table");
    assert_eq!(parse_err("[sim]\nloop = {}"), "sim.loop: expected one of continuous, sampled, got a table");
    assert_eq!(parse_err("controller = \"pd\""), "controller: expected a table such as {kind = \"nn_adaptive\"}, got \"pd\"");
    assert_eq!(
        parse_err("[[uncertainty]]\ncoeff = [1.0, 1.0]"),
        "uncertainty[0].kind: required (one of: viscous, coulomb, position_sine, disturbance)"
    );
    assert_eq!(parse_err("[controller]\ngains = [[1.0, 2.0, 3.0], [1.0, 2.0]]"), "controller.gains[0]: expected a list of 2 entries, got 3");
    assert_eq!(
        parse_err("[controller]\nkind = \"pid\""),
        "controller.kind: unknown value \"pid\" (expected one of: nn_adaptive, pd, computed_torque, slotine_li, lewis_nn, operational_space, python, plugin); did you mean `pd`?"
    );
    assert_eq!(
        parse_err("[controller]\nkind = \"pd\"\ngamma_f = 0.1"),
        "controller.gamma_f: unknown key `gamma_f` (valid keys for kind = \"pd\": gains, gravity_compensation, model)"
    );
    assert_eq!(
        parse_err("[controller]\nkind = \"computed_torque\"\n[controller.model]\nm3 = 1.0"),
        "controller.model.m3: unknown key `m3`; did you mean `m1`? (valid keys: l1, l2, m1, m2, gravity)"
    );
    assert_eq!(
        parse_err("[[events]]\nt = 1.0\nparam = \"m3\"\nvalue = 2.0"),
        "events[0].param: unknown value \"m3\" (expected one of: l1, l2, m1, m2, gravity, payload); did you mean `m1`?"
    );
    assert_eq!(parse_err("[plant]\nmodel = \"three_link\""), "plant.model: unknown value \"three_link\" (expected one of: two_link, urdf, mjcf, chain); did you mean `two_link`?");
    assert_eq!(parse_err("[sim\n"), "TOML syntax error at line 1, column 5: unclosed table, expected `]`");
    assert_eq!(parse_err("  \n"), "the scenario is empty (expected TOML tables such as [plant], [controller], [sim])");
    assert_eq!(
        parse_err("[sim]\nloop = \"discrete\""),
        "sim.loop: unknown value \"discrete\" (expected one of: continuous, sampled)"
    );
}

#[test]
fn invariants_are_checked_at_build() {
    assert_eq!(
        build_err("[controller]\ng_min = 3.0"),
        "controller.g_min: expected g_min < g_max, got g_min = 3 and g_max = 2.5"
    );
    assert_eq!(
        build_err("[controller]\ntheta_g0 = 0.4"),
        "controller.theta_g0: expected theta_g0 >= g_min = 0.5 (eq. 13 keeps θ_g ≥ g_m), got 0.4"
    );
    assert_eq!(build_err("[controller]\ngains = [[16.0, 8.0]]"), "controller.gains: expected 2 entries, got 1");
    assert!(build_err("[controller]\ngains = [[16.0, 8.0], [-1.0, 8.0]]").starts_with("controller.gains[1]: A_c = A − BK must be Hurwitz"));
    assert_eq!(
        build_err("[controller.rbf.velocity]\nmin = -1.0\nmax = 1.0\ncentres = 3\nwidth = 0.0"),
        "controller.rbf.velocity.width: expected a finite width > 0, got 0"
    );
    assert_eq!(build_err("[sim]\ndt = inf"), "sim.dt: expected a finite value > 0, got inf");
    assert_eq!(
        parse_err("[reference]\nkind = \"constant\"\namplitude = [[1.0], [1.0]]"),
        "reference.amplitude: unknown key `amplitude` (valid keys for kind = \"constant\": value)"
    );
    assert_eq!(parse_err("[reference]\nkind = \"sines\""), "reference.amplitude: required for kind = \"sines\"");
    assert_eq!(
        build_err("[controller]\nkind = \"slotine_li\"\ngamma = [1.0, 2.0]"),
        "controller.gamma: expected 5 entries, got 2"
    );
    assert_eq!(
        build_err("[controller]\nkind = \"pd\"\ngains = [[16.0, 8.0], [-1.0, 8.0]]"),
        "controller.gains[1]: expected finite gains >= 0, got [-1, 8]"
    );
    assert_eq!(
        build_err("[controller]\nkind = \"computed_torque\"\n[controller.model]\nm2 = -1.0"),
        "controller.model.m2: expected a finite value > 0, got -1"
    );
    assert_eq!(
        build_err("[sim]\nloop = \"sampled\"\ncontrol_period = 0.0025"),
        "sim.control_period: expected a whole multiple of sim.dt = 0.001, got 0.0025"
    );
}

#[test]
fn overrides_reach_every_level() {
    let sc = Scenario::from_toml("", &["controller.gamma_f=0.5".into(), "sim.loop=sampled".into()], "t");
    assert!(sc.is_err(), "an empty text stays an error");
    let sc = Scenario::from_toml("[sim]\nhorizon = 1.0", &["controller.gamma_f=0.5".into(), "sim.loop=sampled".into()], "t").unwrap();
    assert_eq!(nn(&sc).gamma_f, Some(0.5));
    assert_eq!(sc.sim.loop_kind, nnadapt_sim::scenario::LoopConfig::Sampled);
    let e = Scenario::from_toml("[sim]\nhorizon = 1.0", &["sim.horizon.x=1".into()], "t").unwrap_err();
    assert_eq!(e.to_string(), "--set sim.horizon.x=1: `sim.horizon` is a float, not a table");
    let sc = sc.with_overrides(&["controller.rbf.position.centres=5".into()]).unwrap();
    assert_eq!(nn(&sc).rbf.position.centres, Some(5));
    // A whole table replaced: another controller kind with its defaults.
    let pd = sc.with_overrides(&["controller={kind = \"pd\", gravity_compensation = true}".into()]).unwrap();
    assert!(matches!(&pd.controller, ControllerConfig::Pd(c) if c.gravity_compensation == Some(true)));
}

/// An axis table that names only some keys takes the others from its kind's
/// defaults; a per-input axis from the (resolved) axis of its kind.
#[test]
fn partial_rbf_axes_take_defaults() {
    use std::f64::consts::PI;
    let text = "[controller.rbf.velocity]\ncentres = 4\n[controller.rbf.inputs.qd2]\nmax = 8.0\n";
    let sc = Scenario::from_toml(text, &["controller.rbf.position.width=1.5".into()], "t").unwrap();
    let resolved = sc.resolve().unwrap();
    let r = &nn(resolved.scenario()).rbf;
    assert_eq!((r.velocity.min, r.velocity.max, r.velocity.centres), (Some(-2.0 * PI), Some(2.0 * PI), Some(4)));
    assert_eq!(r.velocity.width, Some(PI), "the default width is the spacing 4π/4");
    assert_eq!((r.position.min, r.position.centres, r.position.width), (Some(-PI), Some(3), Some(1.5)));
    let qd2 = &r.inputs["qd2"];
    assert_eq!((qd2.min, qd2.max, qd2.centres), (Some(-2.0 * PI), Some(8.0), Some(4)));
    assert_eq!(qd2.width, Some((8.0 + 2.0 * PI) / 4.0));
    let exp = sc.build().unwrap();
    assert_eq!(bank_sizes(&exp), (36, 36));
}

/// `show` output parses back to the same resolved scenario, for every controller kind.
#[test]
fn resolved_toml_round_trips() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3c.toml")).unwrap();
    for kind in ControllerConfig::BUILT_IN.iter().copied() {
        let sets = if kind == "nn_adaptive" { vec![] } else { vec![format!("controller={{kind = \"{kind}\"}}")] };
        let sc = Scenario::from_toml(&text, &sets, "3c").unwrap();
        assert_eq!(sc.controller.tag(), kind);
        let shown = sc.to_toml().unwrap();
        assert!(shown.contains(&format!("kind = \"{kind}\"")), "{shown}");
        let again = Scenario::from_toml(&shown, &[], "x").unwrap();
        assert_eq!(&again, sc.resolve().unwrap().scenario(), "{kind}");
        // Each kind builds with its defaults and the JSON form (the Python dicts) reads back too.
        sc.build().unwrap();
        assert_eq!(&nnadapt_sim::scenario::from_json_str(&sc.to_json()).unwrap(), &sc, "{kind}");
    }
}

/// Per-input RBF axes override the position/velocity defaults, and are checked.
#[test]
fn per_input_rbf_axes() {
    let sc = Scenario::from_toml("[controller.rbf.inputs.qd1]\nmin = -10.0\nmax = 10.0\ncentres = 5\n", &[], "t").unwrap();
    let exp = sc.build().unwrap();
    // f_1 reads (q1, q2, qd1): 3 · 3 · 5 basis functions; f_2 keeps 27.
    assert_eq!(bank_sizes(&exp), (45, 27));
    assert!(sc.to_toml().unwrap().contains("[controller.rbf.inputs.qd1]"));
    assert_eq!(
        build_err("[controller.rbf.inputs.qd9]\nmin = -1.0\nmax = 1.0\ncentres = 3"),
        "controller.rbf.inputs.qd9: expected a signal q1..q2 or qd1..qd2, got \"qd9\""
    );
    assert_eq!(
        build_err("[controller.rbf.inputs.q1]\nmin = 1.0\nmax = -1.0\ncentres = 3\nwidth = 1.0"),
        "controller.rbf.inputs.q1.min: expected finite min < max, got [1, -1]"
    );
}

/// A scenario's name is its output folder: one path component, or `check` refuses it.
#[test]
fn names_cannot_escape_the_output_folder() {
    for (name, why) in [
        ("../x", "expected one path component (no / or \\)"),
        ("/tmp/x", "expected one path component (no / or \\)"),
        ("a/", "expected one path component (no / or \\)"),
        ("..", "expected a folder name, not . or .."),
        ("a\u{7}b", "expected no control characters"),
        (" a", "expected no leading or trailing spaces"),
    ] {
        let text = format!("name = {}\n", toml::Value::String(name.into()));
        let err = build_err(&text);
        assert_eq!(err, format!("name: {why}, got {name:?} (it names the output folder DIR/<name>/)"));
    }
    let long = "x".repeat(101);
    assert!(build_err(&format!("name = \"{long}\"\n")).starts_with("name: expected at most 100 bytes"));
    assert!(Scenario::from_toml("name = \"ok-name_2\"\n", &[], "t").unwrap().build().is_ok());
}

/// What cannot fit in memory or time, or no arm has, is refused before any work, naming the key and the size.
#[test]
fn budgets_and_plausibility_are_checked_at_build() {
    assert_eq!(
        build_err("[sim]\nhorizon = 1e6\ndt = 1e-3"),
        "sim.horizon: the run takes 1.000e9 RK4 steps (horizon / dt), more than sim.max_steps = 100000000; raise sim.max_steps or sim.dt"
    );
    assert!(Scenario::from_toml("[sim]\nhorizon = 1e6\ndt = 1e-3\nmax_steps = 2000000000\ntrace_every = 1000", &[], "t").unwrap().build().is_ok());
    assert!(build_err("[sim]\nhorizon = 50000.0").starts_with("sim.trace_every: the trace would take 8.400e9 bytes (5.000e7 rows of 21 columns)"));
    // A grid whose size would wrap around (3^60 basis functions) or allocate terabytes.
    assert_eq!(
        build_err("[controller.rbf.position]\ncentres = 100000000000"),
        "controller.rbf.position.centres: expected at most 1000000 centres, got 100000000000"
    );
    assert_eq!(
        build_err("[controller.rbf.position]\ncentres = 1000\n[controller.rbf.velocity]\ncentres = 1000"),
        "controller.f_inputs[0]: the grid has more than 1000000 basis functions (the product of its inputs' centres); use fewer centres or inputs"
    );
    assert_eq!(
        build_err("[plant]\nl1 = 1e308"),
        "plant.l1: 1e308 is outside the plausible length range [1e-3, 1e2] (set sim.check_plausibility = false to allow it)"
    );
    assert_eq!(
        build_err("[[events]]\nt = 1.0\nparam = \"m2\"\nvalue = 1e9"),
        "events[0] (M2).m2: 1e9 is outside the plausible mass range [1e-6, 1e5] (set sim.check_plausibility = false to allow it)"
    );
    assert!(Scenario::from_toml("[plant]\nm2 = 1e6\n[sim]\ncheck_plausibility = false", &[], "t").unwrap().build().is_ok());
}

/// Numbers in messages read as numbers: 1e308, not 309 digits.
#[test]
fn huge_numbers_print_short() {
    assert_eq!(build_err("[sim]\ndt = -1e308"), "sim.dt: expected a finite value > 0, got -1e308");
    assert_eq!(build_err("[controller]\ngamma_f = -1e300"), "controller.gamma_f: expected a finite value >= 0, got -1e300");
}
