//! [`NnAdaptive::build`]: every setting checked once, P_i solved from (12),
//! the networks built (docs/method.md §2–§4).

use std::ops::Range;

use nalgebra::DMatrix;

use super::{NnAdaptive, NnAdaptiveConfig, ProjectionKind};
use crate::error::{num, ConfigError};
use crate::lyap::solve_lyapunov;
use crate::nn::rbf::{Axis, RbfBank, Signal};

fn positive(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(path, format!("expected a finite value > 0, got {}", num(v))))
    }
}

/// The signals of `f_inputs` or `g_inputs`, parsed (`q1`, `qd2`, …).
fn parse_inputs(name: &str, lists: &[Vec<String>], nq: usize) -> Result<Vec<Vec<Signal>>, ConfigError> {
    lists
        .iter()
        .enumerate()
        .map(|(i, l)| l.iter().map(|sig| Signal::parse(sig, nq).map_err(|m| ConfigError::new(format!("{name}[{i}]"), m))).collect())
        .collect()
}

/// P_i solving A_cᵢᵀP_i + P_iA_cᵢ = −Q_i (12) with A_c = A − bK, A = [[0,1],[0,0]], b = [0,1]ᵀ.
fn lyapunov_p(i: usize, [kp, kd]: [f64; 2], qm: [[f64; 2]; 2]) -> Result<[[f64; 2]; 2], ConfigError> {
    if !(kp.is_finite() && kd.is_finite()) {
        return Err(ConfigError::new(format!("gains[{i}]"), "expected finite gains"));
    }
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -kp, -kd]);
    let q = DMatrix::from_row_slice(2, 2, &[qm[0][0], qm[0][1], qm[1][0], qm[1][1]]);
    let p = solve_lyapunov(&a, &q).map_err(|e| {
        let path = if e.message.contains("Hurwitz") { format!("gains[{i}]") } else { format!("q_lyap[{i}]") };
        ConfigError::new(path, format!("{} (K = [{kp}, {kd}])", e.message))
    })?;
    Ok([[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]])
}

impl NnAdaptive {
    /// Validates the settings for `nq` joints (defaults filled in by
    /// [`NnAdaptiveConfig::resolve`] first), solves (12) per joint, builds the networks.
    pub fn build(nq: usize, c: &NnAdaptiveConfig) -> Result<Self, ConfigError> {
        let mut s = c.clone();
        s.resolve(nq, None);
        let nan = f64::NAN;
        let (gamma_f, gamma_g) = (s.gamma_f.unwrap_or(nan), s.gamma_g.unwrap_or(nan));
        let (f_max, g_min, g_max) = (s.f_max.unwrap_or(nan), s.g_min.unwrap_or(nan), s.g_max.unwrap_or(nan));
        let theta_g0 = s.theta_g0.as_ref().map_or_else(Vec::new, |t| t.expand(nq));
        if theta_g0.len() != nq {
            return Err(ConfigError::size("theta_g0", nq, theta_g0.len()));
        }
        let (gains, q_lyap) = (s.gains.clone().unwrap_or_default(), s.q_lyap.clone().unwrap_or_default());
        let f_inputs = parse_inputs("f_inputs", s.f_inputs.as_deref().unwrap_or_default(), nq)?;
        let g_inputs = parse_inputs("g_inputs", s.g_inputs.as_deref().unwrap_or_default(), nq)?;
        for (name, len) in [("gains", gains.len()), ("q_lyap", q_lyap.len()), ("f_inputs", f_inputs.len()), ("g_inputs", g_inputs.len())] {
            if len != nq {
                return Err(ConfigError::size(name, nq, len));
            }
        }
        for (name, v) in [("gamma_f", gamma_f), ("gamma_g", gamma_g)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(name, format!("expected a finite value >= 0, got {}", num(v))));
            }
        }
        positive("f_max", f_max)?;
        positive("g_min", g_min)?;
        positive("g_max", g_max)?;
        if g_min >= g_max {
            return Err(ConfigError::new("g_min", format!("expected g_min < g_max, got g_min = {g_min} and g_max = {g_max}")));
        }
        if s.law_sign != 1.0 && s.law_sign != -1.0 {
            return Err(ConfigError::new("law_sign", format!("expected 1 or -1, got {}", s.law_sign)));
        }
        let (position_axis, velocity_axis) = (s.rbf.position.axis(), s.rbf.velocity.axis());
        position_axis.validate().map_err(|e| e.within("rbf.position"))?;
        velocity_axis.validate().map_err(|e| e.within("rbf.velocity"))?;
        let mut input_axes = Vec::with_capacity(s.rbf.inputs.len());
        for (name, a) in &s.rbf.inputs {
            let at = format!("rbf.inputs.{name}");
            let sig = Signal::parse(name, nq).map_err(|m| ConfigError::new(&at, m))?;
            let ax = a.axis();
            ax.validate().map_err(|e| e.within(&at))?;
            input_axes.push((sig, ax));
        }

        let mut p_lyap = Vec::with_capacity(nq);
        let mut law = Vec::with_capacity(nq);
        for i in 0..nq {
            let p = lyapunov_p(i, gains[i], q_lyap[i])?;
            p_lyap.push(p);
            law.push(super::law::consts(gains[i], p, s.law_sign, gamma_f, gamma_g));
        }

        let axis_of = |sig: Signal| -> Axis {
            match input_axes.iter().find(|(k, _)| *k == sig) {
                Some((_, a)) => a.clone(),
                None if matches!(sig, Signal::Q(_)) => position_axis.clone(),
                None => velocity_axis.clone(),
            }
        };
        let mut nets = Vec::with_capacity(2 * nq);
        for (name, inputs) in [("f_inputs", &f_inputs), ("g_inputs", &g_inputs)] {
            for (i, list) in inputs.iter().enumerate() {
                if list.is_empty() {
                    return Err(ConfigError::new(format!("{name}[{i}]"), "expected at least one input signal"));
                }
                for sig in list {
                    if sig.index(nq) >= 2 * nq {
                        return Err(ConfigError::new(format!("{name}[{i}]"), format!("signal {} out of range", sig.name())));
                    }
                    if name == "g_inputs" && matches!(sig, Signal::Qd(_)) {
                        return Err(ConfigError::new(
                            format!("{name}[{i}]"),
                            format!("g_ii estimates (M⁻¹)_ii, which depends on q only; got {}", sig.name()),
                        ));
                    }
                }
                nets.push(list.iter().map(|&sig| (sig.index(nq), axis_of(sig))).collect::<Vec<_>>());
            }
        }
        // The bank names a network by its index; the scenario names it by its inputs' key.
        let bank = RbfBank::build(&nets, s.rbf.normalized).map_err(|e| {
            let k: Option<usize> = e.path.strip_prefix('[').and_then(|r| r.split(']').next()).and_then(|n| n.parse().ok());
            match k {
                Some(k) if k < nq => ConfigError::new(format!("f_inputs[{k}]"), e.message),
                Some(k) => ConfigError::new(format!("g_inputs[{}]", k - nq), e.message),
                None => e,
            }
        })?;

        let ranges = |first: usize| {
            let mut out = Vec::with_capacity(nq);
            let mut at = 0;
            for i in 0..nq {
                let n = bank.size(first + i);
                out.push(at..at + n);
                at += n;
            }
            out
        };
        let f_ranges = ranges(0);
        let g_ranges = ranges(nq);
        let nf = f_ranges.last().map_or(0, |r| r.end);
        let ng = g_ranges.last().map_or(0, |r| r.end);
        let (f_groups, g_groups) = match s.projection {
            ProjectionKind::Stacked => (vec![0..nf], vec![0..ng]),
            _ => (f_ranges.clone(), g_ranges.clone()),
        };
        let bounds = Bounds { f_max, g_min, g_max };
        check_initial_weights(&s, &bounds, &theta_g0, &g_ranges, &f_groups, &g_groups)?;

        Ok(Self {
            nq,
            law,
            p_lyap,
            f_max,
            g_min,
            g_max,
            projection: s.projection,
            theta_f0: s.theta_f0,
            theta_g0,
            bank,
            uniform: {
                let (f, g) = (f_ranges[0].len(), g_ranges[0].len());
                (f_ranges.iter().all(|r| r.len() == f) && g_ranges.iter().all(|r| r.len() == g)).then_some((f, g))
            },
            f_ranges,
            g_ranges,
            f_groups,
            g_groups,
        })
    }
}

struct Bounds {
    f_max: f64,
    g_min: f64,
    g_max: f64,
}

/// Initial weights must lie in the constraint set, which must have interior; θ_g(0) is one
/// value per joint (`theta_g0`), joint i's weights at `g_ranges[i]`.
fn check_initial_weights(
    s: &NnAdaptiveConfig,
    b: &Bounds,
    theta_g0: &[f64],
    g_ranges: &[Range<usize>],
    f_groups: &[Range<usize>],
    g_groups: &[Range<usize>],
) -> Result<(), ConfigError> {
    let Bounds { f_max, g_min, g_max } = *b;
    for (i, &t) in theta_g0.iter().enumerate() {
        let at = if theta_g0.iter().all(|x| *x == t) { "theta_g0".to_string() } else { format!("theta_g0[{i}]") };
        if !t.is_finite() || t < g_min {
            return Err(ConfigError::new(at, format!("expected theta_g0 >= g_min = {g_min} (eq. 13 keeps θ_g ≥ g_m), got {t}")));
        }
        if s.projection == ProjectionKind::Box && t > g_max {
            return Err(ConfigError::new(at, format!("expected theta_g0 <= g_max = {g_max}, got {t}")));
        }
    }
    if !s.theta_f0.is_finite() {
        return Err(ConfigError::new("theta_f0", format!("expected a finite value, got {}", num(s.theta_f0))));
    }
    if s.projection == ProjectionKind::Box {
        if s.theta_f0.abs() > f_max {
            return Err(ConfigError::new("theta_f0", format!("expected |theta_f0| <= f_max = {f_max}, got {}", s.theta_f0)));
        }
        return Ok(());
    }
    // θ_g(0) weight by weight, for the norms of its groups.
    let mut init = vec![0.0; g_ranges.last().map_or(0, |r| r.end)];
    for (r, t) in g_ranges.iter().zip(theta_g0) {
        init[r.clone()].fill(*t);
    }
    for g in g_groups {
        let n = (g.len() as f64).sqrt();
        if g_min * n >= g_max {
            return Err(ConfigError::new(
                "g_max",
                format!(
                    "the set θ_g ≥ g_min, |θ_g| ≤ g_max is empty or flat for {} weights: need g_max > g_min·√{} = {}, got {g_max}",
                    g.len(),
                    g.len(),
                    g_min * n
                ),
            ));
        }
        let norm = init[g.clone()].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > g_max {
            return Err(ConfigError::new("theta_g0", format!("|θ_g(0)| = {norm} exceeds g_max = {g_max}")));
        }
    }
    for g in f_groups {
        let n0 = s.theta_f0.abs() * (g.len() as f64).sqrt();
        if n0 > f_max {
            return Err(ConfigError::new("theta_f0", format!("|θ_f(0)| = {n0} exceeds f_max = {f_max}")));
        }
    }
    Ok(())
}
