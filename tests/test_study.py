"""Studies (nnadapt study): settings from (seed, run_id) alone, bad files answered like bad
scenarios, failed runs as rows, the same rows for any worker count, resume after a kill -9
of the driver and after a killed worker, a scheduler and workers started here on 127.0.0.1."""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nnadapt.studies.study import auto_chunk, done_ranges, load_runs, tail_split, todo_chunks
from nnadapt.studies.spec import SpecError, load_study

from test_cli import nnadapt_cmd

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")

# 3c shortened to 2 s (change at 1 s) so that a run takes ≈ 2 ms: the drawn settings, not the
# physics, are under test here.
SHORT_3C = f"""
[study]
description = "short 3c"
scenarios = ["{ROOT / 'scenarios/paper/3c.toml'}"]
set = ["sim.horizon=2.0", "events.0.t=1.0", "sim.metrics_window=0.5"]
runs = RUNS
seed = 11
chunk = CHUNK

[[vary]]
key = "events.0.value"
dist = "uniform"
low = 2.0
high = 4.0

[[vary]]
key = "uncertainty.0.coeff"
dist = "uniform"
low = 0.5
high = 1.5
op = "scale"

[[vary]]
key = "initial.q"
dist = "normal"
std = 0.1
op = "add"
"""


def study_file(tmp_path: Path, runs: int = 40, chunk: int = 5, extra: str = "", horizon: float = 2.0) -> Path:
    p = tmp_path / "s.toml"
    text = SHORT_3C.replace("RUNS", str(runs)).replace("CHUNK", str(chunk))
    p.write_text(text.replace("sim.horizon=2.0", f"sim.horizon={horizon}") + extra)
    return p


def rows(out: Path) -> list[dict]:
    t = load_runs(out).drop_columns(["wall_s"])
    return [dict(zip(t.column_names, r)) for r in zip(*(t[c].to_pylist() for c in t.column_names))]


# --- settings ---------------------------------------------------------------


def test_settings_derive_from_seed_and_run_id_alone(tmp_path):
    spec = load_study(study_file(tmp_path, runs=50))
    forward = [spec.run(r) for r in range(50)]
    backward = [spec.run(r) for r in reversed(range(50))][::-1]
    assert forward == backward  # order (and so chunking and retries) cannot change a run's settings
    longer = load_study(study_file(tmp_path, runs=500))
    assert [longer.run(r) for r in range(50)] == forward  # nor the number of runs (random sampling)
    m2 = np.array([v["events.0.value"] for _, v, _ in forward])
    assert m2.min() >= 2.0 and m2.max() <= 4.0 and m2.std() > 0.3  # U(2, 4): std 0.577
    visc = np.array([[v["uncertainty.0.coeff[0]"], v["uncertainty.0.coeff[1]"]] for _, v, _ in forward])
    assert np.all(visc >= 0.5 * np.array([2.0, 1.2])) and np.all(visc <= 1.5 * np.array([2.0, 1.2]))
    # The overrides put exactly the drawn values into the scenario.
    sc, values = spec.scenario(7)
    d = sc.to_dict()
    assert d["events"][0]["value"] == values["events.0.value"]
    assert d["initial"]["q"] == [values["initial.q[0]"], values["initial.q[1]"]]


def test_latin_hypercube_puts_one_run_in_every_stratum(tmp_path):
    spec = load_study(study_file(tmp_path, runs=64))
    spec_lhs = load_study(_write(tmp_path / "l.toml", study_file(tmp_path, runs=64).read_text()
                                 .replace("seed = 11", "seed = 11\nsampling = \"lhs\"")))
    for s, expect_all in ((spec_lhs, True), (spec, False)):
        m2 = np.array([s.run(r)[1]["events.0.value"] for r in range(64)])
        strata = np.floor((m2 - 2.0) / 2.0 * 64).astype(int)
        assert (len(set(strata)) == 64) is expect_all


def test_grid_runs_every_cell_once():
    spec = load_study(ROOT / "studies/gains_3b.toml")
    cells = {(v["controller.gamma_f"], v["controller.gamma_g"]) for _, v, _ in (spec.run(r) for r in range(spec.runs))}
    assert spec.runs == 35 and len(cells) == 35


def test_shipped_study_files_load():
    mc = load_study(ROOT / "studies/montecarlo_3c.toml")
    assert mc.runs == 1000 and mc.bases[0].name == "3c"
    assert mc.varied_columns[:2] == ["events.0.value", "events.0.t"]


def assert_refused_before_running(command: str, p: Path, out: Path) -> None:
    """A bad study or tune file: exit 2, one line starting with the file, nothing written."""
    r = nnadapt_cmd(command, p, "--out", out)
    assert r.returncode == 2 and r.stderr.startswith(f"nnadapt: error: {p}") and "Traceback" not in r.stderr
    assert not out.exists()


def _write(p: Path, text: str) -> Path:
    p.write_text(text)
    return p


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace('dist = "normal"', 'dist = "gaussian"'), r"vary\.2\.dist: expected one of 'uniform'"),
    (lambda s: s.replace('key = "initial.q"', 'key = "initial.qq"'), r"vary\.2\.key: 'initial\.qq' is not a key"),
    (lambda s: s.replace("runs = 40\n", ""), r"study\.runs: required"),
    (lambda s: s.replace("low = 2.0\nhigh = 4.0", "low = 2.0\nhigh = 1.0"), r"vary\.0\.high: expected a number > low"),
    (lambda s: s.replace("seed = 11", "seed = 11\nsed = 3"), r"study\.sed: unknown key"),
    (lambda s: s.replace("runs = 40", "runs = 0"), r"study\.runs: expected an integer >= 1"),
    (lambda s: s.replace('op = "add"', 'op = "times"'), r"vary\.2\.op: expected one of 'set'"),
    (lambda s: s.replace("[study]", "[study\n"), r"TOML syntax error"),
])
def test_bad_study_files_name_the_file_and_key(tmp_path, edit, match):
    p = _write(tmp_path / "bad.toml", edit(study_file(tmp_path).read_text()))
    with pytest.raises(SpecError, match=match) as e:
        load_study(p)
    assert str(e.value).startswith(str(p))
    assert_refused_before_running("study", p, tmp_path / "out")


def test_bad_override_in_a_study_is_exit_2(tmp_path):
    p = _write(tmp_path / "bad.toml", study_file(tmp_path).read_text().replace("sim.horizon=2.0", "sim.horizon=-2.0"))
    r = nnadapt_cmd("study", p, "--out", tmp_path / "out")
    assert r.returncode == 2 and "sim.horizon" in r.stderr, r.stderr


def test_todo_chunks_skip_done_runs_and_stay_aligned():
    assert todo_chunks(12, 5, []) == [(0, 4), (5, 9), (10, 11)]
    assert todo_chunks(12, 5, [(0, 4), (10, 11)]) == [(5, 9)]
    assert todo_chunks(14, 5, [(0, 4), (5, 9), (10, 11)]) == [(12, 13)]  # --runs raised after a run of 12


def test_tail_split_cuts_only_the_last_chunks_of_a_long_study_and_keeps_every_run_once():
    chunks = todo_chunks(250, 25, [(50, 74)])  # 9 chunks, one gap
    assert tail_split(chunks, 4) == chunks  # not more than 4 per worker: kept, and so its parts
    split = tail_split(chunks, 2)
    assert split[:5] == chunks[:5]
    assert split[5:9] == [(150, 157), (158, 165), (166, 173), (174, 174)]  # ⌈25/4⌉ = 7, rounded up to the lanes' 8
    assert [r for a, b in split for r in range(a, b + 1)] == [r for a, b in chunks for r in range(a, b + 1)]
    assert all(a // 25 == b // 25 for a, b in split)  # a piece never crosses a multiple of chunk
    assert tail_split(todo_chunks(12, 1, []), 2) == todo_chunks(12, 1, [])  # one-run chunks stay whole
    assert tail_split(todo_chunks(250, 5, []), 1) == todo_chunks(250, 5, [])  # one worker: nothing to balance
    assert tail_split(todo_chunks(250, 5, []), 2) == todo_chunks(250, 5, [])  # ⌈5/4⌉ = 2, rounded up to 8 runs a piece: whole chunks
    assert tail_split(todo_chunks(400, 20, []), 2)[-3:] == [(380, 387), (388, 395), (396, 399)]  # ⌈20/4⌉ = 5, rounded up to 8
    # The automatic chunk, a multiple of the core's lanes (4 or 8): every chunk and every piece too.
    sizes = [b - a + 1 for a, b in tail_split(todo_chunks(1000, auto_chunk(1000, 2), []), 2)]
    assert sum(sizes) == 1000 and all(n % 8 == 0 for n in sizes)
    assert len(sizes) == 12 + 3 * 4 + 3  # 15 chunks of 64 and one of 40; the last four cut into 16s (40: 16, 16, 8)


def test_the_automatic_chunk_gives_each_worker_about_eight_tasks_of_whole_packs():
    assert auto_chunk(100, 2) == 32  # a short study: every worker has work
    assert auto_chunk(1000, 2) == 64  # ⌈1000 / 16⌉ = 63, rounded up to the lanes' 8
    assert auto_chunk(10_000, 2) == 128 and auto_chunk(10_000, 64) == 32
    for runs in (1, 31, 257, 1001, 4099, 10**7):
        for w in (1, 2, 3, 16):
            c = auto_chunk(runs, w)
            assert c % 8 == 0 and 32 <= c <= 128
            assert c == 128 or -(-runs // c) <= 8 * w  # at most eight tasks per worker, but at the cap
            assert c == 32 or -(-runs // (c - 8)) > 8 * w  # and a chunk 8 runs smaller would give more


def test_a_study_file_without_chunk_runs_in_automatic_chunks_of_the_runs_left(tmp_path):
    p = study_file(tmp_path, runs=300)
    p.write_text(p.read_text().replace("chunk = 5\n", ""))
    assert load_study(p).chunk is None
    out = tmp_path / "out"
    r = nnadapt_cmd("study", p, "--out", out, "--workers", "1")  # one worker: no tail pieces
    assert r.returncode == 0, r.stderr
    assert done_ranges(out / "runs") == [(a, min(a + 39, 299)) for a in range(0, 300, 40)]  # auto_chunk(300, 1) = 40
    # Raised to 600 runs: the 300 left in chunks of auto_chunk(300, 1) = 40 again (of the total, 600, it would be 80),
    # aligned to multiples of 40 from the first run left.
    r = nnadapt_cmd("study", p, "--out", out, "--workers", "1", "--runs", "600")
    assert r.returncode == 0, r.stderr
    assert done_ranges(out / "runs")[8:] == [(300, 319)] + [(a, a + 39) for a in range(320, 600, 40)]
    assert [x["run_id"] for x in rows(out)] == list(range(600))


# --- running ----------------------------------------------------------------


def test_failed_and_invalid_runs_are_rows_not_the_end(tmp_path):
    # γ2 = 1e7 makes ĝ negative within the first steps (SimulationDiverged); θ_g(0) = 0.1 < g_min an
    # invalid setting (ConfigError); 0.001 runs. All three are rows.
    extra = '\n[[vary]]\nkey = "controller.gamma_g"\ngrid = [0.001, 1e7]\n\n[[vary]]\nkey = "controller.theta_g0"\ngrid = [0.5, 0.1]\n'
    p = study_file(tmp_path, runs=8, chunk=8, extra=extra)
    r = nnadapt_cmd("study", p, "--out", tmp_path / "out", "--workers", "1")
    assert r.returncode == 1, r.stderr  # some runs failed; the study completed
    got = rows(tmp_path / "out")
    assert [x["run_id"] for x in got] == list(range(8))
    by = {(x["controller.gamma_g"], x["controller.theta_g0"]): x for x in got}
    assert by[(0.001, 0.5)]["status"] == "ok" and by[(0.001, 0.5)]["rms_e_1"] > 0
    assert by[(1e7, 0.5)]["status"] == "diverged" and "g_hat" in by[(1e7, 0.5)]["message"]
    assert by[(1e7, 0.5)]["rms_e_1"] is None
    assert by[(0.001, 0.1)]["status"] == "invalid" and "theta_g0" in by[(0.001, 0.1)]["message"]
    summary = json.loads((tmp_path / "out/summary.json").read_text())
    assert summary["failed"] == 6 and summary["status"] == {"diverged": 2, "invalid": 4, "ok": 2}  # 4 cells, twice
    # A grid over two keys is drawn as one: a heatmap per metric, in the report.
    assert (tmp_path / "out/figures/grid.png").read_bytes()[:4] == b"\x89PNG"
    assert "figures/grid.png" in (tmp_path / "out/study.md").read_text()
    assert (tmp_path / "out/study.html").stat().st_size > 10_000  # self-contained: figures inline


def test_one_and_two_workers_give_the_same_rows_and_a_rerun_runs_nothing(tmp_path):
    p = study_file(tmp_path, runs=30, chunk=4)
    a = nnadapt_cmd("study", p, "--out", tmp_path / "a", "--workers", "1")
    b = nnadapt_cmd("study", p, "--out", tmp_path / "b", "--workers", "2")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert rows(tmp_path / "a") == rows(tmp_path / "b")
    assert "30/30 runs done, 0 failed" in a.stderr  # plain progress lines when not a terminal
    parts = sorted((tmp_path / "a/runs").iterdir())
    c = nnadapt_cmd("study", p, "--out", tmp_path / "a")
    assert c.returncode == 0 and "30 of 30 runs already done" in c.stdout
    assert sorted((tmp_path / "a/runs").iterdir()) == parts


def test_another_study_on_the_same_folder_is_refused_unless_force(tmp_path):
    p = study_file(tmp_path, runs=6, chunk=3)
    assert nnadapt_cmd("study", p, "--out", tmp_path / "o", "--workers", "1").returncode == 0
    q = _write(tmp_path / "q.toml", p.read_text().replace("seed = 11", "seed = 12"))
    r = nnadapt_cmd("study", q, "--out", tmp_path / "o", "--workers", "1")
    assert r.returncode == 2 and "holds a different study" in r.stderr
    r = nnadapt_cmd("study", q, "--out", tmp_path / "o", "--workers", "1", "--force")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "o/study.json").read_text())["identity"]["seed"] == 12
    (tmp_path / "x").mkdir()
    (tmp_path / "x/mine.txt").write_text("not a study")
    r = nnadapt_cmd("study", q, "--out", tmp_path / "x")
    assert r.returncode == 2 and "holds no study" in r.stderr


def _wait_parts(folder: Path, n: int, proc, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if folder.is_dir() and len(list(folder.glob("part-*.parquet"))) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError("the study ended before the kill")
        time.sleep(0.02)
    raise AssertionError(f"no {n} parts in {timeout} s")


def _runs_saved(folder: Path) -> int:
    """How many run_ids the complete parts in ``folder`` hold (by their names)."""
    return sum(b - a + 1 for a, b in done_ranges(folder))


def _kill_group(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver's own cluster, orphaned by its kill -9
    except ProcessLookupError:
        pass
    proc.wait()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """A 300-run study (≈ 7 ms a run: 60 chunks, the last ones cut smaller, in ≈ 1.5 s) and its rows from an
    uninterrupted run."""
    tmp = tmp_path_factory.mktemp("ref")
    p = study_file(tmp, runs=300, chunk=5, horizon=6.0)
    ref = nnadapt_cmd("study", p, "--out", tmp / "ref", "--workers", "2")
    assert ref.returncode == 0, ref.stderr
    return p, rows(tmp / "ref")


def test_resume_after_kill_9_of_the_driver_equals_an_uninterrupted_run(tmp_path, uninterrupted):
    p, reference = uninterrupted
    exe = Path(sys.executable).with_name("nnadapt")
    out = tmp_path / "killed"
    rng = random.Random()
    for attempt in range(2):  # killed twice, at a random moment once parts are being written
        proc = subprocess.Popen([str(exe), "study", str(p), "--out", str(out), "--workers", "2"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        _wait_parts(out / "runs", 1 + 20 * attempt, proc)
        time.sleep(rng.uniform(0.0, 0.5))
        os.kill(proc.pid, signal.SIGKILL)
        _kill_group(proc)
        assert 0 < _runs_saved(out / "runs") < 300, "the kill came too late to test anything"
    r = nnadapt_cmd("study", p, "--out", out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert "runs already done" in r.stdout
    assert rows(out) == reference  # every run_id exactly once, row for row
    assert not list((out / "runs").glob(".*")), "a temporary part file was left"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_and_workers_started_here_and_a_killed_worker(tmp_path, uninterrupted):
    """`dask scheduler` and two `dask worker`s on 127.0.0.1; one worker is killed (kill -9) mid-study:
    Dask reruns its tasks on the other, and the dataset equals a local run's, each run_id once."""
    p, reference = uninterrupted
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__LOGGING__DISTRIBUTED": "error"}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                           "--host", "127.0.0.1"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, env=env, start_new_session=True))
        exe = Path(sys.executable).with_name("nnadapt")
        out = tmp_path / "remote"
        proc = subprocess.Popen([str(exe), "study", str(p), "--out", str(out), "--scheduler", addr],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_parts(out / "runs", 3, proc)
        os.kill(procs[1].pid, signal.SIGKILL)  # a worker dies with tasks in hand
        at_kill = _runs_saved(out / "runs")
        so, se = proc.communicate(timeout=120)
        assert proc.returncode == 0, se
        assert at_kill < 300  # it died before the end
        assert rows(out) == reference
    finally:
        for q in procs:
            _kill_group(q)


def test_bad_dask_arguments_are_exit_2(tmp_path):
    p = study_file(tmp_path, runs=2)
    r = nnadapt_cmd("study", p, "--out", tmp_path / "o", "--workers", "0")
    assert r.returncode == 2 and "--workers: expected an integer >= 1" in r.stderr
    r = nnadapt_cmd("study", p, "--out", tmp_path / "o", "--scheduler", "localhost")
    assert r.returncode == 2 and "--scheduler: expected an address" in r.stderr
    r = nnadapt_cmd("study", p, "--out", tmp_path / "o", "--runs", "0")
    assert r.returncode == 2 and "--runs: expected an integer >= 1" in r.stderr


def test_ctrl_c_stops_a_study_and_the_same_command_continues(tmp_path, uninterrupted):
    p, reference = uninterrupted
    exe = Path(sys.executable).with_name("nnadapt")
    out = tmp_path / "o"
    # Its own process group, signalled whole: what Ctrl-C in a terminal does (the workers get it too).
    proc = subprocess.Popen([str(exe), "study", str(p), "--out", str(out), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_parts(out / "runs", 2, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by Ctrl-C (SIGINT)" in err and "runs are saved in" in err and "rerun the same command" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "warn" not in err.lower(), err
    assert not list(out.glob(".dask-*")), "the workers' scratch folder was left behind"
    r = nnadapt_cmd("study", p, "--out", out, "--workers", "1")
    assert r.returncode == 0 and "runs already done" in r.stdout
    assert rows(out) == reference


def test_a_damaged_part_and_a_killed_runs_temporary_files_are_handled_on_rerun(tmp_path, uninterrupted):
    """A part that does not read back whole (cut short by a crash of the machine, or damaged) is run
    again; the temporary files and scratch folders of a killed run are removed, never counted as
    someone else's files."""
    p, reference = uninterrupted
    out = tmp_path / "o"
    assert nnadapt_cmd("study", p, "--out", out, "--workers", "1").returncode == 0
    parts = sorted((out / "runs").glob("part-*.parquet"))
    parts[1].write_bytes(parts[1].read_bytes()[:100])
    (out / ".study.json.abc123.part").write_text("{")
    (out / "runs" / ".part-00000000-00000009.parquet.xyz.part").write_bytes(b"PAR1")
    (out / ".dask-scratch").mkdir()
    r = nnadapt_cmd("study", p, "--out", out, "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert rows(out) == reference
    assert not [f for f in out.rglob("*.part")] and not (out / ".dask-scratch").exists()
    # A folder that holds only such leftovers is not someone else's folder.
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / ".study.json.abc123.part").write_text("{")
    assert nnadapt_cmd("study", p, "--out", fresh, "--workers", "1").returncode == 0


def test_scenarios_and_results_travel_to_workers():
    """Item 8: what Dask ships pickles whole, and numpy scalars and arrays are settings like any other."""
    import pickle

    import nnadapt

    sc = nnadapt.load_scenario("3c").set(controller__gamma_f=np.float64(0.1), initial__q=np.array([0.1, np.float32(0.25)]),
                                        controller__gains=np.array([[20.0, 9.0], [16.0, 8.0]]), sim__horizon=np.int64(2))
    d = sc.to_dict()
    assert d["controller"]["gamma_f"] == 0.1 and d["sim"]["horizon"] == 2.0
    assert d["initial"]["q"] == [0.1, 0.25] and d["controller"]["gains"] == [[20.0, 9.0], [16.0, 8.0]]
    r = nnadapt.simulate(sc)
    back = pickle.loads(pickle.dumps(r))
    assert back.scenario.to_dict() == d and np.array_equal(back.trace.array, r.trace.array)
    assert back.metrics_json() == r.metrics_json()
    failed = nnadapt.simulate_many([sc.set(controller__gamma_g=1e7)], raise_on_failure=False)[0]
    again = pickle.loads(pickle.dumps(failed))
    assert isinstance(again, nnadapt.SimulationDiverged) and str(again) == str(failed)
    assert (again.time, again.signal, again.batch_index) == (failed.time, failed.signal, 0)
    spec = load_study(ROOT / "studies/montecarlo_3c.toml")
    assert pickle.loads(pickle.dumps(spec)).run(17) == spec.run(17)


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise():
    import io

    from nnadapt.studies.study import Progress, Tally

    class Tty(io.StringIO):
        def isatty(self):
            return True

    for stream, expect in ((Tty(), "3 failed"), (io.StringIO(), "study: 40/40 runs done, 3 failed")):
        tally = Tally(40, started=time.perf_counter())
        with Progress(tally, "study", stream=stream) as bar:
            tally.done, tally.failed = 40, 3
            bar.update()
        text = stream.getvalue()
        assert expect in text
        assert ("━" in text or "40/40" in text) if isinstance(stream, Tty) else text.count("\n") == 2


def test_a_study_that_asks_for_traces_writes_one_per_finished_run(tmp_path):
    import pyarrow.parquet as pq

    import nnadapt

    extra = '\n[[vary]]\nkey = "controller.gamma_g"\ngrid = [0.001, 1e7]\n'
    p = _write(tmp_path / "t.toml", study_file(tmp_path, runs=4, chunk=2, extra=extra).read_text()
               .replace("seed = 11", "seed = 11\ntrace = true"))
    r = nnadapt_cmd("study", p, "--out", tmp_path / "o", "--workers", "1")
    assert r.returncode == 1, r.stderr  # the γ2 = 1e7 runs diverge: rows without traces
    got = rows(tmp_path / "o")
    traced = sorted(f.name for f in (tmp_path / "o/traces").iterdir())
    assert traced == [f"run-{x['run_id']:08d}.parquet" for x in got if x["status"] == "ok"] == ["run-00000000.parquet",
                                                                                               "run-00000002.parquet"]
    spec = load_study(p)
    ref = nnadapt.simulate(spec.scenario(2)[0])
    t = pq.read_table(tmp_path / "o/traces/run-00000002.parquet")
    assert t.column_names == ref.trace.columns and np.array_equal(t["q1"].to_numpy(), ref.trace["q1"])
    # --no-trace: the same rows, no traces.
    r = nnadapt_cmd("study", p, "--out", tmp_path / "n", "--workers", "1", "--no-trace")
    assert r.returncode == 1, r.stderr
    assert not (tmp_path / "n/traces").exists() or not any((tmp_path / "n/traces").iterdir())
    assert [x["run_id"] for x in rows(tmp_path / "n")] == [x["run_id"] for x in got]


def test_fetching_a_result_whose_worker_died_ends_when_the_cluster_is_lost():
    """A task that finished on a worker that then died is run again before its result can be fetched,
    and that needs a worker: the fetch waits in steps and ends once the watchdog judges the cluster
    lost (CI once hung here: "Couldn't gather 1 keys, rescheduling"); a task's own TimeoutError is its result."""
    import threading

    from nnadapt.studies import dask_runner

    class Refetched:  # finished, but its data went with its worker
        status, cancelled = "finished", False

        def result(self, timeout=None):
            time.sleep(min(timeout or 0.01, 0.01))
            raise TimeoutError

        def cancel(self):
            self.cancelled = True

    gone = threading.Event()
    threading.Timer(0.3, gone.set).start()
    f, t0 = Refetched(), time.perf_counter()
    with pytest.raises(dask_runner._Lost):
        dask_runner._result(f, gone)
    assert f.cancelled and 0.25 < time.perf_counter() - t0 < 2.0

    class TaskTimedOut(Refetched):  # the task itself raised TimeoutError
        status = "error"

    with pytest.raises(TimeoutError):
        dask_runner._result(TaskTimedOut(), threading.Event())


def test_a_cluster_without_workers_stops_the_study_saying_why(tmp_path, uninterrupted):
    """Dask waits forever for workers (as for an autoscaler); a study stops once the scheduler has had
    none for NNADAPT_NO_WORKERS_S (120 s by default; 3 s here), exit 1, and what was saved stays."""
    p, reference = uninterrupted
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__LOGGING__DISTRIBUTED": "error", "NNADAPT_NO_WORKERS_S": "3"}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)]
    try:
        procs.append(subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                       "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=env, start_new_session=True))
        exe = Path(sys.executable).with_name("nnadapt")
        out = tmp_path / "o"
        proc = subprocess.Popen([str(exe), "study", str(p), "--out", str(out), "--scheduler", addr],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        _wait_parts(out / "runs", 2, proc)
        os.kill(procs[1].pid, signal.SIGKILL)  # the only worker dies
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1, err
        assert "no workers for 3 s" in err and "Traceback" not in err, err
        r = nnadapt_cmd("study", p, "--out", out, "--workers", "1")  # the rest, on a local cluster
        assert r.returncode == 0 and rows(out) == reference
    finally:
        for q in procs:
            _kill_group(q)
