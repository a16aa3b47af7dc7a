"""The paper's claims (docs/method.md §5) as numeric tests.

The paper states its claims in words, from figures. Each claim here gets a
stated numeric test with a threshold; the thresholds are arguments with
documented defaults, not hidden constants, and the report prints them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from nnadapt.result import Result

#: Default thresholds of the numeric tests [rad unless stated].
THRESHOLDS: dict[str, float] = {
    # 2a: "no steady-state error": max |e| over the last 5 s below this.
    "regulation_zero_error": 1e-3,
    # 2a: "good transient": every |e_i| stays below `settle_band` after at most this many seconds.
    "regulation_settle_time": 5.0,
    "settle_band": 0.05,
    # 2b, 2c: "small steady-state error": max |e| over the last 5 s below this (≈ 2.9°).
    "regulation_small_error": 0.05,
    # 2c: "taken into account rapidly": |e| back within `settle_band` within this many seconds of the change.
    "recovery_time": 2.0,
    # 3a: "small steady-state error": RMS e over the last 5 s below this.
    "tracking_small_error": 0.05,
    # 3b, 3c: "acceptable tracking error": RMS e over the last 5 s below this (≈ 5.7°).
    "tracking_acceptable_error": 0.1,
    # 3c: "mainly the torques change": last-5-s RMS error at most this times 3b's (dimensionless).
    "payload_error_ratio": 1.5,
}


@dataclass
class Claim:
    experiment: str
    claim: str
    test: str
    held: bool | None  # None: the experiment failed, so the claim could not be tested
    numbers: str
    values: dict[str, float] = field(default_factory=dict)


def _e(res: Result) -> np.ndarray:
    tr = res.trace
    assert tr is not None, "claims need traces"
    n = res.scenario.nq
    return np.stack([tr[f"q_ref{i}"] - tr[f"q{i}"] for i in range(1, n + 1)], axis=1)


def settle_time(res: Result, band: float, after: float = 0.0) -> float:
    """First time ≥ ``after`` from which every |e_i| stays below ``band``
    to the end of the run (inf if never)."""
    t = res.trace["t"]
    bad = np.any(np.abs(_e(res)) >= band, axis=1) & (t >= after - 1e-12)
    if not bad.any():
        return float(after)
    last_bad = np.nonzero(bad)[0][-1]
    return float(t[last_bad + 1]) if last_bad + 1 < len(t) else float("inf")


def _window_max_u(res: Result, t0: float, t1: float) -> float:
    t = res.trace["t"]
    sel = (t >= t0) & (t < t1)
    if not sel.any():
        return float("nan")
    n = res.scenario.nq
    return float(max(np.abs(res.trace[f"u{i}"][sel]).max() for i in range(1, n + 1)))


def _fmt(v: np.ndarray | float) -> str:
    if isinstance(v, np.ndarray):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
    return f"{v:.3g}"


def _event_time(res: Result) -> float | None:
    ev = res.scenario.to_dict().get("events", [])
    return float(ev[0]["t"]) if ev else None


def evaluate(results: Mapping[str, Result | Exception], th: Mapping[str, float] | None = None) -> list[Claim]:
    """Evaluates every claim of docs/method.md §5 on the six runs (keys ``2a`` … ``3c``).
    Missing or failed runs give ``held=None``."""
    th = {**THRESHOLDS, **(th or {})}
    checks: list[tuple[str, str, str, Callable[[], tuple[bool, str, dict[str, float]]]]] = []

    def ok(eid: str) -> Result | None:
        r = results.get(eid)
        return r if isinstance(r, Result) else None

    def c2a():
        r = ok("2a")
        m = r.metrics
        ts = settle_time(r, th["settle_band"])
        held = bool(np.all(m["max_abs_e_last5"] < th["regulation_zero_error"]) and ts <= th["regulation_settle_time"])
        return held, f"max |e| last 5 s = {_fmt(m['max_abs_e_last5'])} rad; settles within {th['settle_band']} rad at t = {ts:.2f} s", {"settle_time": ts}

    def c2b():
        m = ok("2b").metrics
        held = bool(np.all(m["max_abs_e_last5"] < th["regulation_small_error"]))
        return held, f"max |e| last 5 s = {_fmt(m['max_abs_e_last5'])} rad", {}

    def c2c():
        r = ok("2c")
        m = r.metrics
        te = _event_time(r) or 0.0
        ts = settle_time(r, th["settle_band"], after=te)
        rec = ts - te
        after = r.trace["t"] >= te - 1e-12
        peak = float(np.abs(_e(r)[after]).max()) if after.any() else float("nan")
        held = bool(np.all(m["max_abs_e_last5"] < th["regulation_small_error"]) and rec <= th["recovery_time"])
        return held, (f"max |e| last 5 s = {_fmt(m['max_abs_e_last5'])} rad; back within {th['settle_band']} rad "
                      f"{rec:.2f} s after the change at {te:g} s (peak |e| after it {peak:.3g} rad)"), {"recovery_time": rec, "peak": peak}

    def c3a():
        m = ok("3a").metrics
        held = bool(np.all(m["rms_e_last5"] < th["tracking_small_error"]))
        return held, f"RMS e last 5 s = {_fmt(m['rms_e_last5'])} rad", {}

    def c3b():
        m = ok("3b").metrics
        held = bool(np.all(m["rms_e_last5"] < th["tracking_acceptable_error"]))
        return held, f"RMS e last 5 s = {_fmt(m['rms_e_last5'])} rad", {}

    def c3c():
        r, rb = ok("3c"), ok("3b")
        m = r.metrics
        te = _event_time(r) or r.trace["t"][-1] / 2
        u_before = _window_max_u(r, te - 5.0, te)
        u_after = _window_max_u(r, r.trace["t"][-1] - 5.0, np.inf)
        ratio = float(np.max(m["rms_e_last5"] / rb.metrics["rms_e_last5"])) if rb else float("nan")
        held = bool(np.all(m["rms_e_last5"] < th["tracking_acceptable_error"]) and ratio <= th["payload_error_ratio"]
                    and u_after > u_before)
        return held, (f"RMS e last 5 s = {_fmt(m['rms_e_last5'])} rad ({ratio:.2f}× 3b's); "
                      f"max |u| 5 s before the change {u_before:.3g} N·m, last 5 s {u_after:.3g} N·m"), {"ratio": ratio}

    checks = [
        ("2a", "good transient, no steady-state error",
         f"max |e_i| over the last 5 s < {th['regulation_zero_error']:g} rad, and every |e_i| < {th['settle_band']:g} rad from t ≤ {th['regulation_settle_time']:g} s on", c2a),
        ("2b", "small steady-state error",
         f"max |e_i| over the last 5 s < {th['regulation_small_error']:g} rad", c2b),
        ("2c", "the payload change is taken into account rapidly",
         f"max |e_i| over the last 5 s < {th['regulation_small_error']:g} rad, and every |e_i| back below {th['settle_band']:g} rad within {th['recovery_time']:g} s of the change", c2c),
        ("3a", "good transient, small steady-state error",
         f"RMS e_i over the last 5 s < {th['tracking_small_error']:g} rad", c3a),
        ("3b", "acceptable tracking error",
         f"RMS e_i over the last 5 s < {th['tracking_acceptable_error']:g} rad", c3b),
        ("3c", "mainly the torques change; the error stays small",
         f"RMS e_i over the last 5 s < {th['tracking_acceptable_error']:g} rad and ≤ {th['payload_error_ratio']:g}× that of 3b, and max |u| over the last 5 s above its value in the 5 s before the change", c3c),
    ]
    out = []
    for eid, claim, test, fn in checks:
        needed = ["3c", "3b"] if eid == "3c" else [eid]
        if all(ok(k) is not None for k in needed):
            held, numbers, values = fn()
            out.append(Claim(eid, claim, test, held, numbers, values))
        else:
            why = "; ".join(f"{k} failed: {results[k]}" if k in results else f"{k} was not run"
                            for k in needed if ok(k) is None)
            out.append(Claim(eid, claim, test, None, why))
    return out


#: The tuned preset's bounds (issue 11, item 7) [rad, s, N·m]: tighter than the paper's claims.
PRESET_BOUNDS: dict[str, float] = {
    "regulation_max_e": 1e-3,    # 2a-2c: max |e_i| over the last 5 s
    "tracking_rms_e": 0.02,      # 3a-3c: RMS e_i over the last 5 s
    "recovery_time": 3.0,        # 3c: every |e_i| back below metrics.threshold (0.05 rad) after the change
    "max_u": 100.0,              # all six: max |u_i|
    "montecarlo_p95": 0.05,      # 95th percentile over the Monte Carlo of 3c of the worst joint's RMS e last 5 s
}


@dataclass
class Bound:
    what: str
    test: str
    value: float | None  # None: not measured (a run failed or was not made)
    held: bool | None


def preset_bounds(results: Mapping[str, Result | Exception], montecarlo_p95: float | None = None,
                  b: Mapping[str, float] | None = None) -> list[Bound]:
    """The preset's bounds on the six runs (keys ``2a`` … ``3c``) and, if given, the Monte Carlo's 95th percentile."""
    b = {**PRESET_BOUNDS, **(b or {})}
    ok = {k: r for k, r in results.items() if isinstance(r, Result)}
    out = []

    def worst(ids, metric):
        if not all(i in ok for i in ids):
            return None
        return float(max(np.max(ok[i].metrics[metric]) for i in ids))

    for ids, metric, key, test in (
        (["2a", "2b", "2c"], "max_abs_e_last5", "regulation_max_e", "max |e_i| over the last 5 s, 2a–2c"),
        (["3a", "3b", "3c"], "rms_e_last5", "tracking_rms_e", "RMS e_i over the last 5 s, 3a–3c"),
        (["2a", "2b", "2c", "3a", "3b", "3c"], "max_abs_u", "max_u", "max |u_i|, all six"),
    ):
        v = worst(ids, metric)
        out.append(Bound(test, f"≤ {b[key]:g}", v, None if v is None else v <= b[key]))
    rec = ok["3c"].metrics["recovery_time"] if "3c" in ok else None
    out.append(Bound("3c: recovery after the payload change (every |e_i| < 0.05 rad)", f"≤ {b['recovery_time']:g} s",
                     rec, None if "3c" not in ok else rec is not None and rec <= b["recovery_time"]))
    held = [bool(ok[i].metrics["bounds_held"]) for i in ok]
    out.append(Bound("Theorem-1 bounds held at every step, all six", "yes", float(all(held)) if len(ok) == 6 else None,
                     all(held) if len(ok) == 6 else None))
    out.append(Bound("Monte Carlo of 3c: 95th percentile of the worst joint's RMS e last 5 s", f"≤ {b['montecarlo_p95']:g}",
                     montecarlo_p95, None if montecarlo_p95 is None else montecarlo_p95 <= b["montecarlo_p95"]))
    return out
