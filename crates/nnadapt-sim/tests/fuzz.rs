//! The scenario front end's contract under random input (issue "Reliability", item 8):
//! `Scenario::from_toml` gives a scenario or a `ConfigError` in the project's
//! words; a scenario's `to_toml()` reads back to the same resolved scenario;
//! `build()` gives an experiment or a `ConfigError`; a run gives a result or
//! a `SimError`; nothing panics.
//!
//! The generator and the check live in [`harness`], shared with
//! `examples/fuzz_scenario.rs` (which `#[path]`-includes this file) so that
//! there is one copy: this test runs a short deterministic campaign in CI,
//! `scripts/fuzz.sh` a long one.

// The example uses the harness only; the tests below use part of it.
#![allow(dead_code)]

pub mod harness {
    use std::cell::{Cell, RefCell};
    use std::panic::{catch_unwind, AssertUnwindSafe};

    use nnadapt_sim::{ConfigError, Scenario};

    macro_rules! paper {
        ($($id:literal),*) => { [$(include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/", $id, ".toml"))),*] };
    }
    /// The six paper scenarios: the seeds of the mutations.
    pub const PAPER: [&str; 6] = paper!("2a", "2b", "2c", "3a", "3b", "3c");

    /// Runs with more RK4 steps than this are skipped (time box).
    pub const MAX_STEPS: f64 = 20_000.0;
    /// ... and so are runs with more than this many steps × adaptive states
    /// (a 10^6-centre grid is valid but takes minutes per run).
    pub const MAX_WORK: f64 = 2e7;

    /// serde's own wording, which the scenario's deserializer must never show (see `de.rs`).
    pub const SERDE_WORDS: [&str; 14] = [
        "invalid type", "invalid value", "invalid length", "struct ", "expected usize", "expected u64",
        "expected f64", "newtype", "unknown variant", "unknown field", "a sequence", "a map", "u64 value", "as i128",
    ];

    /// splitmix64: small, seedable, and the same on every platform; `bad`
    /// is how often the structured generator picks an invalid value (per input).
    pub struct Rng {
        state: u64,
        bad: f64,
    }

    impl Rng {
        pub fn new(seed: u64) -> Self {
            Rng { state: seed, bad: 0.0 }
        }
        pub fn next_u64(&mut self) -> u64 {
            self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        pub fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n.max(1) as u64) as usize
        }
        pub fn chance(&mut self, p: f64) -> bool {
            self.unit() < p
        }
        /// Uniform in [0, 1).
        pub fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }
        pub fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
            xs[self.below(xs.len())]
        }
        /// Time for an invalid value?
        pub fn bad(&mut self, weight: f64) -> bool {
            self.chance(self.bad * weight)
        }
        /// `good` usually, one of `bad` at the rate of invalid values.
        pub fn good_or<T: Copy>(&mut self, good: &[T], bad: &[T]) -> T {
            if self.bad(0.3) {
                self.pick(bad)
            } else {
                self.pick(good)
            }
        }
    }

    /// The seed of input `index` of a campaign seeded `seed`: any input replays alone.
    pub fn input_seed(seed: u64, index: u64) -> u64 {
        Rng::new(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
    }

    /// One input: scenario text (or, with `urdf`, a URDF document), `--set` overrides, overrides
    /// applied later (`Scenario::with_overrides`, the Python `set`), and whether to record a trace.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Input {
        pub text: String,
        pub overrides: Vec<String>,
        pub later: Vec<String>,
        pub trace: bool,
        pub urdf: bool,
    }

    impl Input {
        /// As Rust source for a regression test, and readable.
        pub fn describe(&self) -> String {
            format!("text: {:?}\noverrides: {:?}\nlater: {:?}\ntrace: {}\nurdf: {}\n--- text as written:\n{}\n", self.text, self.overrides, self.later, self.trace, self.urdf, self.text)
        }
    }

    // ------------------------------------------------------------ vocabulary

    const WORDS: [&str; 30] = [
        "nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn", "two_link", "constant", "sines", "viscous", "coulomb",
        "position_sine", "disturbance", "per_joint", "stacked", "box", "continuous", "sampled", "l1", "l2", "m1", "m2", "gravity",
        "q1", "q2", "qd1", "qd2", "q3", "qd0", "pid", "three_link",
    ];
    const ODD_STRINGS: [&str; 14] =
        ["", " ", "0.5", "true", "Δθ", "🤖", "\u{0}", "\u{202e}lrt", "a\nb", "ünïcödé", "中文", "\u{feff}", "a/b", ".."];
    /// Every key of the schema (docs/scenarios.md), for replacements and random tables.
    const KEYS: [&str; 72] = [
        "name", "description", "plant", "initial", "reference", "controller", "sim", "metrics", "uncertainty", "events", "model", "l1",
        "l2", "m1", "m2", "gravity", "q", "qd", "kind", "value", "offset", "amplitude", "frequency", "phase", "gamma_f", "gamma_g",
        "f_max", "g_min", "g_max", "projection", "theta_f0", "theta_g0", "law_sign", "gains", "q_lyap", "f_inputs", "g_inputs", "rbf",
        "normalized", "position", "velocity", "inputs", "min", "max", "centres", "width", "gravity_compensation", "lambda", "kd",
        "gamma", "p_hat0", "p_min", "p_max", "hidden", "kv", "horizon", "dt", "loop", "control_period", "trace_every",
        "metrics_window", "max_steps", "max_trace_bytes", "check_plausibility", "threshold", "f", "g", "kappa", "robust_gain",
        "z_max", "init_scale", "seed",
    ];
    const UNKNOWN_KEYS: [&str; 10] = ["horzion", "gama_f", "kp", "foo", "\"\"", "\"é\"", "\"键\"", "\"a b\"", "x.y", "controler"];
    /// Dotted key paths for `--set` (list entries by index, as `set_path` reads them).
    const PATHS: [&str; 42] = [
        "name", "description", "plant", "plant.model", "plant.m2", "plant.l1", "plant.gravity", "initial.q", "initial.q.0", "initial.qd.1",
        "reference", "reference.kind", "reference.value", "reference.amplitude.0.1", "controller", "controller.kind", "controller.gamma_f",
        "controller.g_min", "controller.gains.1.0", "controller.q_lyap.0.1.1", "controller.projection", "controller.rbf.position.centres",
        "controller.rbf.inputs.qd1.max", "controller.rbf.normalized", "controller.hidden", "controller.gamma", "controller.model.m2",
        "controller.f_inputs.0", "sim", "sim.horizon", "sim.dt", "sim.loop", "sim.control_period", "sim.trace_every",
        "sim.metrics_window", "sim.max_steps", "sim.check_plausibility", "metrics.threshold", "uncertainty", "uncertainty.0.coeff", "events", "events.0.t",
    ];
    const HEADERS: [&str; 16] = [
        "[plant]", "[initial]", "[reference]", "[controller]", "[controller.rbf]", "[controller.rbf.position]", "[controller.model]",
        "[controller.rbf.inputs.qd1]", "[sim]", "[metrics]", "[[uncertainty]]", "[[events]]", "[[sim]]", "[controller.gains]", "[]",
        "[sim",
    ];
    const NUMBERS: [&str; 36] = [
        "0", "-0", "0.0", "-0.0", "1e308", "-1e308", "1.7976931348623157e308", "1e-320", "5e-324", "-1e-320", "9223372036854775807",
        "-9223372036854775808", "9223372036854775808", "99999999999999999999999", "nan", "+nan", "-nan", "inf", "+inf", "-inf",
        "1e309", "0x7fffffffffffffff", "0o777", "0b1", "1_000", "1e-9", "1e9", "3", "-1", "0.5", "2", "1e400", "4294967296",
        "18446744073709551615", "1.", ".5",
    ];

    // ------------------------------------------------------------ values

    fn quoted(s: &str) -> String {
        toml::Value::String(s.to_string()).to_string()
    }

    fn unicode_string(r: &mut Rng) -> String {
        (0..r.below(8)).filter_map(|_| char::from_u32(r.pick(&[0x20, 0x7f, 0xe9, 0x394, 0x4e2d, 0x1f916, 0x202e, 0xfeff, 0x10ffff, 0x300]) + r.below(3) as u32)).collect()
    }

    /// A number as TOML text: an extreme literal, or a plausible value.
    fn number_lit(r: &mut Rng) -> String {
        match r.below(4) {
            0 => r.pick(&NUMBERS).to_string(),
            1 => format!("{}", r.below(12) as i64 - 2),
            _ => format!("{:?}", r.range(-10.0, 10.0)),
        }
    }

    /// Any TOML value as text, of any type, nested up to `depth`.
    fn value_lit(r: &mut Rng, depth: usize) -> String {
        match r.below(if depth == 0 { 5 } else { 8 }) {
            0 | 1 => number_lit(r),
            2 => quoted(r.pick(&WORDS)),
            3 => match r.below(3) {
                0 => quoted(r.pick(&ODD_STRINGS)),
                1 => quoted(&unicode_string(r)),
                _ => r.pick(&["true", "false", "1979-05-27T07:32:00Z", "07:32:00", "'lit'", "'''multi\nline'''"]).to_string(),
            },
            4 => format!("[{}]", (0..r.below(4)).map(|_| number_lit(r)).collect::<Vec<_>>().join(", ")),
            5 | 6 => format!("[{}]", (0..r.below(4)).map(|_| value_lit(r, depth - 1)).collect::<Vec<_>>().join(", ")),
            _ => {
                let keys: Vec<String> = (0..r.below(3)).map(|_| format!("{} = {}", r.pick(&KEYS), value_lit(r, depth - 1))).collect();
                format!("{{{}}}", keys.join(", "))
            }
        }
    }

    /// A parsed random value (a string when the text is not a TOML value).
    fn wild(r: &mut Rng) -> toml::Value {
        let lit = value_lit(r, 2);
        match format!("v = {lit}").parse::<toml::Table>() {
            Ok(mut t) => t.remove("v").unwrap_or(toml::Value::Boolean(true)),
            Err(_) => toml::Value::String(lit),
        }
    }

    /// Deep nesting: lists, inline tables or dotted keys, past the parser's recursion limit at times.
    fn deep(r: &mut Rng) -> String {
        let d = 1 + r.below(400);
        match r.below(3) {
            0 => format!("{}1{}", "[".repeat(d), "]".repeat(d)),
            1 => format!("{}1{}", "{a = ".repeat(d), "}".repeat(d)),
            _ => format!("{{{} = 1}}", vec!["a"; d].join(".")),
        }
    }

    // ------------------------------------------------------------ (a) mutations of the paper files

    /// Splits `k = v` lines.
    fn split_kv(line: &str) -> Option<(&str, &str)> {
        let (k, v) = line.split_once('=')?;
        (!k.trim_start().starts_with('#') && !k.contains('[')).then_some((k, v))
    }

    fn mutate(r: &mut Rng, text: &str) -> String {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = r.below(lines.len());
        match r.below(14) {
            0 => drop(lines.remove(i)),
            1 => {
                let l = lines[i].clone();
                lines.insert(r.below(lines.len() + 1), l);
            }
            2 => lines[i] = r.pick(&PAPER).lines().nth(r.below(30)).unwrap_or("").to_string(),
            3 | 4 => {
                // A value replaced by one of any type, or an extreme number.
                if let Some((k, _)) = split_kv(&lines[i]) {
                    let v = if r.chance(0.5) { r.pick(&NUMBERS).to_string() } else { value_lit(r, 2) };
                    lines[i] = format!("{k}= {v}");
                }
            }
            5 => {
                if let Some((_, v)) = split_kv(&lines[i]) {
                    let k = if r.chance(0.7) { r.pick(&KEYS) } else { r.pick(&UNKNOWN_KEYS) };
                    lines[i] = format!("{k} ={v}");
                }
            }
            6 => {
                // A type flip: number ↔ string ↔ list ↔ table.
                if let Some((k, v)) = split_kv(&lines[i]) {
                    let v = v.trim();
                    let flipped = match r.below(4) {
                        0 => quoted(v),
                        1 => v.trim_matches('"').to_string(),
                        2 => format!("[{v}]"),
                        _ => format!("{{ x = {v} }}"),
                    };
                    lines[i] = format!("{k}= {flipped}");
                }
            }
            7 => lines.insert(i, format!("{} = {}", r.pick(&UNKNOWN_KEYS), value_lit(r, 1))),
            8 => {
                // A wrong or other `kind` (or `model`, `projection`, `loop`, `param`).
                let tags = ["kind", "model", "projection", "loop", "param"];
                if let Some(j) = lines.iter().position(|l| tags.iter().any(|t| l.trim_start().starts_with(t)) && r.chance(0.5)) {
                    let (k, _) = lines[j].split_once('=').unwrap_or(("kind ", ""));
                    let v = if r.chance(0.8) { quoted(r.pick(&WORDS)) } else { value_lit(r, 1) };
                    lines[j] = format!("{k}= {v}");
                }
            }
            9 => lines[i] = r.pick(&HEADERS).to_string(),
            10 => lines.insert(i, format!("{} = {}", r.pick(&KEYS), deep(r))),
            11 => {
                let s = unicode_string(r);
                lines[i].insert_str(0, &s);
            }
            12 => {
                // One character replaced by TOML punctuation.
                let chars: Vec<char> = lines[i].chars().collect();
                if !chars.is_empty() {
                    let j = r.below(chars.len());
                    let c = r.pick(&['=', '[', ']', '"', '#', '\'', '.', ',', '{', '}', '\\', ' ']);
                    lines[i] = chars[..j].iter().chain([&c]).chain(&chars[j + 1..]).collect();
                }
            }
            _ => {
                // Two lines swapped (a key moves to another table).
                let j = r.below(lines.len());
                lines.swap(i, j);
            }
        }
        let mut out = lines.join("\n");
        if r.chance(0.05) {
            // Truncation at a random byte (moved back to a char boundary: the input is a &str).
            let mut cut = r.below(out.len() + 1);
            while !out.is_char_boundary(cut) {
                cut -= 1;
            }
            out.truncate(cut);
        }
        out
    }

    // ------------------------------------------------------------ (b) structured random scenarios

    fn num(x: f64) -> toml::Value {
        toml::Value::Float(x)
    }

    fn list(xs: impl IntoIterator<Item = toml::Value>) -> toml::Value {
        toml::Value::Array(xs.into_iter().collect())
    }

    fn per_joint(r: &mut Rng, lo: f64, hi: f64) -> toml::Value {
        let n = if r.bad(0.3) { r.below(4) } else { 2 };
        list((0..n).map(|_| num(r.range(lo, hi))))
    }

    fn string(s: &str) -> toml::Value {
        toml::Value::String(s.to_string())
    }

    /// Numbers inside `v` replaced by extreme ones at times (in place, at any depth).
    fn spoil(r: &mut Rng, v: &mut toml::Value) {
        const FLOATS: [f64; 12] = [0.0, -0.0, 1e308, -1e308, 1e-320, -1e-320, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MIN_POSITIVE, f64::EPSILON, 1e15];
        const INTS: [i64; 7] = [0, -1, i64::MAX, i64::MIN, 1 << 32, 1_000_000, 101];
        match v {
            toml::Value::Float(x) if r.bad(0.05) => *x = r.pick(&FLOATS),
            toml::Value::Integer(i) if r.bad(0.1) => *i = r.pick(&INTS),
            toml::Value::Array(a) => a.iter_mut().for_each(|x| spoil(r, x)),
            _ => {}
        }
    }

    /// A table with each (key, value) kept with probability `p`, but the
    /// first `req` (a tag, required keys) always, unless invalid; a value replaced by a wild one at times.
    fn table(r: &mut Rng, p: f64, req: usize, entries: Vec<(&str, toml::Value)>) -> toml::Value {
        let mut t = toml::Table::new();
        for (i, (k, v)) in entries.into_iter().enumerate() {
            if if i < req { !r.bad(0.3) } else { r.chance(p) } {
                let mut v = if r.bad(0.1) { wild(r) } else { v };
                spoil(r, &mut v);
                t.insert(k.to_string(), v);
            }
        }
        if r.bad(0.2) {
            t.insert(r.pick(&UNKNOWN_KEYS).trim_matches('"').to_string(), wild(r));
        }
        toml::Value::Table(t)
    }

    fn gains(r: &mut Rng) -> toml::Value {
        list((0..2).map(|_| list([num(r.range(0.0, 50.0)), num(r.range(0.0, 20.0))])))
    }

    fn axis(r: &mut Rng) -> toml::Value {
        let (lo, hi) = (r.range(-8.0, 0.0), r.range(0.0, 8.0));
        let e = vec![("min", num(lo)), ("max", num(hi)), ("centres", toml::Value::Integer(r.below(6) as i64)), ("width", num(r.range(0.0, 3.0)))];
        table(r, 0.5, 0, e)
    }

    fn inputs(r: &mut Rng) -> toml::Value {
        list((0..2).map(|_| list((0..1 + r.below(3)).map(|_| string(r.good_or(&["q1", "q2", "qd1", "qd2"], &["q3", "qd0", "x", ""]))))))
    }

    fn model(r: &mut Rng) -> toml::Value {
        let e = ["l1", "l2", "m1", "m2", "gravity"].iter().map(|&k| (k, num(r.range(0.1, 10.0)))).collect();
        table(r, 0.3, 0, e)
    }

    fn controller(r: &mut Rng) -> toml::Value {
        let kind = r.pick(&["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn", "operational_space"]);
        let mut e = vec![("kind", string(kind))];
        let p5 = |r: &mut Rng| list((0..5).map(|_| num(r.range(0.0, 3.0))));
        match kind {
            "nn_adaptive" => {
                let rbf = vec![("normalized", toml::Value::Boolean(r.chance(0.8))), ("position", axis(r)), ("velocity", axis(r))];
                let mut rbf = table(r, 0.5, 0, rbf);
                if r.chance(0.2) {
                    let sig = r.good_or(&["q1", "q2", "qd1", "qd2"], &["qd9", "x"]);
                    rbf.as_table_mut().map(|t| t.insert("inputs".into(), toml::Value::Table([(sig.to_string(), axis(r))].into_iter().collect())));
                }
                let q = r.range(1.0, 200.0);
                e.extend([
                    ("gamma_f", num(r.range(0.0, 0.1))),
                    ("gamma_g", num(r.range(0.0, 0.01))),
                    ("f_max", num(r.range(0.0, 50.0))),
                    ("g_min", num(r.range(0.0, 1.0))),
                    ("g_max", num(r.range(0.5, 5.0))),
                    ("projection", string(r.pick(&["per_joint", "stacked", "box"]))),
                    ("theta_f0", num(r.range(-1.0, 1.0))),
                    ("theta_g0", num(r.range(0.0, 3.0))),
                    ("law_sign", num(r.pick(&[1.0, -1.0, 0.0]))),
                    ("gains", gains(r)),
                    ("q_lyap", list((0..2).map(|_| list([list([num(q), num(0.0)]), list([num(0.0), num(q)])])))),
                    ("f_inputs", inputs(r)),
                    ("g_inputs", inputs(r)),
                    ("rbf", rbf),
                ]);
            }
            "pd" => e.extend([("gains", gains(r)), ("gravity_compensation", toml::Value::Boolean(r.chance(0.5))), ("model", model(r))]),
            "computed_torque" => e.extend([("gains", gains(r)), ("model", model(r))]),
            "operational_space" => e.extend([
                ("gains", list([num(r.range(0.0, 50.0)), num(r.range(0.0, 20.0))])),
                ("posture_gains", list([num(r.range(0.0, 50.0)), num(r.range(0.0, 20.0))])),
                ("orientation", toml::Value::Boolean(r.bad(0.2))),
                ("damping", num(r.range(0.0, 0.1))),
                ("model", model(r)),
            ]),
            "slotine_li" => {
                let gamma = if r.chance(0.5) { num(r.range(0.0, 5.0)) } else { p5(r) };
                let (lo, hi) = (p5(r), list((0..5).map(|_| num(r.range(2.0, 10.0)))));
                e.extend([
                    ("lambda", per_joint(r, 0.0, 10.0)),
                    ("kd", per_joint(r, 0.0, 40.0)),
                    ("gamma", gamma),
                    ("p_hat0", p5(r)),
                    ("p_min", lo),
                    ("p_max", hi),
                    ("model", model(r)),
                ]);
            }
            _ => e.extend([
                ("hidden", toml::Value::Integer(r.good_or(&[1, 5, 10, 20], &[0, 10_001, -1]))),
                ("lambda", per_joint(r, 0.0, 10.0)),
                ("kv", per_joint(r, 0.0, 40.0)),
                ("f", num(r.range(0.0, 20.0))),
                ("g", num(r.range(0.0, 20.0))),
                ("kappa", num(r.range(0.0, 1.0))),
                ("robust_gain", num(r.range(0.0, 0.1))),
                ("z_max", num(r.range(0.0, 20.0))),
                ("init_scale", num(r.range(0.0, 1.0))),
                ("seed", toml::Value::Integer(r.below(1000) as i64)),
            ]),
        }
        // Without its kind, the table is read as nn_adaptive's.
        table(r, 0.4, 1, e)
    }

    fn term(r: &mut Rng) -> toml::Value {
        let kind = r.pick(&["viscous", "coulomb", "position_sine", "disturbance"]);
        let mut e = vec![("kind", string(kind))];
        match kind {
            "viscous" | "coulomb" => e.push(("coeff", per_joint(r, 0.0, 3.0))),
            "position_sine" => e.extend([("amplitude", per_joint(r, 0.0, 2.0)), ("frequency", per_joint(r, 0.0, 5.0))]),
            _ => e.extend(["constant", "amplitude", "frequency", "phase"].map(|k| (k, per_joint(r, -2.0, 2.0)))),
        }
        table(r, 1.0, 1, e)
    }

    fn structured(r: &mut Rng) -> String {
        r.bad = r.pick(&[0.0, 0.0, 0.02, 0.1, 0.3]);
        let horizon = r.pick(&[0.001, 0.01, 0.05, 0.1, 0.5, 1.0, 2.0, 5.0, 30.0]);
        let dt = r.pick(&[1e-3, 1e-3, 5e-4, 1e-4, 2e-3, 0.01, 0.05]);
        let reference = if r.chance(0.4) {
            let e = vec![("kind", string("constant")), ("value", per_joint(r, -2.0, 2.0))];
            table(r, 0.8, 1, e)
        } else if r.chance(0.15) {
            // Waypoints (planned by Ruckig, or through given times) and sequences.
            let points = list((0..1 + r.below(3)).map(|_| per_joint(r, -1.5, 1.5)));
            let e = if r.chance(0.5) {
                vec![("kind", string("waypoints")), ("points", points), ("max_velocity", num(r.range(0.0, 3.0))), ("dwell", num(r.range(0.0, 0.5)))]
            } else {
                let seg = |r: &mut Rng| toml::Value::Table([("kind".to_string(), string("constant")), ("duration".to_string(), num(r.range(0.0, 1.0))), ("value".to_string(), per_joint(r, -1.0, 1.0))].into_iter().collect());
                vec![("kind", string("sequence")), ("segments", list((0..1 + r.below(3)).map(|_| seg(r)))), ("blend", num(r.range(0.0, 0.5)))]
            };
            table(r, 0.7, 1, e)
        } else {
            // One shape (2 joints × k sines) for all three, unless invalid.
            let k = 1 + r.below(3);
            let rows = |r: &mut Rng, lo, hi| list((0..2).map(|_| list((0..if r.bad(0.2) { r.below(4) } else { k }).map(|_| num(r.range(lo, hi))))));
            let e = vec![("kind", string("sines")), ("amplitude", rows(r, 0.0, 2.0)), ("frequency", rows(r, 0.0, 3.0)), ("offset", per_joint(r, -1.0, 1.0)), ("phase", rows(r, 0.0, 3.0))];
            table(r, 0.6, 3, e)
        };
        let plant = model(r);
        let plant = match plant {
            toml::Value::Table(mut t) => {
                t.insert("model".into(), string(r.good_or(&["two_link"], &["three_link", ""])));
                toml::Value::Table(t)
            }
            other => other,
        };
        let sampled = r.chance(0.4);
        let sim = vec![
            ("horizon", num(horizon)),
            ("dt", num(dt)),
            ("loop", string(if sampled { "sampled" } else { "continuous" })),
            ("control_period", num(dt * r.good_or(&[1.0, 2.0, 5.0], &[2.5, 0.0, -1.0]))),
            ("trace_every", toml::Value::Integer(r.good_or(&[1, 2, 10], &[0, -1]))),
            ("metrics_window", num(r.range(0.0, 10.0))),
            ("check_plausibility", toml::Value::Boolean(r.chance(0.5))),
            ("max_steps", toml::Value::Integer(r.pick(&[0, 100, 100_000, i64::MAX]))),
        ];
        let events = (0..r.below(3))
            .map(|_| {
                let e = vec![("param", string(r.good_or(&["l1", "l2", "m1", "m2", "gravity"], &["m3", "L1"]))), ("t", num(if r.bad(0.3) { -1.0 } else { r.range(0.0, horizon) })), ("value", num(if r.bad(0.3) { -1.0 } else { r.range(0.1, 5.0) }))];
                table(r, 1.0, 3, e)
            })
            .collect::<Vec<_>>();
        let initial = vec![("q", per_joint(r, -3.0, 3.0)), ("qd", per_joint(r, -5.0, 5.0))];
        let initial = table(r, 0.7, 0, initial);
        let metrics = vec![("threshold", num(r.range(0.0, 0.2)))];
        let metrics = table(r, 0.5, 0, metrics);
        let mut sim = table(r, 0.6, 2, sim);
        if let (false, false, Some(t)) = (sampled, r.bad(0.3), sim.as_table_mut()) {
            t.remove("control_period");
        }
        // Name, sim (horizon and dt: the default 30 s × 1 ms is past the time box) and controller kept.
        let top = vec![
            ("name", string(r.good_or(&["fuzz", "run-2", "Δθ"], &ODD_STRINGS))),
            ("sim", sim),
            ("controller", controller(r)),
            ("plant", plant),
            ("initial", initial),
            ("reference", reference),
            ("metrics", metrics),
            ("uncertainty", list((0..r.below(4)).map(|_| term(r)))),
            ("events", list(events)),
        ];
        let t = table(r, 0.7, 3, top);
        toml::to_string(&t).unwrap_or_default()
    }

    // ------------------------------------------------------------ overrides

    fn override_spec(r: &mut Rng) -> String {
        let key = match r.below(20) {
            0 => r.pick(&["", ".", "a..b", "sim.", ".sim", "sim.horizon.x", "controller.rbf.inputs", "x", "initial.q.5", "initial.q.-1", "initial.q.a", " sim . dt "]).to_string(),
            // A long key path (kept well below the depth that overflows the stack: see the ignored test below).
            1 => format!("controller.rbf.inputs.qd1.{}", vec!["a"; r.below(200)].join(".")),
            _ => r.pick(&PATHS).to_string(),
        };
        let value = match r.below(8) {
            0 => r.pick(&["", "[", "{", "not a value", "1 2", "= 3", "\"unterminated", "1\nv2 = 3"]).to_string(),
            1 => format!("{{kind = {}}}", quoted(r.pick(&["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn", "pid"]))),
            2 => deep(r),
            _ => value_lit(r, 2),
        };
        if r.chance(0.03) {
            key
        } else {
            format!("{key}={value}")
        }
    }

    // ------------------------------------------------------------ (c) URDF documents

    /// The bundled URDFs: the seeds of the URDF mutations.
    pub const URDFS: [&str; 3] = [
        include_str!("../models/two_link.urdf"),
        include_str!("../models/ur5.urdf"),
        include_str!("../models/panda.urdf"),
    ];

    /// A URDF-shaped mutation: an attribute value replaced (extreme numbers, other names), a name
    /// given twice, a second root, deep nesting (past the parser's bound at times), an element cut.
    fn mutate_urdf(r: &mut Rng, text: &str) -> String {
        let mut t = text.to_string();
        match r.below(8) {
            0 | 1 => {
                // An attribute value: `="..."` at a random place.
                let at: Vec<usize> = t.match_indices("=\"").map(|(i, _)| i + 2).collect();
                if let Some(&a) = at.get(r.below(at.len().max(1))) {
                    let end = t[a..].find('"').map_or(t.len(), |e| a + e);
                    let v = match r.below(4) {
                        0 => r.pick(&NUMBERS).to_string(),
                        1 => format!("{} {} {}", r.pick(&NUMBERS), r.pick(&NUMBERS), r.pick(&NUMBERS)),
                        2 => r.pick(&["joint1", "link1", "panda_joint1", "base_link", "world", "revolute", "floating", "ball"]).to_string(),
                        _ => unicode_string(r),
                    };
                    t.replace_range(a..end, &v);
                }
            }
            2 => {
                // Two elements of one name.
                let names: Vec<&str> = t.match_indices("name=\"").filter_map(|(i, _)| t[i + 6..].split('"').next()).collect();
                if names.len() > 1 {
                    let (a, b) = (r.pick(&names).to_string(), r.pick(&names).to_string());
                    t = t.replacen(&format!("name=\"{a}\""), &format!("name=\"{b}\""), 1);
                }
            }
            3 => t.push_str(r.pick(&["<robot name='b'><link name='x'/></robot>", "<robot/>", "<x/>", "</robot>", "<robot>"])),
            4 => {
                let d = r.pick(&[2, 10, 255, 256, 257, 300, 20_000]);
                let tag = r.pick(&["x", "link", "joint", "inertial", "robot", "origin"]);
                let deep = format!("{}{}", format!("<{tag}>").repeat(d), format!("</{tag}>").repeat(if r.chance(0.8) { d } else { d / 2 }));
                let at = t.find("</robot>").unwrap_or(t.len());
                t.insert_str(at, &deep);
            }
            5 => {
                // An element (or the rest of the file) cut at a random byte.
                let mut cut = r.below(t.len() + 1);
                while !t.is_char_boundary(cut) {
                    cut -= 1;
                }
                t.truncate(cut);
            }
            6 => t = t.replace("<inertia ", r.pick(&["<inertia ixx=\"inf\" ", "<inertia ", "<x "])),
            _ => t = mutate(r, &t), // line-level: deleted, duplicated, swapped, unicode, punctuation
        }
        t
    }

    /// Input `seed`: (a) 1 to 4 mutations of a paper file, or (b) a structured random scenario, lightly
    /// mutated at times, or (c) one in ten, 1 to 3 mutations of a bundled URDF.
    pub fn generate(seed: u64) -> Input {
        let mut r = Rng::new(seed);
        if r.chance(0.1) {
            let mut t = r.pick(&URDFS).to_string();
            for _ in 0..1 + r.below(3) {
                t = mutate_urdf(&mut r, &t);
            }
            return Input { text: t, overrides: vec![], later: vec![], trace: false, urdf: true };
        }
        let mut overrides = Vec::new();
        let text = if r.chance(0.5) {
            let mut t = r.pick(&PAPER).to_string();
            for _ in 0..1 + r.below(4) {
                t = mutate(&mut r, &t);
            }
            // A short horizon, so that mutants that build also run within the time box.
            if r.chance(0.6) {
                overrides.push(format!("sim.horizon={}", r.pick(&["0.01", "0.1", "1.0", "2.5", "15.01"])));
            }
            t
        } else {
            let t = structured(&mut r);
            if r.chance(0.15) {
                mutate(&mut r, &t)
            } else {
                t
            }
        };
        for _ in 0..r.pick(&[0, 0, 0, 0, 0, 1, 1, 2, 3]) {
            overrides.push(override_spec(&mut r));
        }
        let later = (0..r.pick(&[0, 0, 0, 0, 0, 1, 2])).map(|_| override_spec(&mut r)).collect();
        Input { text, overrides, later, trace: r.chance(0.2), urdf: false }
    }

    // ------------------------------------------------------------ the contract

    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Outcome {
        /// `from_toml` (or `with_overrides`) refused it.
        ParseError,
        /// `build` refused it.
        BuildError,
        /// Built, but past the time box.
        Skipped,
        RunOk,
        /// The run stopped with a `SimError`.
        SimError,
        /// A breach listed in [`KNOWN`].
        Known,
    }

    impl Outcome {
        pub const ALL: [Outcome; 6] = [Outcome::ParseError, Outcome::BuildError, Outcome::Skipped, Outcome::RunOk, Outcome::SimError, Outcome::Known];
    }

    /// Breaches found by this fuzzer in code it does not own, reported and
    /// not fixed here: counted apart (so that a campaign still finds new
    /// ones), each with an ignored regression test below. A fix removes its entry.
    pub const KNOWN: [&str; 3] = [
        // A TOML integer past i64 (`x = 9223372036854775808`, `x = 18446744073709551616`): the toml
        // crate's wording in Rust types is passed through by `syntax_error` (src/scenario.rs).
        "u64 value was too large",
        "as i128, expected any valid TOML value",
        // A sampled loop whose control_period exceeds the horizon: build() accepts it and the
        // loop integrates the whole period, past the horizon and the max_steps budget (src/build.rs).
        "RK4 steps for horizon / dt",
    ];

    /// What one input did; `kind` is the controller of a built experiment.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Report {
        pub outcome: Outcome,
        pub kind: Option<&'static str>,
    }

    fn config_error_ok(e: &ConfigError, at: &str) -> Result<(), String> {
        let shown = e.to_string();
        if e.message.trim().is_empty() {
            return Err(format!("{at}: a ConfigError with an empty message (path {:?})", e.path));
        }
        match SERDE_WORDS.iter().find(|w| shown.contains(*w)) {
            Some(w) => Err(format!("{at}: serde wording {w:?} in the message: {shown}")),
            None => Ok(()),
        }
    }

    /// The contract on a URDF document: `urdf::parse` gives links or a `ConfigError` naming the file
    /// (the parser never sees nesting past its bound: no stack overflow); `ChainModel::build` gives a
    /// model or a `ConfigError`; the model's CRBA and ABA at rest return (finite or a `false`), no panic.
    fn check_urdf(text: &str) -> Result<Report, String> {
        use nnadapt_core::plant::{ChainModel, ChainOptions};
        let report = |outcome| Ok(Report { outcome, kind: None });
        let desc = match nnadapt_sim::urdf::parse(text, "fuzz.urdf") {
            Ok(d) => d,
            Err(e) if e.message.starts_with("fuzz.urdf: ") && e.message.len() > 11 => return report(Outcome::ParseError),
            Err(e) => return Err(format!("urdf::parse: a message that does not name the file: {e}")),
        };
        let model = match ChainModel::build(&desc, &ChainOptions { gravity: [0.0, 0.0, -9.81], ..Default::default() }) {
            Ok(m) => m,
            Err(e) => return config_error_ok(&e, "ChainModel::build").and(report(Outcome::BuildError)),
        };
        let mut d = model.make_data();
        let n = model.nq();
        let (zero, mut m, mut qdd) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n]);
        model.crba(&mut d, &zero, &mut m);
        let _ = model.aba(&mut d, &zero, &zero, &zero, &mut qdd);
        report(Outcome::RunOk)
    }

    /// Checks the contract on one input, without catching panics (see [`run_one`]).
    pub fn check(input: &Input) -> Result<Report, String> {
        if input.urdf {
            return check_urdf(&input.text);
        }
        let report = |outcome, kind| Ok(Report { outcome, kind });
        let mut sc = match Scenario::from_toml(&input.text, &input.overrides, "fuzz") {
            Ok(sc) => sc,
            Err(e) => return config_error_ok(&e, "from_toml").and(report(Outcome::ParseError, None)),
        };
        // `show` prints what reads back: the same resolved scenario (NaN equal to NaN, hence Debug).
        let resolved = match sc.resolve() {
            Ok(r) => r,
            Err(e) => return config_error_ok(&e, "resolve").and(report(Outcome::BuildError, None)),
        };
        let shown = resolved.to_toml();
        let again = Scenario::from_toml(&shown, &[], "other").map_err(|e| format!("to_toml() does not read back: {e}\n--- to_toml():\n{shown}"))?;
        if &again != resolved.scenario() && format!("{again:?}") != format!("{:?}", resolved.scenario()) {
            return Err(format!("to_toml() reads back to another scenario\n--- to_toml():\n{shown}\n--- read back:\n{again:?}"));
        }
        if !input.later.is_empty() {
            sc = match sc.with_overrides(&input.later) {
                Ok(sc) => sc,
                Err(e) => return config_error_ok(&e, "with_overrides").and(report(Outcome::ParseError, None)),
            };
        }
        let exp = match sc.build() {
            Ok(exp) => exp,
            Err(e) => return config_error_ok(&e, "build").and(report(Outcome::BuildError, None)),
        };
        let kind = Some(exp.controller.kind());
        // The loop's own count (periods × RK4 substeps), which the budgets of `build` must bound:
        // within one control period of horizon / dt, so at most twice it.
        let (asked, steps) = (exp.sim.horizon / exp.sim.dt, exp.sim.nperiods() as f64 * exp.sim.substeps() as f64);
        if steps > 2.0 * asked + 1.0 {
            return Err(format!("the loop takes {steps:e} RK4 steps for horizon / dt = {asked:e} (control_period = {})", exp.sim.control_period));
        }
        if !(steps <= MAX_STEPS) || steps * exp.state_len() as f64 > MAX_WORK {
            return report(Outcome::Skipped, kind);
        }
        match nnadapt_sim::run(&exp, input.trace) {
            Ok(res) if res.final_state.len() != exp.state_len() => {
                Err(format!("final_state has {} entries, the controller {}", res.final_state.len(), exp.state_len()))
            }
            Ok(_) => report(Outcome::RunOk, kind),
            Err(e) if e.signal.is_empty() || e.reason.is_empty() => Err(format!("a SimError without its signal or reason: {e:?}")),
            Err(_) => report(Outcome::SimError, kind),
        }
    }

    thread_local! {
        static IN_CHECK: Cell<bool> = const { Cell::new(false) };
        static PANIC: RefCell<String> = const { RefCell::new(String::new()) };
    }

    /// Keeps the message and location of a panic inside [`run_one`] (and
    /// silences it); other panics go to the default hook as usual.
    pub fn install_panic_hook() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let default = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if IN_CHECK.with(Cell::get) {
                    PANIC.with(|p| *p.borrow_mut() = info.to_string());
                } else {
                    default(info);
                }
            }));
        });
    }

    /// [`check`] with panics caught: `Err` holds a panic ("panicked at file:line: message") or a broken contract.
    pub fn run_one(input: &Input) -> Result<Report, String> {
        install_panic_hook();
        IN_CHECK.with(|c| c.set(true));
        let out = catch_unwind(AssertUnwindSafe(|| check(input)));
        IN_CHECK.with(|c| c.set(false));
        let out = match out {
            Ok(r) => r,
            Err(_) => Err(PANIC.with(|p| p.borrow().clone())),
        };
        match out {
            Err(msg) if KNOWN.iter().any(|k| msg.contains(k)) => Ok(Report { outcome: Outcome::Known, kind: None }),
            other => other,
        }
    }
}

#[cfg(test)]
use harness::{generate, input_seed, run_one, Input, Outcome};

/// The CI campaign: a fixed seed, every input keeps the contract, and the
/// generator reaches every outcome and every controller kind.
#[test]
fn the_contract_holds_on_a_short_campaign() {
    const SEED: u64 = 0x5EED_2026;
    const EXECS: u64 = 3_000;
    let t0 = std::time::Instant::now();
    let mut counts = [0usize; 6];
    let mut kinds = std::collections::BTreeMap::new();
    let mut failures = Vec::new();
    let mut urdf_counts = [0usize; 6];
    for i in 0..EXECS {
        let s = input_seed(SEED, i);
        let input = generate(s);
        match run_one(&input) {
            Ok(rep) => {
                counts[Outcome::ALL.iter().position(|&o| o == rep.outcome).unwrap()] += 1;
                if input.urdf {
                    urdf_counts[Outcome::ALL.iter().position(|&o| o == rep.outcome).unwrap()] += 1;
                }
                if let (Some(k), Outcome::RunOk | Outcome::SimError) = (rep.kind, rep.outcome) {
                    *kinds.entry(k).or_insert(0) += 1;
                }
            }
            Err(msg) => failures.push(format!("input seed {s:#x} (replay: scripts/fuzz.sh --replay {s:#x}):\n{msg}\n{}", input.describe())),
        }
    }
    eprintln!("{EXECS} inputs in {:.1} s: {:?} = {counts:?}; runs by controller: {kinds:?}", t0.elapsed().as_secs_f64(), Outcome::ALL);
    assert!(failures.is_empty(), "{} of {EXECS} inputs broke the contract; the first:\n{}", failures.len(), failures[0]);
    assert!(counts[..5].iter().all(|&n| n > 0), "every outcome is reached: {counts:?}");
    eprintln!("URDF inputs: {:?} = {urdf_counts:?}", Outcome::ALL);
    assert!(urdf_counts[..2].iter().all(|&n| n > 0) && urdf_counts[3] > 0, "URDF inputs parse, fail to parse and to build: {urdf_counts:?}");
    for kind in nnadapt_sim::scenario::ControllerConfig::BUILT_IN.iter().copied() {
        assert!(kinds.get(kind).copied().unwrap_or(0) > 0, "{kind} never ran: {kinds:?}");
    }
}

#[test]
fn the_generator_is_deterministic() {
    for i in 0..50 {
        assert_eq!(generate(input_seed(7, i)), generate(input_seed(7, i)));
    }
    assert_ne!(generate(input_seed(7, 0)), generate(input_seed(8, 0)));
}

/// The paper files themselves, with a short horizon, run and keep their bounds.
#[test]
fn the_seeds_run() {
    for text in harness::PAPER {
        let input = Input { text: text.into(), overrides: vec!["sim.horizon=0.5".into()], later: vec![], trace: true, urdf: false };
        assert_eq!(run_one(&input).map(|r| r.outcome), Ok(Outcome::RunOk));
    }
}

// ---------------------------------------------------------------- regressions
//
// What the fuzzer found, reduced to a minimal input. Those in code this
// file does not own are reported and not fixed here: ignored until fixed
// (`cargo test -p nnadapt-sim --test fuzz -- --ignored` shows them).

#[cfg(test)]
fn literal(text: &str, overrides: &[&str]) -> Input {
    Input { text: text.into(), overrides: overrides.iter().map(|s| s.to_string()).collect(), later: vec![], trace: false, urdf: false }
}

#[cfg(test)]
fn urdf(text: &str) -> Input {
    Input { text: text.into(), overrides: vec![], later: vec![], trace: false, urdf: true }
}

/// The bundled URDFs themselves parse, build and move.
#[test]
fn the_urdf_seeds_build() {
    for text in harness::URDFS {
        assert_eq!(run_one(&urdf(text)).map(|r| r.outcome), Ok(Outcome::RunOk));
    }
}

/// Issue 19: a 240-kB URDF of 20,000 nested unknown elements overflowed urdf-rs's recursive parser
/// (SIGSEGV in `check`, `load_plant` and the C ABI); now refused before it, naming the bound.
#[test]
fn a_20000_deep_urdf_is_an_error_not_a_stack_overflow() {
    let text = format!("<robot name='r'><link name='a'/>{}{}</robot>", "<x>".repeat(20_000), "</x>".repeat(20_000));
    let e = nnadapt_sim::urdf::parse(&text, "deep.urdf").unwrap_err();
    assert_eq!(e.message, "deep.urdf: elements nested more than 256 deep (at byte 797); a URDF needs 4");
    assert_eq!(run_one(&urdf(&text)).map(|r| r.outcome), Ok(Outcome::ParseError));
}

/// Issue 19: accepted before, one of the two silently used; now each is named.
#[test]
fn duplicate_names_two_roots_and_inf_inertias_are_named() {
    let two = harness::URDFS[0];
    let cases = [
        (two.replace("name=\"joint2\"", "name=\"joint1\""), "t.urdf: two joints are named 'joint1' (names must be unique)".to_string()),
        (two.replace("name=\"link2\"", "name=\"link1\""), "t.urdf: two links are named 'link1' (names must be unique)".to_string()),
        (format!("{two}<robot name='b'/>"), "t.urdf: two root elements, <robot name='two_link'> and <robot name='b'> (a URDF file holds one <robot>)".to_string()),
    ];
    for (text, want) in cases {
        assert_eq!(nnadapt_sim::urdf::parse(&text, "t.urdf").unwrap_err().message, want);
    }
    let inf = two.replacen("ixx=\"0\"", "ixx=\"inf\"", 1);
    let e = nnadapt_sim::urdf::parse(&inf, "t.urdf").unwrap_err().message;
    assert!(e.ends_with("inertia ixx: expected a finite number, got inf"), "{e}");
}

#[test]
fn an_integer_past_i64_is_worded_plainly() {
    for text in ["x = 9223372036854775808", "x = 18446744073709551616"] {
        assert_eq!(harness::check(&literal(text, &[])).map(|r| r.outcome), Ok(Outcome::ParseError));
    }
}

#[test]
fn a_control_period_past_the_horizon_is_refused() {
    let input = literal("[sim]\nhorizon = 1.0\nloop = \"sampled\"\ncontrol_period = 10.0\n", &[]);
    assert_eq!(harness::check(&input).map(|r| r.outcome), Ok(Outcome::BuildError));
}

/// Found while writing the generator's deep nesting (the campaign keeps its
/// key paths to 200 segments so that the run survives): `set_path`
/// (src/scenario.rs) recurses once per segment and keeps every prefix alive,
/// so a key path of ~30,000 segments overflows an 8 MiB stack, which aborts
/// the process (no panic to catch), and takes O(n²) memory (0.5 GB at 20,000).
#[test]
fn a_very_long_override_key_path_is_an_error() {
    let path = format!("sim.{}=1", vec!["a"; 100_000].join("."));
    let input = literal("[sim]\nhorizon = 1.0\n", &[&path]);
    assert_eq!(run_one(&input).map(|r| r.outcome), Ok(Outcome::ParseError));
}
