"""Regenerates tests/reference/nn_adaptive_golden.npz: the paper controller's
trajectories on the six paper experiments (continuous loop) and on 3b with
the sampled loop at 5 ms, every 100th control sample.

Regression, not ground truth: it was made by the code of commit ea58493
(before the Plant x Controller harness) and pins the harness's nn_adaptive to
that behaviour (test_nn_adaptive_unchanged, tolerance 1e-9 rad).

    .venv/bin/python tests/reference/make_nn_golden.py
"""
import subprocess
import sys
from pathlib import Path

import numpy as np

import nnadapt

MADE_BY = "ea58493"  # the last commit before the harness redesign

CASES = {i: [] for i in nnadapt.PAPER_IDS}
CASES["3b_sampled"] = ['sim.loop="sampled"', "sim.control_period=0.005"]
COLS = ["t", "q1", "q2", "qd1", "qd2", "u1", "u2"]
EVERY = 100


def main() -> None:
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    if not head.startswith(MADE_BY):
        sys.exit(f"make_nn_golden: the file records the code of {MADE_BY}; check that commit out "
                 f"(a git worktree) and build it, instead of regenerating from {head[:7]}")
    arrays = {}
    for case, sets in CASES.items():
        sc = nnadapt.load_scenario(case.split("_")[0], overrides=sets)
        tr = nnadapt.simulate(sc).trace
        arrays[case] = np.column_stack([tr[c] for c in COLS])[::EVERY]
    out = Path(__file__).with_name("nn_adaptive_golden.npz")
    np.savez_compressed(out, columns=np.array(COLS), made_by=np.array(MADE_BY), **arrays)
    print(f"wrote {out}: {', '.join(f'{k} {v.shape}' for k, v in arrays.items())}")


if __name__ == "__main__":
    main()
