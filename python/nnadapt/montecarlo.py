"""Monte Carlo over the uncertainty of a scenario: payload mass, friction
coefficients and initial state, drawn with a seed, run in parallel in the core.

Distributions (each a keyword argument of :func:`perturbed_scenarios`):

- every ``events[k]`` that sets ``m2``: its value × U(1 − payload_spread, 1 + payload_spread)
  (default ±1/3: 3 kg becomes U(2, 4) kg);
- every coefficient of every ``[[uncertainty]]`` term (viscous and Coulomb
  coefficients, position-sine amplitudes), per joint: × U(1 − friction_spread, 1 + friction_spread)
  (default ±50 %);
- ``initial.q`` + N(0, q0_std²) per joint (default 0.1 rad), ``initial.qd`` + N(0, qd0_std²)
  (default 0.2 rad/s).

Draws come from one ``numpy.random.Generator(seed)`` in run order before anything
runs, so the results do not depend on the number of threads.
"""

from __future__ import annotations

import csv
import io
import json
import sys
import time
from pathlib import Path

import numpy as np

from .api import Result, simulate_many
from .exceptions import SimulationDiverged
from .results import write_text
from .scenario import Scenario

_COEFF_KEY = {"viscous": "coeff", "coulomb": "coeff", "position_sine": "amplitude"}


def _lit(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def perturbed_scenarios(base: Scenario, *, runs: int, seed: int, payload_spread: float = 1 / 3,
                        friction_spread: float = 0.5, q0_std: float = 0.1, qd0_std: float = 0.2) -> list[Scenario]:
    """``runs`` copies of ``base`` with perturbed payload, friction and initial state (see the module doc)."""
    if runs < 1:
        raise ValueError(f"runs: expected an integer >= 1, got {runs}")
    d = base.to_dict()
    rng = np.random.default_rng(seed)
    nq = base.nq
    q0 = np.asarray(d["initial"]["q"], float)
    qd0 = np.asarray(d["initial"]["qd"], float)
    out = []
    for k in range(runs):
        sets = []
        for j, ev in enumerate(d.get("events", [])):
            if ev["param"] == "m2":
                sets.append(f"events.{j}.value={ev['value'] * rng.uniform(1 - payload_spread, 1 + payload_spread)!r}")
        for j, term in enumerate(d.get("uncertainty", [])):
            key = _COEFF_KEY.get(term["kind"])
            if key:
                scaled = np.asarray(term[key], float) * rng.uniform(1 - friction_spread, 1 + friction_spread, nq)
                sets.append(f"uncertainty.{j}.{key}={_lit(scaled)}")
        sets.append(f"initial.q={_lit(q0 + rng.normal(0.0, q0_std, nq))}")
        sets.append(f"initial.qd={_lit(qd0 + rng.normal(0.0, qd0_std, nq))}")
        sets.append(f'name="{base.name}-mc{k}"')
        out.append(base.with_overrides(sets))
    return out


def run_montecarlo(base: Scenario, *, runs: int, seed: int, threads: int | None, out: Path) -> int:
    """Runs the perturbed copies of ``base`` and writes ``out/montecarlo.csv``
    (one row per run: the drawn settings and the metrics) and ``out/summary.json``.
    Returns 0, or 1 if any run failed."""
    t0 = time.perf_counter()
    scs = perturbed_scenarios(base, runs=runs, seed=seed)
    results = simulate_many(scs, threads=threads, raise_on_failure=False)
    wall = time.perf_counter() - t0
    nq = base.nq
    buf = io.StringIO()
    w = csv.writer(buf)
    head = ["run", "status"] + [f"q0_{i}" for i in range(1, nq + 1)] + [f"qd0_{i}" for i in range(1, nq + 1)] + ["m2_after"]
    head += [f"{m}{i}" for m in ("rms_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u") for i in range(1, nq + 1)]
    head += ["bounds_held"]
    w.writerow(head)
    last5 = []
    for k, (sc, r) in enumerate(zip(scs, results)):
        d = sc.to_dict()
        m2 = next((e["value"] for e in d.get("events", []) if e["param"] == "m2"), float("nan"))
        row = [k, "ok" if isinstance(r, Result) else f"failed: {r}"] + d["initial"]["q"] + d["initial"]["qd"] + [m2]
        if isinstance(r, Result):
            m = r.metrics
            for key in ("rms_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u"):
                row += [f"{v:.9g}" for v in m[key]]
            row.append(m["bounds_held"])
            last5.append(m["rms_e_last5"])
        else:
            row += [""] * (4 * nq + 1)
        w.writerow(row)
    write_text(out / "montecarlo.csv", buf.getvalue())
    failed = sum(not isinstance(r, Result) for r in results)
    arr = np.array(last5) if last5 else np.zeros((0, nq))
    summary = {
        "base": base.name, "runs": runs, "seed": seed, "failed": failed, "wall_s": wall,
        "rms_e_last5_quantiles": {q: (np.quantile(arr, float(q), axis=0).tolist() if len(arr) else None)
                                  for q in ("0.05", "0.5", "0.95")},
        "bounds_held_all": bool(all(r.metrics["bounds_held"] for r in results if isinstance(r, Result))),
    }
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    med = summary["rms_e_last5_quantiles"]["0.5"]
    print(f"{runs} runs of {base.name} in {wall:.2f} s ({failed} failed); median RMS e last 5 s = "
          f"{med} rad -> {out / 'montecarlo.csv'}", file=sys.stdout)
    return 0 if failed == 0 else 1
