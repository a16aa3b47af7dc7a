"""Benchmark of studies on Dask, in one run on one machine (issue 11, "Performance"):

    .venv/bin/python benches/study.py            # 1,000 runs of 3c four times, then 10,000 (about 6 minutes on 2 cores)
    .venv/bin/python benches/study.py --quick    # 100 and 400 runs (a smoke run)

1. The same 1,000 runs of studies/montecarlo_3c.toml (twice each, alternated, the best kept) through ``simulate_many`` (all cores, scenarios
   built beforehand) and through ``nnadapt study`` on a LocalCluster (one single-threaded worker per
   core): Dask's overhead is the ratio of the study's time to simulate_many's, minus 1, for the run
   phase alone and for the whole command (cluster start and report included). Target ≤ 10 %.
2. A 10,000-run Monte Carlo of 3c as the command runs it (a subprocess), its wall time (targets ≤ 3 min,
   issue 11; ≤ 60 s, issue 22; and ≤ 6 s for the 1,000 runs of part 1)
   and the driver's peak resident memory (ru_maxrss of the driver alone; the workers are its children).
No number here is asserted by a test: speed lives in benchmarks."""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benches"))

from e2e import cpu_name  # noqa: E402

import nnadapt  # noqa: E402
from nnadapt.studies import study  # noqa: E402
from nnadapt.studies.spec import load_study  # noqa: E402

STUDY = ROOT / "studies" / "montecarlo_3c.toml"

DRIVER = """
import json, resource, sys, time
from pathlib import Path
from nnadapt.studies import study
from nnadapt.studies.spec import load_study
t = time.perf_counter()
spec = load_study(sys.argv[1], runs=int(sys.argv[2]))
study.run_study(spec, Path(sys.argv[3]), say=lambda s: None)
print(json.dumps({"wall_s": time.perf_counter() - t, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  **study.TIMINGS}))
"""


def via_simulate_many(runs: int) -> float:
    spec = load_study(STUDY, runs=runs)
    scs = [spec.scenario(r)[0] for r in range(runs)]
    t = time.perf_counter()
    nnadapt.simulate_many(scs, raise_on_failure=False)
    return time.perf_counter() - t


def via_study(runs: int, out: Path) -> dict:
    t = time.perf_counter()
    spec = load_study(STUDY, runs=runs)
    study.run_study(spec, out, say=lambda s: None)
    return {"wall_s": time.perf_counter() - t, **study.TIMINGS}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    n1, n2 = (100, 400) if a.quick else (1000, 10000)
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}, nnadapt {nnadapt.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        # Alternated, the best of two each: this machine is shared, and a compile next door slows one phase only.
        tries = []
        for k in range(2):
            tries.append((via_simulate_many(n1), via_study(n1, Path(tmp) / f"a{k}")))
        t_many = min(t for t, _ in tries)
        s = min((s for _, s in tries), key=lambda s: s["wall_s"])
        walls = ", ".join(f"{x['wall_s']:.2f}" for _, x in tries)
        print(f"(tries: simulate_many {', '.join(f'{t:.2f}' for t, _ in tries)} s; study {walls} s)")
        run_ratio = s["runs_s"] / t_many
        all_ratio = s["wall_s"] / t_many
        print(f"\n{n1} runs of 3c: simulate_many {t_many:.2f} s; nnadapt study {s['wall_s']:.2f} s in all "
              f"(cluster start {s['cluster_start_s']:.2f} s, runs {s['runs_s']:.2f} s, report {s['report_s']:.2f} s)")
        print(f"Dask's overhead: runs {100 * (run_ratio - 1):+.1f} % (ratio {run_ratio:.3f}); whole command "
              f"{100 * (all_ratio - 1):+.1f} % (ratio {all_ratio:.3f}) (target ≤ 10 %: "
              f"{'met' if run_ratio <= 1.10 else 'MISSED'} for the runs, {'met' if all_ratio <= 1.10 else 'MISSED'} in all)")
        if n1 == 1000:
            print(f"issue 22: 1,000 runs through nnadapt study ≤ 6 s: {'met' if s['wall_s'] <= 6 else 'MISSED'}")
        out = Path(tmp) / "b"
        p = subprocess.run([sys.executable, "-c", DRIVER, str(STUDY), str(n2), str(out)], capture_output=True, text=True)
        if p.returncode not in (0, 1):
            raise SystemExit(p.stderr)
        r = json.loads(p.stdout.strip().splitlines()[-1])
        per_run = r["runs_s"] / n2 * (os.cpu_count() or 1) * 1e3
        floor = t_many * n2 / n1
        print(f"\n{n2}-run Monte Carlo of 3c (nnadapt study, LocalCluster): {r['wall_s']:.1f} s in all "
              f"(runs {r['runs_s']:.1f} s = {per_run:.1f} ms of a core per run; cluster start {r['cluster_start_s']:.1f} s, "
              f"report {r['report_s']:.1f} s); targets ≤ 180 s (issue 11): {'met' if r['wall_s'] <= 180 else 'MISSED'}, "
              f"≤ 60 s (issue 22): {'met' if r['wall_s'] <= 60 else 'MISSED'}")
        print(f"  the core alone (simulate_many's time above × {n2 // n1}): {floor:.1f} s; the study takes "
              f"{r['wall_s'] / floor:.3f}× that")
        print(f"driver's peak memory: {r['peak_rss_mb']:.0f} MB (ru_maxrss of the driver process)")


if __name__ == "__main__":
    main()
