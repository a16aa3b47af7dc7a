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
    with pytest.raises(nnadapt.ConfigError, match=r"threads: expected an integer in 1..4096 or None"):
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


def test_ctrl_c_stops_a_run_on_the_mujoco_engine_from_python(tmp_path):
    """A Python process (no native run in it) in the MuJoCo engine's loop (in Rust, the GIL released):
    SIGINT stops it within half a second, as KeyboardInterrupt raised from that loop."""
    import os
    import signal
    import time

    pytest.importorskip("mujoco")
    panda = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenarios" / "panda" / "tracking.toml"
    code = (f"import nnadapt; sc = nnadapt.load_scenario({str(panda)!r}).set(sim__engine='mujoco')\n"
            "nnadapt.simulate(sc.set(sim__horizon=0.01), trace=False)\n"  # imports and compiles first
            "print('ready', flush=True)\n"
            "nnadapt.simulate(sc.set(sim__horizon=400.0), trace=False)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert p.stdout.readline().strip() == "ready", p.communicate(timeout=60)
    time.sleep(1.5)  # building the second run takes well under that; the loop then runs for ≈ 18 s
    assert p.poll() is None, "the run ended before the signal"
    t0 = time.perf_counter()
    os.kill(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=30)
    dt = time.perf_counter() - t0
    assert p.returncode != 0 and dt < 0.5, (p.returncode, dt, err)
    assert "run_mujoco" in err and err.rstrip().splitlines()[-1].startswith("KeyboardInterrupt"), err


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


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "nnadapt.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


SHORT = "[sim]\nhorizon = 0.5\n"


def test_a_file_where_a_folder_should_be_is_one_line_before_any_run(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(SHORT)
    (tmp_path / "afile").write_text("x")
    p = _cli("run", sc, "--out", tmp_path / "afile" / "out")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.strip() == f"nnadapt: error: cannot write {tmp_path / 'afile' / 'out'}: {tmp_path / 'afile'} is a file, not a folder"


def test_a_name_too_long_is_one_line(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(SHORT)
    out = tmp_path / ("x" * 300)
    p = _cli("run", sc, "--out", out)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.startswith(f"nnadapt: error: cannot write {out}") and "File name too long" in p.stderr


@pytest.mark.skipif(__import__("os").geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused_before_any_run(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(SHORT)
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    p = _cli("run", sc, "--out", ro / "out")
    assert p.returncode == 1 and p.stderr.strip() == f"nnadapt: error: cannot write {ro / 'out'}: {ro} is not writable"


def test_not_enough_space_is_refused_before_writing(tmp_path, monkeypatch):
    from collections import namedtuple

    from nnadapt import output as results
    from nnadapt.exceptions import OutputError

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(results.shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    res = nnadapt.simulate(nnadapt.load_scenario("2a").set(sim__horizon=1.0))
    with pytest.raises(OutputError, match=r"cannot write .*: about \d+ MB needed, 0 MB free"):
        results.ensure_space(tmp_path, results.estimated_bytes([res]))


def test_a_full_file_system_is_one_line(tmp_path):
    """A 1-MB tmpfs (where the test may mount one) cannot hold a 40-s trace: exit 1, one line."""
    import shutil as sh

    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small file system here")
    try:
        p = _cli("run", ROOT_3B, "--out", mnt / "out")
        assert p.returncode == 1 and "Traceback" not in p.stderr
        assert p.stderr.startswith(f"nnadapt: error: cannot write {mnt / 'out'}") and "MB needed" in p.stderr
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)
        sh.rmtree(mnt, ignore_errors=True)


ROOT_3B = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenarios" / "paper" / "3b.toml"


def test_force_replaces_what_nnadapt_wrote_and_nothing_else(tmp_path):
    sc = tmp_path / "r.toml"
    sc.write_text(SHORT)
    d = tmp_path / "out" / "r"
    d.mkdir(parents=True)
    for name in ("FAILED.txt", "figure.png", ".trace.csv.x1y2.part", "INCOMPLETE"):
        (d / name).write_text("old")
    (d / "notes.txt").write_text("mine")
    p = _cli("run", sc, "--out", tmp_path / "out", "--force")
    assert p.returncode == 0, p.stderr
    names = sorted(f.name for f in d.iterdir())
    assert "notes.txt" in names and "metrics.json" in names and "trace.csv" in names
    assert not {"FAILED.txt", "figure.png", "INCOMPLETE", ".trace.csv.x1y2.part"} & set(names)


def test_kill_9_then_rerun_completes(tmp_path):
    """kill -9 at random moments: the folder is absent, marked INCOMPLETE or complete;
    a rerun with --force leaves a complete folder and no temporary file."""
    import os
    import random
    import signal
    import time

    sc = tmp_path / "k.toml"
    sc.write_text("[sim]\nhorizon = 40.0\n")
    out = tmp_path / "out"
    rnd = random.Random(7)
    for _ in range(3):
        p = subprocess.Popen([sys.executable, "-m", "nnadapt.cli", "run", str(sc), "--out", str(out), "--force"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rnd.uniform(0.5, 2.5))
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        d = out / "k"
        if d.exists():
            files = {f.name for f in d.iterdir()}
            assert "INCOMPLETE" in files or {"trace.csv", "metrics.json"} <= files, files
    p = _cli("run", sc, "--out", out, "--force")
    assert p.returncode == 0, p.stderr
    files = {f.name for f in (out / "k").iterdir()}
    assert {"trace.csv", "metrics.json"} <= files and "INCOMPLETE" not in files
    assert not [f for f in files if f.endswith(".part")]


def test_a_panic_is_an_internal_error():
    from nnadapt import _core

    with pytest.raises(nnadapt.InternalError, match=r"internal error \(a bug; please report it\): the test of the panic mapping"):
        _core._panic_for_test()
    assert issubclass(nnadapt.InternalError, nnadapt.NnadaptError) and issubclass(nnadapt.InternalError, Exception)


def test_show_validates(tmp_path):
    sc = tmp_path / "bad.toml"
    sc.write_text("[controller]\ng_min = 3.0\n")
    p = _cli("show", sc)
    assert p.returncode == 2 and p.stdout == ""
    assert f"{sc}: controller.g_min: expected g_min < g_max" in p.stderr
