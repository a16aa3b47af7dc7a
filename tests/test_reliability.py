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


LONG = "[sim]\nhorizon = 3000.0\ntrace_every = 100\n"  # about 3 s of the paper's loop


def _interrupt(cmd: list[str], sig: int, tmp_path, *, after: float = 1.5) -> tuple[int, float, str]:
    import os
    import signal  # noqa: F401
    import time

    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    time.sleep(after)
    assert p.poll() is None, "the command ended before the signal"
    t0 = time.perf_counter()
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=30)
    return p.returncode, time.perf_counter() - t0, err


def _no_partial_files(root) -> None:
    import os

    for d, _, files in os.walk(root):
        assert not [f for f in files if f.endswith(".part")], f"half-written files in {d}: {files}"


@pytest.mark.parametrize("sig, code, name", [(2, 130, "Ctrl-C (SIGINT)"), (15, 143, "SIGTERM")])
def test_a_signal_stops_a_run_within_half_a_second(tmp_path, sig, code, name):
    sc = tmp_path / "long.toml"
    sc.write_text(LONG)
    out = tmp_path / "out"
    rc, dt, err = _interrupt([sys.executable, "-m", "nnadapt.cli", "run", str(sc), "--out", str(out)], sig, tmp_path)
    assert rc == code, err
    assert dt < 0.5, f"took {dt:.2f} s to stop"
    assert f"nnadapt: interrupted by {name}: no run folder was complete; no file is half-written" in err
    assert "Traceback" not in err
    _no_partial_files(tmp_path)


def test_ctrl_c_stops_a_batch_and_reproduce(tmp_path):
    files = []
    for i in range(4):
        f = tmp_path / f"long{i}.toml"
        f.write_text(LONG)
        files.append(str(f))
    rc, dt, err = _interrupt([sys.executable, "-m", "nnadapt.cli", "run", *files, "--out", str(tmp_path / "batch")], 2, tmp_path)
    assert rc == 130 and dt < 0.5, (rc, dt, err)
    rc, dt, err = _interrupt([sys.executable, "-m", "nnadapt.cli", "reproduce", "--out", str(tmp_path / "rep"), "--only", "3b",
                              "--set", "sim.horizon=3000.0", "--set", "sim.trace_every=100"], 2, tmp_path, after=2.5)
    assert rc == 130 and dt < 0.5, (rc, dt, err)
    assert "Traceback" not in err
    _no_partial_files(tmp_path)
