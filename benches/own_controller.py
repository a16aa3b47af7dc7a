"""Cost of your own controller in the loop: a Python PD (`nnadapt.simulate(sc, controller=obj)`)
and the C plugin of examples/plugin/pd_plugin.c against the built-in `pd`, on the paper's 3b
(continuous loop: 4 compute calls per 1-ms RK4 step). Prints the time per compute call over the
built-in's: "Python zero" (a law that returns the same arrays) is the harness's own overhead,
whose target is <= 3 us (issue 17); "Python PD" adds the law's own numpy arithmetic. Best of 5.

    .venv/bin/python benches/own_controller.py
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import nnadapt

ROOT = Path(__file__).resolve().parents[1]


class Pd:
    def __init__(self, nq=2, kp=16.0, kd=8.0):
        self.nq, self.state_len, self.kp, self.kd = nq, 0, kp, kd
        self._none = np.zeros(0)

    def initial_state(self):
        return self._none

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
        return self.kp * (q_ref - q) + self.kd * (qd_ref - qd), self._none


class Constant:
    """The loop's own cost: a law that does no work (returns the same arrays)."""

    def __init__(self, nq=2):
        self.nq, self.state_len = nq, 0
        self._u, self._none = np.zeros(nq), np.zeros(0)

    def initial_state(self):
        return self._none

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
        return self._u, self._none


def best(f, n=5) -> float:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    sc = nnadapt.load_scenario("3b").with_controller("pd", gains=[[16.0, 8.0], [16.0, 8.0]])
    calls = 4 * round(sc.to_dict()["sim"]["horizon"] / sc.to_dict()["sim"]["dt"])
    runs = {"built-in pd": lambda: nnadapt.simulate(sc, trace=False),
            "Python PD": lambda: nnadapt.simulate(sc, trace=False, controller=Pd()),
            "Python zero": lambda: nnadapt.simulate(sc, trace=False, controller=Constant())}
    cc = shutil.which("cc")
    if cc:
        lib = Path(tempfile.mkdtemp()) / "libpd_plugin.so"
        subprocess.run([cc, "-O3", "-march=native", "-shared", "-fPIC", "-I", str(ROOT / "include"),
                        str(ROOT / "examples/plugin/pd_plugin.c"), "-o", str(lib)], check=True)
        plug = sc.set(controller={"kind": "plugin", "library": str(lib), "options": "kp=16 kd=8"})
        runs["C plugin PD"] = lambda: nnadapt.simulate(plug, trace=False)
    times = {k: best(f) for k, f in runs.items()}
    base = times["built-in pd"]
    for k, t in times.items():
        print(f"{k:12s} {t * 1e3:8.1f} ms  ({(t - base) / calls * 1e6:+.2f} us per compute call over built-in, {calls} calls)")


if __name__ == "__main__":
    main()
