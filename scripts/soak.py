#!/usr/bin/env python3
"""Soak test (issue "Reliability", item 9): one simulated hour of scenario 3c.

1. One run of 3600 s at dt = 1 ms (3.6 million RK4 steps) through
   ``nnadapt.simulate(..., trace=False)``; the core checks the Theorem-1
   bounds (|θ_fi| ≤ f_max, |θ_gi| ≤ g_max, every θ_g entry ≥ g_min, to 1e-9
   relative) at every control sample: ``metrics["bounds_held"]``.
2. The same hour in 60 chunks of 60 s, each starting from the previous
   chunk's final adaptive state (``initial_state=res.final_state``); the plant
   restarts from x(0) each chunk and, after chunk 1, carries the payload
   (m2 = 3 kg, no event). The process's RSS is sampled after each chunk:
   memory must stay flat.

Prints wall time, steps, bounds, max |e| over the last 5 s, max |u| and the
RSS per chunk (first, last, max). Exits 1 if a bound ever fails or the RSS
grows by more than 10 MB from chunk 2 to the end.

    .venv/bin/python scripts/soak.py
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

import nnadapt

HOUR = 3600.0
CHUNK = 60.0
RSS_GROWTH_LIMIT_MB = 10.0


def status_mb(field: str) -> float:
    """A size from /proc/self/status [MB]: VmRSS (resident now), VmHWM (its peak so far)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    raise KeyError(field)


def rss_mb() -> float:
    return status_mb("VmRSS")


def peak_rss_mb() -> float:
    """VmHWM; ru_maxrss (KiB on Linux) lags it, since the kernel updates it lazily."""
    try:
        return status_mb("VmHWM")
    except (OSError, KeyError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def summary(label: str, m: dict, wall: float) -> None:
    steps = m["nsamples"] - 1
    print(f"{label}: {wall:.2f} s wall, {steps:,} steps ({wall / steps * 1e9:.0f} ns/step), "
          f"bounds_held = {m['bounds_held']}, max |e| last 5 s = {np.round(m['max_abs_e_last5'], 4).tolist()} rad, "
          f"max |u| = {np.round(m['max_abs_u'], 3).tolist()} N·m")


def main() -> int:
    ok = True
    base = nnadapt.load_scenario("3c")

    # 1. One hour in one run.
    t0 = time.perf_counter()
    res = nnadapt.simulate(base.set(sim__horizon=HOUR), trace=False)
    summary("one run of 3600 s", res.metrics, time.perf_counter() - t0)
    ok &= bool(res.metrics["bounds_held"])

    # 2. One hour in 60 chunks, the adaptive state carried over.
    first = base.set(sim__horizon=CHUNK)
    later = first.set(plant__m2=3.0, events=[])  # the payload is already on
    state = None
    rss, peaks, bounds = [], [], []
    max_u = np.zeros(2)
    t0 = time.perf_counter()
    steps = 0
    for k in range(int(HOUR / CHUNK)):
        r = nnadapt.simulate(first if k == 0 else later, trace=False, initial_state=state)
        state = r.final_state
        steps += r.metrics["nsamples"] - 1
        bounds.append(bool(r.metrics["bounds_held"]))
        max_u = np.maximum(max_u, r.metrics["max_abs_u"])
        rss.append(rss_mb())
        peaks.append(peak_rss_mb())
    wall = time.perf_counter() - t0
    print(f"60 chunks of 60 s: {wall:.2f} s wall, {steps:,} steps, bounds held in {sum(bounds)}/60 chunks, "
          f"max |e| last 5 s (chunk 60) = {np.round(r.metrics['max_abs_e_last5'], 4).tolist()} rad, "
          f"max |u| = {np.round(max_u, 3).tolist()} N·m")
    print(f"final adaptive state: |chunked - one run|_max = {np.max(np.abs(state - res.final_state)):.3e} "
          "(the chunks restart the plant and the reference, so they differ)")
    growth = max(rss[1:]) - rss[1]
    print(f"RSS after each chunk [MB]: first {rss[0]:.1f}, chunk 2 {rss[1]:.1f}, last {rss[-1]:.1f}, max {max(rss):.1f}; "
          f"peak RSS (VmHWM) first {peaks[0]:.1f}, last {peaks[-1]:.1f}; growth from chunk 2: {growth:+.2f} MB")
    ok &= all(bounds)
    if growth > RSS_GROWTH_LIMIT_MB:
        print(f"FAIL: RSS grew by {growth:.1f} MB (> {RSS_GROWTH_LIMIT_MB} MB) from chunk 2 to the end")
        ok = False
    print("soak: OK" if ok else "soak: FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
