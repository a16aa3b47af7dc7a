"""End-to-end benchmark of nnadapt against the baselines a researcher would
write, on experiment 3a (40 s, 1 ms), in one run on one machine.

    .venv/bin/python benches/e2e.py            # everything (about four minutes on 2 cores, most of it the Monte Carlo)
    .venv/bin/python benches/e2e.py --quick    # 4 s horizon, fewer repeats (a smoke run)

First it checks that every baseline gives the same trajectory as nnadapt
within a stated tolerance, then prints each time, µs per RK4 step and
nnadapt's time over each (four plain C loops: one exp() per basis function
at -O2 and at -O3 -march=native, per-axis Gaussian factors at -O3
-march=native, and those with one exp() per axis, the strongest), then batch throughput (1 vs 2 threads) and a 1,000-run Monte Carlo
of 3c in SIMD lanes of 1, 4 and 8 on 1 and 2 threads, and the controller step measured by a Rust example. No number here is
asserted by a test: speed lives in benchmarks."""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benches"))

import baselines  # noqa: E402

import nnadapt  # noqa: E402
from nnadapt.studies.spec import load_study  # noqa: E402
from nnadapt import _core  # noqa: E402

RK4_TOL = 1e-9  # same algorithm, same step: only rounding differs
IVP_TOL = 1e-4  # adaptive RK45 at rtol 1e-8 against RK4 at 1 ms


def median_time(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


#: The C baselines: (label, compiler flags). The one-exp loop as a researcher writes it first, at -O2 and
#: at -O3 -march=native; the per-axis-factored loop (what a competent C programmer writes for a tensor
#: grid: 12 exp() per evaluation instead of 72) at -O3 -march=native; and the same with one exp() per
#: axis (4 per evaluation: equally spaced centres of a normalised grid, as nnadapt evaluates them), the
#: strongest plain C and the one the target is set against.
C_BUILDS = (
    ("C, one exp per RBF, gcc -O2", ["-O2"]),
    ("C, one exp per RBF, gcc -O3 -march=native", ["-O3", "-march=native"]),
    ("C, per-axis factors, gcc -O3 -march=native", ["-O3", "-march=native", "-DFACTORED"]),
    ("C, one exp per axis, gcc -O3 -march=native", ["-O3", "-march=native", "-DFACTORED", "-DONE_EXP"]),
)
STRONGEST_C = C_BUILDS[-1][0]
ROUNDS = 3


def build_c(tmp: Path, flags: list[str], nstep: int) -> Path:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise SystemExit("e2e: gcc not found; the C baselines need it")
    src = (ROOT / "benches" / "baseline_loop.c").read_text().replace("#define NSTEP 40000", f"#define NSTEP {nstep}")
    (tmp / "loop.c").write_text(src)
    exe = tmp / ("loop" + "".join(f.replace("-", "_").replace("=", "_") for f in flags))
    subprocess.run([cc, *flags, "-o", str(exe), str(tmp / "loop.c"), "-lm"], check=True)
    return exe


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="4 s horizon and fewer repeats")
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    ap.add_argument("--mc-runs", type=int, default=1000)
    args = ap.parse_args()
    horizon = 4.0 if args.quick else 40.0
    reps = 3 if args.quick else 7
    nstep = int(round(horizon / 1e-3))
    rows, figures = [], {"machine": f"{cpu_name()}, {os.cpu_count()} cores", "horizon_s": horizon}

    print(f"machine: {figures['machine']}; experiment 3a, {horizon:g} s at dt = 1 ms ({nstep} RK4 steps)\n")
    sc = nnadapt.load_scenario("3a").set(sim__horizon=horizon)
    ref = nnadapt.simulate(sc)
    q_ref = np.stack([ref.trace["q1"], ref.trace["q2"]], axis=1)
    # nnadapt and the C loops in alternation, ROUNDS times: each figure is the best round's median,
    # so a slow spell of a shared machine does not land on one implementation only.
    c_runs = []  # (label, time, trajectory)
    with tempfile.TemporaryDirectory() as d:
        exes = [(label, build_c(Path(d), flags, nstep)) for label, flags in C_BUILDS]
        t_nn, t_c = float("inf"), {label: float("inf") for label, _ in exes}
        for _ in range(1 if args.quick else ROUNDS):
            t_nn = min(t_nn, median_time(lambda: nnadapt.simulate(sc), reps))
            for label, exe in exes:
                out = subprocess.run([str(exe), str(reps), str(Path(d) / f"{exe.name}.bin")], check=True, capture_output=True, text=True)
                t_c[label] = min(t_c[label], float(out.stdout.strip()))
        for label, exe in exes:
            c_runs.append((label, t_c[label], np.fromfile(Path(d) / f"{exe.name}.bin").reshape(-1, 2)))

    t = time.perf_counter()
    q_np = baselines.rk4_loop(horizon)
    t_np = time.perf_counter() - t
    t = time.perf_counter()
    q_ivp, nfev = baselines.solve_ivp_run(horizon)
    t_ivp = time.perf_counter() - t

    print("agreement with nnadapt (max |Δq| over every 1-ms sample, both joints):")
    ok = True
    for name, q, tol in ([(label, q_c, RK4_TOL) for label, _, q_c in c_runs]
                         + [("numpy RK4", q_np, RK4_TOL), ("scipy solve_ivp RK45", q_ivp, IVP_TOL)]):
        err = float(np.abs(q - q_ref).max())
        good = err <= tol
        ok &= good
        print(f"  {name:<44} {err:.2e} rad  (tolerance {tol:.0e})  {'ok' if good else 'MISMATCH'}")
        figures[f"agreement_{name}"] = err
    if not ok:
        print("e2e: a baseline disagrees with nnadapt; timings are not comparable", file=sys.stderr)
        return 1

    print(f"\n{'implementation':<46}{'time [s]':>10}{'µs/step':>10}{'nnadapt/this':>14}  target")
    table = [("nnadapt.simulate (Python → Rust)", t_nn, "", None)]
    table += [(label, tc, "nnadapt ≤ 0.40× this" if label == STRONGEST_C else "", "c") for label, tc, _ in c_runs]
    table += [(f"scipy solve_ivp RK45 ({nfev} f-evals)", t_ivp, "≥ 100× faster", 100),
              ("plain numpy RK4 loop", t_np, "≥ 1000× faster", 1000)]
    for name, tt, target, need in table:
        ratio = tt / t_nn
        if need == "c":
            met = (t_nn <= 0.40 * tt) if target else None
            rtxt = f"{t_nn / tt:.2f}×"
        elif need is not None:
            met = ratio >= need
            rtxt = f"1/{ratio:.0f}"
        else:
            met, rtxt = None, "1"
        flag = "" if met is None else ("met" if met else "MISSED")
        print(f"{name:<46}{tt:>10.4f}{tt / nstep * 1e6:>10.2f}{rtxt:>14}  {target} {flag}")
        rows.append({"name": name, "time_s": tt, "us_per_step": tt / nstep * 1e6, "nnadapt_over_this": t_nn / tt})
    figures["rows"] = rows

    # Batch throughput: the same batch on 1 and 2 threads.
    batch = [nnadapt.load_scenario("3a").set(sim__horizon=horizon, controller__gamma_f=0.01 * (1 + k / 16)) for k in range(16)]
    nnadapt.simulate_many(batch[:2])
    t1 = median_time(lambda: nnadapt.simulate_many(batch, threads=1), 3)
    t2 = median_time(lambda: nnadapt.simulate_many(batch, threads=2), 3)
    print(f"\nbatch of {len(batch)} runs of 3a: 1 thread {t1:.3f} s, 2 threads {t2:.3f} s: speed-up {t1 / t2:.2f}× "
          f"(target ≥ 1.8×) {'met' if t1 / t2 >= 1.8 else 'MISSED'}")
    figures.update(batch_1_thread_s=t1, batch_2_threads_s=t2, batch_speedup=t1 / t2)

    # Monte Carlo of 3c: the runs drawn first, then the batch in lanes of 1, 4 and 8 (the same
    # results, checked), on 1 and 2 threads, alternated. The default is the CPU's lane count.
    n_mc = 50 if args.quick else args.mc_runs
    spec = load_study(Path(__file__).resolve().parents[1] / "studies" / "montecarlo_3c.toml", runs=n_mc)
    scs = [spec.scenario(r)[0] for r in range(n_mc)]
    lane_t: dict[tuple[int, int], float] = {}
    outs = {}
    counts = [1, *_core.pack_lane_counts()]  # 8 in a lanes8 build on a CPU with AVX-512
    for threads in (2, 1):
        for lanes in counts:
            t = time.perf_counter()
            outs[lanes] = nnadapt.simulate_many(scs, raise_on_failure=False, threads=threads, lanes=lanes)
            lane_t[lanes, threads] = time.perf_counter() - t
    def same_runs(xs, ys):
        return all((isinstance(a, Exception) and isinstance(b, Exception)) or
                   (not isinstance(a, Exception) and not isinstance(b, Exception) and json.dumps(a.metrics_json()) == json.dumps(b.metrics_json()))
                   for a, b in zip(xs, ys))
    same = all(same_runs(outs[1], outs[n]) for n in counts[1:])
    default = _core.pack_lanes()
    t_mc = lane_t[default, 2]
    failed = sum(isinstance(r, Exception) for r in outs[4])
    print(f"\nMonte Carlo: {n_mc} perturbed runs of 3c (40 s each), {failed} failed; lanes give the same metrics: {'yes' if same else 'NO'}")
    print(f"{'':<12}{'1 thread':>12}{'2 threads':>12}{'threads ×':>11}{'over lanes 1 (2 threads)':>26}")
    for lanes in counts:
        a, b = lane_t[lanes, 1], lane_t[lanes, 2]
        print(f"lanes {lanes:<6}{a:>11.2f}s{b:>11.2f}s{a / b:>10.2f}×{lane_t[1, 2] / b:>25.2f}×")
    print(f"this CPU's lanes: {default}{'' if 8 in counts else ' (packs of 8: a lanes8 build on a CPU with AVX-512; scripts/setup.sh picks it there)'}; 1,000 runs ≤ 6 s on 2 cores (issue 22): {'' if n_mc != 1000 else ('met' if t_mc <= 6 else 'MISSED')}"
          f" {t_mc * 1000 / n_mc:.1f} s per 1,000")
    figures.update(montecarlo_runs=n_mc, montecarlo_s=t_mc, montecarlo_lanes={f"{l}x{t}": v for (l, t), v in lane_t.items()})

    # The controller step, timed in Rust (a Python call would measure the call).
    p = subprocess.run(["cargo", "run", "-q", "--release", "-p", "nnadapt-sim", "--example", "step_timing"],
                       cwd=ROOT, capture_output=True, text=True)
    if p.returncode == 0:
        print(p.stdout.strip())
        figures["step"] = p.stdout.strip()
    else:
        print(f"step timing skipped: {p.stderr.strip()[:200]}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
