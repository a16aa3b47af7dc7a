"""Issue 19, the hostile-input probe: one regression test per class of breakage it found
(docs/reliability.md, "Hostile input", lists each guard with its test)."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import nnadapt
from nnadapt.studies.study import load_runs

from test_cli import nnadapt_cmd
from test_study import study_file
from test_tune import TUNE

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "crates/nnadapt-sim/models"
EXE = Path(sys.executable).with_name("nnadapt")


def run_ids(out: Path) -> list[int]:
    return load_runs(out)["run_id"].to_pylist()


def one_line_refusal(r: subprocess.CompletedProcess, code: int = 2) -> str:
    """The command's message, after checking it is exit ``code``, one line, without a traceback."""
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    return r.stderr.strip()


# --- 1. duplicated data: one driver per folder -------------------------------------------


def test_two_drivers_racing_on_one_folder_give_every_run_id_once(tmp_path):
    p = study_file(tmp_path, runs=61, chunk=5, horizon=6.0)
    out = tmp_path / "o"
    procs = [subprocess.Popen([str(EXE), "study", str(p), "--out", str(out), "--runs", str(n), "--workers", "1"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for n in (61, 62)]
    results = [(q.returncode, e) for q in procs for _, e in [q.communicate(timeout=120)]]
    codes = sorted(c for c, _ in results)
    busy = [e for c, e in results if c == 1]
    # One ran; the other was refused naming the holder (or, started after the first ended, continued it).
    assert codes in ([0, 0], [0, 1]), results
    for e in busy:
        assert f"--out {out}: in use by pid " in e and " started " in e and "study" in e, e
    r = nnadapt_cmd("study", p, "--out", out, "--runs", "62", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert run_ids(out) == list(range(62))  # each run_id exactly once
    assert not (out / ".nnadapt.lock").exists()


def test_a_stale_lock_is_taken_over_and_force_recovers_overlapping_parts(tmp_path):
    p = study_file(tmp_path, runs=6, chunk=3)
    out = tmp_path / "o"
    out.mkdir()
    # Left by a killed driver: the file is there, its flock died with the process.
    (out / ".nnadapt.lock").write_text(json.dumps({"pid": 999999, "host": "h", "started": "then", "command": "study"}))
    assert nnadapt_cmd("study", p, "--out", out, "--workers", "1").returncode == 0
    reference = load_runs(out)
    # A part overlapping another (what two unlocked drivers wrote): set aside, and the dataset is whole.
    import pyarrow.parquet as pq

    parts = sorted((out / "runs").glob("part-*.parquet"))
    t = pq.read_table(parts[1])
    pq.write_table(t.slice(0, 3), out / "runs" / "part-00000002-00000004.parquet")
    for args in ([], ["--force"]):
        r = nnadapt_cmd("study", p, "--out", out, "--workers", "1", *args)
        assert r.returncode == 0, r.stderr
        assert load_runs(out).drop_columns(["wall_s"]).equals(reference.drop_columns(["wall_s"]))
    assert list((out / "set-aside").iterdir()), "the overlapping part was not set aside"


def test_a_second_tune_on_one_folder_is_refused_naming_the_holder(tmp_path):
    from nnadapt.locks import acquire

    t = tmp_path / "t.toml"
    t.write_text(TUNE)
    lock = acquire(tmp_path / "o")  # this test's own process holds the folder
    try:
        r = nnadapt_cmd("tune", t, "--out", tmp_path / "o", "--workers", "1")
        msg = one_line_refusal(r, 1)
        assert f"in use by pid {os.getpid()} on " in msg and "started" in msg
        r = nnadapt_cmd("run", ROOT / "scenarios/paper/2a.toml", "--out", tmp_path / "o", "--set", "sim.horizon=0.1")
        assert "in use by pid" in one_line_refusal(r, 1)
    finally:
        lock.release()


# --- 2. foreign data: parts carry their study's identity ----------------------------------


def test_foreign_and_schema_changed_parts_are_set_aside_and_run_again(tmp_path):
    import pyarrow.parquet as pq

    p = study_file(tmp_path, runs=9, chunk=3)
    other = tmp_path / "other.toml"
    other.write_text(p.read_text().replace("seed = 11", "seed = 12"))  # same name, another seed
    a, b = tmp_path / "a", tmp_path / "b"
    assert nnadapt_cmd("study", p, "--out", a, "--workers", "1").returncode == 0
    assert nnadapt_cmd("study", other, "--out", b, "--workers", "1").returncode == 0
    reference = load_runs(a).drop_columns(["wall_s"])
    shutil.copy(b / "runs/part-00000000-00000002.parquet", a / "runs/part-00000000-00000002.parquet")
    part = a / "runs/part-00000003-00000005.parquet"
    t = pq.read_table(part)
    pq.write_table(t.drop_columns(["message"]).replace_schema_metadata(t.schema.metadata), part)  # a dropped column
    part = a / "runs/part-00000006-00000008.parquet"
    t = pq.read_table(part)
    pq.write_table(t.set_column(0, "run_id", t["run_id"].cast("int32")).replace_schema_metadata(t.schema.metadata), part)
    r = nnadapt_cmd("study", p, "--out", a, "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "part-00000000-00000002.parquet: was written by another study or nnadapt version; set aside" in r.stdout
    assert "part-00000003-00000005.parquet: has other columns than this study's" in r.stdout
    assert "part-00000006-00000008.parquet: has other columns" in r.stdout
    assert load_runs(a).drop_columns(["wall_s"]).equals(reference)
    assert sorted(f.name for f in (a / "set-aside").iterdir()) == [
        "part-00000000-00000002.parquet", "part-00000003-00000005.parquet", "part-00000006-00000008.parquet"]


def test_a_study_json_holding_a_list_is_refused_and_force_recovers(tmp_path):
    p = study_file(tmp_path, runs=3, chunk=3)
    out = tmp_path / "o"
    out.mkdir()
    (out / "study.json").write_text("[1, 2]")
    assert "not a study's identity file" in one_line_refusal(nnadapt_cmd("study", p, "--out", out, "--workers", "1"))
    assert nnadapt_cmd("study", p, "--out", out, "--workers", "1", "--force").returncode == 0
    assert run_ids(out) == [0, 1, 2]


# --- 5. hangs: FIFOs, devices, loops as input files ----------------------------------------


@pytest.fixture
def fifo(tmp_path) -> Path:
    f = tmp_path / "fifo.toml"
    os.mkfifo(f)
    return f


def _file_arguments(tmp_path: Path, bad: Path) -> dict[str, list]:
    """Every file argument of the commands, given ``bad``: the command line that reads it."""
    study = tmp_path / "s.toml"
    study.write_text(f'[study]\nscenarios = ["{bad}"]\nruns = 1\n')
    tune = tmp_path / "t.toml"
    tune.write_text(TUNE.replace(f'"{ROOT / "scenarios/paper/2a.toml"}"', f'"{bad}"'))
    mjcf = tmp_path / "inc.xml"
    mjcf.write_text(f'<mujoco><include file="{bad.name}"/></mujoco>')
    mesh = tmp_path / "mesh.xml"
    mesh.write_text(f'<mujoco><asset><mesh file="{bad.name}"/></asset></mujoco>')
    paper = ROOT / "scenarios/paper/2a.toml"
    return {
        "study file": ["study", bad, "--out", tmp_path / "o1"],
        "study base scenario": ["study", study, "--out", tmp_path / "o2"],
        "tune file": ["tune", bad, "--out", tmp_path / "o3"],
        "tune base scenario": ["tune", tune, "--out", tmp_path / "o4"],
        "state file": ["run", paper, "--initial-state", bad, "--out", tmp_path / "o5"],
        "URDF plant file": ["check", paper, "--set", f'plant={{model = "urdf", file = "{bad}"}}'],
        "MJCF plant file": ["check", paper, "--set", f'plant={{model = "mjcf", file = "{bad}"}}'],
        "MJCF include": ["check", paper, "--set", f'plant={{model = "mjcf", file = "{mjcf}"}}'],
        "MJCF mesh": ["check", paper, "--set", f'plant={{model = "mjcf", file = "{mesh}"}}'],
    }


@pytest.mark.parametrize("kind", ["fifo", "/dev/zero", "/dev/urandom", "folder", "symlink loop"])
def test_every_file_argument_refuses_what_is_not_a_regular_file_within_2_s(tmp_path, kind):
    if kind == "fifo":
        bad = tmp_path / "x.fifo"
        os.mkfifo(bad)
    elif kind == "folder":
        bad = tmp_path / "x.dir"
        bad.mkdir()
    elif kind == "symlink loop":
        bad = tmp_path / "x.loop"
        bad.symlink_to(bad)
    else:
        bad = tmp_path / "x.dev"
        bad.symlink_to(kind)  # the device, under a name the include can use (same folder)
    what = {"fifo": "is a FIFO (named pipe), expected a regular file", "folder": "is a folder, expected a regular file",
            "symlink loop": "a symlink loop"}.get(kind, "is a character device, expected a regular file")
    for name, args in _file_arguments(tmp_path, bad).items():
        if name.startswith("MJCF"):
            pytest.importorskip("mujoco")
        t0 = time.perf_counter()
        try:
            r = subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, timeout=10)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name}: {kind} hangs") from None
        dt = time.perf_counter() - t0
        assert dt <= 2.0, f"{name}: {kind} took {dt:.2f} s"
        msg = one_line_refusal(r)
        # An include is resolved (symlinks followed) before it is opened: the device is outside the folder.
        want = "is outside the model's folder" if name in ("MJCF include", "MJCF mesh") and kind.startswith("/dev") else what
        assert want in msg, (name, msg)
        assert not any((tmp_path / f"o{i}").exists() for i in range(1, 6)), f"{name}: something was written"


def test_a_fifo_as_the_scenario_file_is_refused(tmp_path, fifo):
    try:
        r = subprocess.run([str(EXE), "check", str(fifo)], capture_output=True, text=True, timeout=5)
    except subprocess.TimeoutExpired:
        raise AssertionError("a FIFO as scenario file hangs") from None
    assert "is a FIFO" in one_line_refusal(r)


def test_load_plant_refuses_a_fifo_a_device_and_bad_path_strings(tmp_path, fifo):
    for bad, what in [(fifo, "is a FIFO"), ("/dev/zero", "is a character device"), ("a\0b.urdf", "NUL"),
                      ("\ud800.urdf", "lone surrogate")]:
        with pytest.raises(nnadapt.ConfigError, match=what):
            nnadapt.load_plant(bad)


# --- 3. the 20,000-deep URDF, and URDF/MJCF messages ----------------------------------------


def _urdf(tmp_path: Path, name: str, text: str) -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def test_a_20000_deep_urdf_is_refused_not_a_segfault(tmp_path):
    f = _urdf(tmp_path, "deep.urdf", "<robot name='r'><link name='a'/>" + "<x>" * 20000 + "</x>" * 20000 + "</robot>")
    assert f.stat().st_size > 140_000
    r = nnadapt_cmd("check", ROOT / "scenarios/paper/2a.toml", "--set", f'plant={{model = "urdf", file = "{f}"}}')
    assert "elements nested more than 256 deep" in one_line_refusal(r)
    r = subprocess.run([sys.executable, "-c", f"import nnadapt; nnadapt.load_plant({str(f)!r})"], capture_output=True, text=True)
    assert r.returncode == 1 and "ScenarioError" in r.stderr and "nested more than 256 deep" in r.stderr, r.stderr


def test_urdf_duplicates_two_roots_inf_and_huge_axes_are_named(tmp_path):
    base = (MODELS / "two_link.urdf").read_text()
    cases = {
        "dup.urdf": (base.replace('name="joint2"', 'name="joint1"'), "two joints are named 'joint1'"),
        "roots.urdf": (base + "<robot name='b'><link name='l'/></robot>", "two root elements, <robot name='two_link'> and <robot name='b'>"),
        "inf.urdf": (re.sub(r'ixx="[^"]*"', 'ixx="inf"', base, count=1), "inertia ixx: expected a finite number, got inf"),
    }
    for name, (text, what) in cases.items():
        with pytest.raises(nnadapt.ScenarioError, match=what.replace("(", r"\(")):
            nnadapt.load_plant(_urdf(tmp_path, name, text))
    # An axis of 1e200s is the same axis: its length overflows, the scaled one does not.
    huge = nnadapt.load_plant(_urdf(tmp_path, "axis.urdf", base.replace('<axis xyz="0 1 0"', '<axis xyz="0 1e200 0"')))
    assert (huge.mass_matrix([0.1, 0.2]) == nnadapt.load_plant(MODELS / "two_link.urdf").mass_matrix([0.1, 0.2])).all()


def test_mjcf_includes_outside_the_models_folder_depth_and_prefixes(tmp_path):
    pytest.importorskip("mujoco")
    from nnadapt.engines.mjcf import chain_table

    (tmp_path / "outside.xml").write_text("<mujoco><option timestep=\"0.002\"/></mujoco>")
    model = tmp_path / "m" / "arm.xml"
    model.parent.mkdir()
    for inc in ("../outside.xml", str(tmp_path / "outside.xml")):
        model.write_text(f'<mujoco><include file="{inc}"/><worldbody/></mujoco>')
        with pytest.raises(nnadapt.ScenarioError, match="is outside the model's folder"):
            chain_table(str(model))
    assert chain_table(str(model), allow_outside=True)["links"][0]["name"] == "world"
    model.write_text("<mujoco>" + "<x>" * 300 + "</x>" * 300 + "</mujoco>")
    with pytest.raises(nnadapt.ScenarioError, match="nested more than 256 deep"):
        chain_table(str(model))
    with pytest.raises(nnadapt.ScenarioError) as e:
        chain_table(str(tmp_path / "missing.xml"))
    assert str(e.value).count("plant.file") == 1 and "no such file" in str(e.value) and "not a valid" not in str(e.value)


# --- 6. budgets, integers and addresses: before anything is written --------------------------


BIG = str(2**64)


@pytest.mark.parametrize("args, what", [
    (["--runs", BIG], "--runs: expected an integer in 1 ... 10000000, got 1.84e+19"),
    (["--runs", "1000000000000"], "--runs: expected an integer in 1 ... 10000000"),
    (["--workers", str(2**70)], "--workers: expected an integer in 1 ... 4096"),
    (["--scheduler", "tcp://"], "--scheduler: expected an address tcp://HOST:PORT"),
    (["--scheduler", "tcp://[::1"], "--scheduler: expected an address"),
    (["--scheduler", "inproc://x"], "--scheduler: the scheme 'inproc' is not supported"),
    (["--scheduler", "tls://10.0.0.5:8786"], "--scheduler: TLS schedulers need certificates"),
    (["--scheduler", "tcp://h:1/x"], "--scheduler: expected an address"),
    (["--scheduler", "file:///tmp/x"], "--scheduler: the scheme 'file' is not supported"),
    (["--scheduler", "tcp://h:70000"], "--scheduler: the port must be in 1 ... 65535"),
])
def test_study_integers_and_addresses_are_one_line_before_anything_is_written(tmp_path, args, what):
    out = tmp_path / "o"
    assert what in one_line_refusal(nnadapt_cmd("study", study_file(tmp_path), "--out", out, *args))
    assert not out.exists()


@pytest.mark.parametrize("edit, what", [
    (("seed = 11", f"seed = {2**64}"), "study.seed: expected an integer in 0 ... 9223372036854775807"),
    (("runs = 40", f"runs = {2**64}\nsampling = \"lhs\""), "study.runs: expected an integer in 1 ... 10000000"),
    (("chunk = 5", f"chunk = {2**70}"), "study.chunk: expected an integer in 1 ... 10000000"),
])
def test_study_file_integers_are_bounded(tmp_path, edit, what):
    p = study_file(tmp_path)
    p.write_text(p.read_text().replace(*edit))
    out = tmp_path / "o"
    assert what in one_line_refusal(nnadapt_cmd("study", p, "--out", out))
    assert not out.exists()


def test_a_10_to_the_12_grid_is_refused_before_anything_is_written(tmp_path):
    p = tmp_path / "g.toml"
    grid = ", ".join(str(float(x)) for x in range(100))
    keys = ["controller.gamma_f", "controller.gamma_g", "controller.f_max", "controller.g_max", "sim.horizon", "controller.g_min"]
    p.write_text(f'[study]\nscenarios = ["3b"]\n' + "".join(f'[[vary]]\nkey = "{k}"\ngrid = [{grid}]\n' for k in keys))
    assert "the grid has 1e+12 cells, more than the 1e+07 runs a study may have" in one_line_refusal(
        nnadapt_cmd("study", p, "--out", tmp_path / "o"))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, edit, what", [
    (["--trials", BIG], None, "--trials: expected an integer in 1 ... 1000000"),
    ([], ("seed = 3", f"seed = {2**32}"), "tune.seed: expected an integer in 0 ... 4294967295"),
    (["--workers", "0"], None, "--workers: expected an integer >= 1, got 0"),
    (["--workers", str(2**70)], None, "--workers: expected an integer in 1 ... 4096, got 1.18e+21"),
])
def test_tune_integers_are_bounded(tmp_path, args, edit, what):
    t = tmp_path / "t.toml"
    t.write_text(TUNE.replace(*edit) if edit else TUNE)
    assert what in one_line_refusal(nnadapt_cmd("tune", t, "--out", tmp_path / "o", *args))
    assert not (tmp_path / "o").exists()


def test_run_threads_past_any_machine_is_one_line(tmp_path):
    r = nnadapt_cmd("run", ROOT / "scenarios/paper/2a.toml", "--out", tmp_path / "o", "--threads", "18446744073709551616")
    assert "--threads: expected an integer in 1 ... 4096, got 1.84e+19" in one_line_refusal(r)


# --- 9. nothing outside --out; 5. Ctrl-C from the start --------------------------------------


def test_study_and_tune_write_nothing_outside_out(tmp_path):
    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    t = tmp_path / "t.toml"
    t.write_text(TUNE.replace("trials = 6", "trials = 2"))
    for cmd in (["study", study_file(tmp_path, runs=4, chunk=2)], ["tune", t]):
        out = tmp_path / cmd[0]
        r = subprocess.run([str(EXE), *map(str, cmd), "--out", str(out), "--workers", "1"], capture_output=True,
                           text=True, env=env)
        assert r.returncode == 0, r.stderr
        assert not list(scratch.iterdir()), f"{cmd[0]} wrote {list(scratch.iterdir())} into $TMPDIR"
        assert not list(out.glob(".dask-*")) and not (out / ".nnadapt.lock").exists()


@pytest.mark.parametrize("command", ["study", "tune"])
@pytest.mark.parametrize("after", [0.05, 0.2])
def test_ctrl_c_while_python_starts_stops_the_command(tmp_path, command, after):
    """In the first ≈ 0.2 s Python itself starts and imports nnadapt: a Ctrl-C then ends the process
    as CPython does (by the signal, the shell's status 130, or exit 1 during the interpreter's own start;
    with its traceback), or, once main() runs, exit 130. Either way it stops at once, having written nothing."""
    f = study_file(tmp_path, runs=2000, chunk=5, horizon=6.0) if command == "study" else tmp_path / "t.toml"
    if command == "tune":
        f.write_text(TUNE.replace("trials = 6", "trials = 400"))
    proc = subprocess.Popen([str(EXE), command, str(f), "--out", str(tmp_path / "o"), "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(after)
    t0 = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode in (130, -signal.SIGINT, 1), proc.returncode
    assert time.perf_counter() - t0 < 2.0
    out = tmp_path / "o"
    if out.exists():
        # A fast machine is in main() by 0.2 s, and the command may have begun its folder: then it
        # stopped as main() stops (130), leaving nothing half written and no lock or cluster files.
        assert proc.returncode == 130, proc.returncode
        assert not list(out.glob(".dask-*")) and not (out / ".nnadapt.lock").exists()
        for j in out.glob("*.json"):
            json.loads(j.read_text())


@pytest.mark.parametrize("command", ["study", "tune"])
@pytest.mark.parametrize("after", [0.3, 1.0])
def test_ctrl_c_early_in_study_and_tune_is_honoured(tmp_path, command, after):
    """0.3 s: the command is still starting; 1.0 s: its cluster is starting (where Ctrl-C used to be lost)."""
    if command == "study":
        f = study_file(tmp_path, runs=2000, chunk=5, horizon=6.0)
    else:
        f = tmp_path / "t.toml"
        f.write_text(TUNE.replace("trials = 6", "trials = 400"))
    out = tmp_path / "o"
    proc = subprocess.Popen([str(EXE), command, str(f), "--out", str(out), "--workers", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(after)
    assert proc.poll() is None
    os.killpg(proc.pid, signal.SIGINT)  # the whole group, as a terminal's Ctrl-C
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "nnadapt: interrupted by Ctrl-C (SIGINT)" in err and "Traceback" not in err, err
    assert not list(out.glob(".dask-*")) if out.exists() else True


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowing, as pytest sees it
def test_a_ctrl_c_that_python_swallows_stops_the_loop_at_its_next_progress_update(monkeypatch):
    # A signal's exception raised inside __del__ (or a weakref callback) is printed and dropped by Python;
    # the handler has recorded it, and the study's and tune's progress update raises it again.
    from nnadapt import interrupts
    from nnadapt.studies.study import Progress, Tally

    monkeypatch.setattr(interrupts, "CAME", [])

    class Dies:
        def __del__(self):
            interrupts.on_signal(signal.SIGINT, None)

    Dies()  # "Exception ignored in ...: KeyboardInterrupt", and Python goes on
    assert interrupts.CAME == [signal.SIGINT]
    bar = Progress(Tally(total=3), "tune", "trials", stream=io.StringIO())
    with pytest.raises(KeyboardInterrupt):
        with bar:
            bar.update()
    monkeypatch.setattr(interrupts, "CAME", [signal.SIGTERM])
    with pytest.raises(interrupts.Terminated):
        interrupts.check()


def test_a_swallowed_ctrl_c_prints_no_traceback_but_other_lost_errors_still_do(monkeypatch):
    # The CLI's unraisable hook stays quiet for the recorded signal's own exception (check() raises it
    # again), and passes every other one on to the hook it found.
    from nnadapt import interrupts

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: seen.append(type(info.exc_value)))
    monkeypatch.setattr(interrupts, "CAME", [])
    interrupts.quiet_unraisable()
    interrupts.quiet_unraisable()  # once: not wrapped twice

    class Dies:
        def __init__(self, error):
            self.error = error

        def __del__(self):
            if self.error is KeyboardInterrupt:
                interrupts.on_signal(signal.SIGINT, None)
            raise self.error

    Dies(KeyboardInterrupt)
    Dies(ValueError)
    assert interrupts.CAME == [signal.SIGINT] and seen == [ValueError]
    monkeypatch.setattr(interrupts, "CAME", [])
    Dies(RuntimeError)  # no signal came: even a KeyboardInterrupt-free path is unchanged
    assert seen == [ValueError, RuntimeError]
    assert sys.unraisablehook.nnadapt_quiet

def test_signals_inside_dask_are_held_until_a_check_and_a_second_one_acts_at_once(monkeypatch):
    # Inside interrupts.deferred() (the cluster's whole life) a signal runs its handler only at the next
    # check(), between two calls into Dask: not in one of Dask's gc callbacks, which swallowed the
    # KeyboardInterrupt and printed an AssertionError's traceback (CI, 2026-12-24). Real signals, to
    # this process's main thread, with the CLI's handler.
    import threading

    from nnadapt import interrupts

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals go to the main thread")
    interrupts.reset()
    monkeypatch.setattr(interrupts, "CAME", [])
    before = {s: signal.signal(s, interrupts.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        ran = []
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                signal.raise_signal(signal.SIGINT)  # held: nothing raised here
                ran.append("held")
                assert interrupts.CAME == []
                with pytest.raises(interrupts.Terminated):
                    signal.raise_signal(signal.SIGTERM)  # a second signal: at once
                ran.append("second")
                interrupts.check()  # the held one
        assert ran == ["held", "second"] and interrupts.CAME == [signal.SIGTERM, signal.SIGINT]
        assert signal.getsignal(signal.SIGINT) is interrupts.on_signal and interrupts._HELD == []

        # Ending the block acts on what it holds; Dask's wait acts on it within its 50-ms step.
        interrupts.reset()
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                signal.raise_signal(signal.SIGINT)
        assert interrupts._HELD == []
        from nnadapt.studies.dask_runner import _next_done

        class NeverDone:  # an as_completed whose futures never finish
            thread_condition = threading.Condition()

            def has_ready(self):
                return False

            def is_empty(self):
                return False

        interrupts.reset()
        with interrupts.deferred():
            signal.raise_signal(signal.SIGINT)
            t0 = time.perf_counter()
            with pytest.raises(KeyboardInterrupt):
                _next_done(NeverDone(), threading.Event())
            assert time.perf_counter() - t0 < 0.5
        # Off the main thread nothing is held, and check() there leaves the main thread's signal alone.
        interrupts.reset()
        errors = []

        def other_thread():
            try:
                with interrupts.deferred():
                    interrupts.check()
            except BaseException as e:  # noqa: BLE001 -- none expected
                errors.append(e)

        with interrupts.deferred():
            signal.raise_signal(signal.SIGINT)
            t = threading.Thread(target=other_thread)
            t.start()
            t.join()
            assert errors == [] and len(interrupts._HELD) == 1
            interrupts.reset()
    finally:
        for s, h in before.items():
            signal.signal(s, h)
        interrupts.reset()


def test_a_sigterm_at_its_default_inside_dask_leaves_the_block_in_order_then_ends_the_process():
    # A script (no CLI): SIGTERM at its default action is held too, leaves the block as Terminated
    # (the cluster closes), and then ends the process as the default would.
    code = ("import signal\nfrom nnadapt import interrupts\n"
            "try:\n    with interrupts.deferred():\n        signal.raise_signal(signal.SIGTERM)\n"
            "        print('held', flush=True)\n        try:\n            interrupts.check()\n"
            "        finally:\n            print('left in order', flush=True)\n"
            "finally:\n    print('after the block', flush=True)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == -signal.SIGTERM, (p.returncode, p.stderr)
    assert p.stdout.splitlines() == ["held", "left in order"], p.stdout  # ended as the block was left


# --- extras, and the suite in the background ----------------------------------------------


@pytest.mark.parametrize("command, module", [("study", "distributed"), ("tune", "optuna")])
def test_study_and_tune_without_their_extra_say_which_to_install(tmp_path, monkeypatch, capsys, command, module):
    import importlib.util

    from nnadapt import cli

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == module else real(name, *a))
    f = tmp_path / "f.toml"
    f.write_text(TUNE)
    assert cli.main([command, str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"nnadapt: error: nnadapt {command} needs the study extra ({module} is not installed): "
                   "pip install 'nnadapt[study]', or bash scripts/setup.sh study")
    assert not (tmp_path / "o").exists()


def test_the_signal_tests_pass_with_sigint_ignored_as_in_the_background(tmp_path):
    """`nohup scripts/test.sh &`: the suite starts with SIGINT ignored (conftest.py puts a handler back)."""
    test = "tests/test_reliability.py::test_a_signal_stops_a_run_within_half_a_second"
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", test],
                       capture_output=True, text=True, cwd=ROOT, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert r.returncode == 0 and "2 passed" in r.stdout, r.stdout[-2000:]


def test_the_c_abi_refuses_the_deep_urdf_and_a_fifo_without_crashing(tmp_path, fifo, capi_dir):
    """`nnadapt_controller_from_toml` reads a scenario's URDF through the same opener and parser
    (it died of SIGSEGV on the 20,000-deep file); called through ctypes in a child process."""
    lib = capi_dir / "libnnadapt.so"
    deep = _urdf(tmp_path, "deep.urdf", "<robot name='r'><link name='a'/>" + "<x>" * 20000 + "</x>" * 20000 + "</robot>")
    script = f"""
import ctypes, sys
lib = ctypes.CDLL({str(lib)!r})
for f in sys.argv[1:]:
    err = ctypes.create_string_buffer(512)
    out = ctypes.c_void_p()
    text = f'[plant]\\nmodel = "urdf"\\nfile = "{{f}}"\\n[controller]\\nkind = "computed_torque"\\n'.encode()
    rc = lib.nnadapt_controller_from_toml(text, ctypes.byref(out), err, 512)
    print(rc, out.value, err.value.decode())
"""
    r = subprocess.run([sys.executable, "-c", script, str(deep), str(fifo)], capture_output=True, text=True, timeout=10)
    assert r.returncode == 0, (r.returncode, r.stderr)
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2 and all(not l.startswith(("0 ", "None")) and " None " in l for l in lines), lines
    assert "elements nested more than 256 deep" in lines[0] and "is a FIFO (named pipe)" in lines[1], lines


# --- 7. Python values: depth, range, text kept as given ------------------------------------------


def _nested(n: int, leaf=None):
    v = [] if leaf is None else leaf
    for _ in range(n):
        v = [v]
    return v


def test_non_bmp_text_is_kept_as_given():
    assert nnadapt.load_scenario("2a").set(name="r🤖").name == "r🤖"


@pytest.mark.parametrize("call", ["from_dict", "set"])
def test_a_5000_deep_value_is_a_config_error(call):
    sc = nnadapt.load_scenario("2a")
    with pytest.raises(nnadapt.ConfigError):
        if call == "from_dict":
            nnadapt.Scenario.from_dict({"description": _nested(5000)})
        else:
            sc.set(description=_nested(5000))


@pytest.mark.parametrize("kw", [{"threads": 2**70}, {"initial_state": [10**400] * 4}])
def test_integers_past_any_range_are_config_errors(kw):
    sc = nnadapt.load_scenario("2a").set(sim__horizon=0.01)
    with pytest.raises(nnadapt.ConfigError):
        if "threads" in kw:
            nnadapt.simulate_many([sc], **kw)
        else:
            nnadapt.simulate(sc, **kw)
