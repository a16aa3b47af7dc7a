"""What passes validation cannot hurt the user: output names stay inside
--out; numpy values are numbers; scenarios and results survive pickling."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import numpy as np
import pytest

import nnadapt


@pytest.mark.parametrize("name", ["../escaped", "/tmp/abs", "a/", "..", "a\tb"])
def test_a_name_cannot_leave_the_output_folder(tmp_path, name):
    sc = tmp_path / "s.toml"
    sc.write_text(f'name = "{name.encode("unicode_escape").decode()}"\n[sim]\nhorizon = 0.1\n')
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "nnadapt.cli", "run", str(sc), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert f"{sc}: name: expected" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists() and not (tmp_path / "escaped").exists()


def test_numpy_values_are_numbers():
    sc = nnadapt.Scenario.from_dict({"sim": {"horizon": np.float64(2.0), "trace_every": np.int64(2)},
                                     "initial": {"q": np.array([0.1, -0.1])}})
    d = sc.to_dict()
    assert d["sim"]["horizon"] == 2.0 and d["sim"]["trace_every"] == 2 and d["initial"]["q"] == [0.1, -0.1]
    again = sc.set(controller__gamma_f=np.float32(0.5), initial__qd=np.zeros(2))
    assert again.to_dict()["controller"]["gamma_f"] == 0.5


def test_scenarios_and_results_pickle_and_copy():
    sc = nnadapt.load_scenario("2a").set(sim__horizon=0.5)
    for other in (pickle.loads(pickle.dumps(sc)), copy.deepcopy(sc)):
        assert other.to_toml() == sc.to_toml() and other.name == sc.name and other.source == sc.source
    res = nnadapt.simulate(sc)
    back = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(back.trace.array, res.trace.array)
    np.testing.assert_array_equal(back.final_state, res.final_state)
    assert back.metrics["nsamples"] == res.metrics["nsamples"]


@pytest.mark.parametrize("threads", [-1, 0, 1.5, True])
def test_bad_thread_counts_are_config_errors(threads):
    with pytest.raises(nnadapt.ConfigError, match=r"threads: expected an integer >= 1 or None"):
        nnadapt.simulate_many([nnadapt.load_scenario("2a")], threads=threads)
