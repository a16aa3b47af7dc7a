"""The paper's controller behaves as before the Plant x Controller harness:
its trajectories on the six experiments (and on 3b with the sampled loop at
5 ms) equal the recorded ones within 1e-9 rad (q) and 1e-9 N·m (u).

Reference: tests/reference/nn_adaptive_golden.npz, made by
tests/reference/make_nn_golden.py with the code of commit ea58493 —
regression, not ground truth. The tolerance allows FMA and instruction-set
differences (the harness computes the same operations in the same order; on
the machine that made the file the difference is exactly 0)."""

from pathlib import Path

import numpy as np
import pytest

import nnadapt

GOLDEN = np.load(Path(__file__).parent / "reference" / "nn_adaptive_golden.npz")
CASES = {i: [] for i in nnadapt.PAPER_IDS}
CASES["3b_sampled"] = ['sim.loop="sampled"', "sim.control_period=0.005"]


def test_golden_file_records_the_old_code():
    assert str(GOLDEN["made_by"]) == "ea58493"


@pytest.mark.parametrize("case", list(CASES))
def test_nn_adaptive_unchanged(case):
    sc = nnadapt.load_scenario(case.split("_")[0], overrides=CASES[case])
    assert sc.controller_kind == "nn_adaptive"
    tr = nnadapt.simulate(sc).trace
    cols = [str(c) for c in GOLDEN["columns"]]
    now = np.column_stack([tr[c] for c in cols])[::100]
    ref = GOLDEN[case]
    assert now.shape == ref.shape
    np.testing.assert_array_equal(now[:, 0], ref[:, 0])
    np.testing.assert_allclose(now[:, 1:], ref[:, 1:], rtol=0, atol=1e-9)
