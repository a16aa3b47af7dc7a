"""End-to-end CLI tests, each in a temporary folder."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import nnadapt
from nnadapt import cli
from nnadapt import output as results
from nnadapt.scenario import PAPER_DIR

SHORT = ["--set", "sim.horizon=3.0"]
COLUMNS = (["t"] + [f"{g}{i}" for g in ("q", "qd", "q_ref", "qd_ref", "u", "f_hat", "g_hat",
                                         "theta_f_norm", "theta_g_norm", "theta_g_min") for i in (1, 2)])
METRIC_KEYS = {"rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u", "final_theta_f_norm",
               "final_theta_g_norm", "theta_g_min", "bounds_held"}


def nnadapt_cmd(*args, cwd=None):
    """Runs the installed console script, as a user would."""
    exe = Path(sys.executable).with_name("nnadapt")
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_run_writes_trace_and_metrics(tmp_path):
    p = nnadapt_cmd("run", PAPER_DIR / "3b.toml", "--out", tmp_path / "results", *SHORT)
    assert p.returncode == 0, p.stderr
    d = tmp_path / "results" / "3b"
    with open(d / "trace.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == COLUMNS
    assert len(rows) == 1 + 3001 and float(rows[1][1]) == 0.5 and float(rows[-1][0]) == pytest.approx(3.0)
    m = json.loads((d / "metrics.json").read_text())
    assert set(m) >= METRIC_KEYS and len(m["rms_e"]) == 2 and m["bounds_held"] is True
    # The CSV agrees with the API to its 12 printed digits.
    r = nnadapt.simulate(nnadapt.load_scenario("3b").set(sim__horizon=3.0))
    assert float(rows[-1][1]) == pytest.approx(r.trace["q1"][-1], rel=1e-11)
    if results.have_parquet():
        import pyarrow.parquet as pq

        t = pq.read_table(d / "trace.parquet")
        assert t.column_names == COLUMNS and t.num_rows == 3001


def test_reproduce_two_experiments(tmp_path):
    out = tmp_path / "rep"
    p = nnadapt_cmd("reproduce", "--out", out, "--only", "2c,3b", "--set", "sim.horizon=6.0")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no progress display when not on a terminal
    for eid in ("2c", "3b"):
        for f in ("trace.csv", "metrics.json", "figure.png"):
            assert (out / eid / f).stat().st_size > 0
        assert (out / eid / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "2a").exists()
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for claim in ("good transient, no steady-state error", "small steady-state error",
                  "the payload change is taken into account rapidly", "acceptable tracking error",
                  "mainly the torques change"):
        assert claim in md and claim in html
    assert "not tested" in md  # 2a, 3a were not run
    assert "data:image/png;base64," in html and "<img" in html and "src='summary" not in html
    for reading in ("plain (un-normalised) Gaussians", "stacked Frobenius norm", "element-wise box", "γ = 0"):
        assert reading in md
    assert "`controller.rbf.normalized` = true" in md
    # The same experiments under every controller, linked from the report.
    with open(out / "comparison/comparison.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["experiment"], r["status"]) for r in rows] == [(e, "ok") for e in ("2c", "3b") for _ in range(7)]  # 6 kinds + tuned
    assert (out / "comparison/3b/lewis_nn/trace.parquet").exists()  # compare writes Parquet traces
    assert "[comparison/comparison.html](comparison/comparison.html)" in md
    assert "<a href='comparison/comparison.html'>" in html and "under PD, computed torque, Slotine–Li" in html


def test_set_changes_weights(tmp_path):
    a = nnadapt_cmd("run", PAPER_DIR / "3b.toml", "--out", tmp_path / "a", *SHORT)
    b = nnadapt_cmd("run", PAPER_DIR / "3b.toml", "--out", tmp_path / "b", *SHORT, "--set", "controller.gamma_f=0.5")
    assert a.returncode == b.returncode == 0
    ma = json.loads((tmp_path / "a/3b/metrics.json").read_text())
    mb = json.loads((tmp_path / "b/3b/metrics.json").read_text())
    assert all(y > 10 * x for x, y in zip(ma["final_theta_f_norm"], mb["final_theta_f_norm"]))


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD_INPUTS = {
    "syntax": ("[sim\nhorizon = 1", r"bad\.toml: TOML syntax error at line 1, column 5"),
    "unknown key": ("[controller]\ngama_f = 0.1", r"bad\.toml: controller\.gama_f: unknown key `gama_f`; did you mean `gamma_f`\?"),
    "wrong type": ("[sim]\nhorizon = \"long\"", r"bad\.toml: sim\.horizon: expected a number, got \"long\""),
    "out of range": ("[controller]\ng_min = 3.0", r"bad\.toml: controller\.g_min: expected g_min < g_max"),
    "non-finite": ("[sim]\ndt = nan", r"bad\.toml: sim\.dt: expected a finite value > 0, got NaN"),
    "empty": ("", r"bad\.toml: the scenario is empty"),
    "wrong joints": ("[initial]\nq = [0.1, 0.2, 0.3]", r"bad\.toml: initial\.q: expected 2 entries, got 3"),
}


@pytest.mark.parametrize("kind", list(BAD_INPUTS))
def test_bad_input_exit_2_clear_message(tmp_path, kind):
    text, pattern = BAD_INPUTS[kind]
    f = write(tmp_path, "bad.toml", text)
    for cmd in (["run", f, "--out", tmp_path / "out"], ["check", f]):
        p = nnadapt_cmd(*cmd, cwd=tmp_path)
        assert p.returncode == 2, (kind, p.stdout, p.stderr)
        assert "Traceback" not in p.stderr
        import re

        assert re.search(pattern, p.stderr), p.stderr
        assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_missing_file_and_bad_set(tmp_path):
    p = nnadapt_cmd("run", tmp_path / "nope.toml", "--out", tmp_path / "o")
    assert p.returncode == 2 and "nope.toml: no such file" in p.stderr and "Traceback" not in p.stderr
    p = nnadapt_cmd("show", PAPER_DIR / "3b.toml", "--set", "sim.horizon")
    assert p.returncode == 2 and "--set sim.horizon: expected key.path=value" in p.stderr
    # It parses, but show, check and run all check the invariants.
    for cmd in ("show", "check"):
        p = nnadapt_cmd(cmd, PAPER_DIR / "3b.toml", "--set", "sim.horizon=inf")
        assert p.returncode == 2 and "sim.horizon: expected a finite value > 0, got inf" in p.stderr
    p = nnadapt_cmd("reproduce", "--out", tmp_path / "r", "--only", "2a,9z")
    assert p.returncode == 2 and "--only: unknown '9z'" in p.stderr


def test_failed_run_exit_1_others_still_run(tmp_path):
    bad = write(tmp_path, "diverge.toml", (PAPER_DIR / "2a.toml").read_text().replace("qd = [2.0, 1.0]", "qd = [1e200, 1.0]"))
    p = nnadapt_cmd("run", bad, PAPER_DIR / "2b.toml", "--out", tmp_path / "o", *SHORT)
    assert p.returncode == 1
    assert "run failed" in p.stderr and "simulation stopped at t = " in p.stderr and "Traceback" not in p.stderr
    assert (tmp_path / "o/2b/metrics.json").exists()
    assert not (tmp_path / "o/diverge/metrics.json").exists()
    assert "simulation stopped" in (tmp_path / "o/diverge/FAILED.txt").read_text()


def test_reproduce_marks_a_failed_experiment(tmp_path):
    from nnadapt.reproduce import reproduce

    sdir = tmp_path / "sc"
    sdir.mkdir()
    (sdir / "2a.toml").write_text((PAPER_DIR / "2a.toml").read_text().replace("qd = [2.0, 1.0]", "qd = [1e200, 1.0]"))
    (sdir / "2b.toml").write_text((PAPER_DIR / "2b.toml").read_text())
    code = reproduce(tmp_path / "out", ids=["2a", "2b"], overrides=["sim.horizon=3.0"], scenario_dir=sdir)
    assert code == 1
    md = (tmp_path / "out/report.md").read_text()
    assert "| 2a | FAILED |" in md and "not tested" in md
    assert (tmp_path / "out/2b/trace.csv").exists()


def test_run_into_a_used_folder_needs_force_only_for_a_collision(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    p = nnadapt_cmd("run", PAPER_DIR / "2a.toml", "--out", out, *SHORT)  # other files: fine
    assert p.returncode == 0 and (out / "2a/trace.csv").exists() and (out / "keep.txt").exists()
    p = nnadapt_cmd("run", PAPER_DIR / "2b.toml", "--out", out, *SHORT)  # another run folder: fine
    assert p.returncode == 0 and (out / "2b/metrics.json").exists()
    p = nnadapt_cmd("run", PAPER_DIR / "2a.toml", "--out", out, *SHORT)  # the same folder again: refused
    assert p.returncode == 2 and "2a exist already (use --force to replace them)" in p.stderr
    p = nnadapt_cmd("run", PAPER_DIR / "2a.toml", "--out", out, *SHORT, "--force")
    assert p.returncode == 0 and (out / "2a/trace.csv").exists() and (out / "keep.txt").exists()
    p = nnadapt_cmd("compare", PAPER_DIR / "2a.toml", "--controllers", "pd", "--out", out, *SHORT)
    assert p.returncode == 2 and "folder is not empty (use --force" in p.stderr  # compare still wants its own folder


def test_interrupted_write_leaves_no_partial_file(tmp_path, monkeypatch):


    target = tmp_path / "trace.csv"

    def explode(tmp):
        tmp.write_text("t,q1\n0,0.5\n")  # half a file
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        with results.atomic_path(target) as tmp:
            explode(tmp)
    assert not target.exists()
    assert os.listdir(tmp_path) == []
    # An existing file is replaced whole or kept whole.
    results.write_text(target, "old\n")
    with pytest.raises(KeyboardInterrupt):
        with results.atomic_path(target) as tmp:
            explode(tmp)
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["trace.csv"]


def test_show_prints_resolved_toml_and_check(tmp_path):
    p = nnadapt_cmd("show", PAPER_DIR / "3c.toml", "--set", "controller.gamma_f=0.02")
    assert p.returncode == 0
    assert "gamma_f = 0.02" in p.stdout and "width = 2.0943951023931953" in p.stdout and "trace_every = 1" in p.stdout
    sc = nnadapt.Scenario.from_toml(p.stdout)
    assert sc.to_dict()["controller"]["gamma_f"] == 0.02
    p = nnadapt_cmd("check", *sorted(PAPER_DIR.glob("*.toml")))
    assert p.returncode == 0 and p.stdout.count(": ok") == 6


def test_cli_main_in_process(tmp_path, capsys):
    """The same entry point, called in-process (no subprocess), for coverage of main()."""
    assert cli.main(["check", str(PAPER_DIR / "2a.toml")]) == 0
    assert cli.main(["check", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: no such file" in capsys.readouterr().err


def test_missing_matplotlib_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import fails as if not installed
    assert cli.main(["reproduce", "--out", str(tmp_path / "r"), "--only", "2a"]) == 2
    err = capsys.readouterr().err
    assert "figures need matplotlib: pip install 'nnadapt[plot]'" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_reproduce_only_leaves_no_stale_folders_and_names_the_overrides(tmp_path):
    from nnadapt.reproduce import reproduce

    out = tmp_path / "rep"
    assert reproduce(out, ids=["2a", "2b"], overrides=["sim.horizon=2.0"]) in (0, 1)
    assert (out / "2a" / "metrics.json").exists() and (out / "comparison" / "2a").exists()
    (out / "2a" / "notes.txt").write_text("mine")  # a folder with a file nnadapt did not write stays
    assert reproduce(out, ids=["2b"], overrides=["sim.horizon=2.0", "controller.gamma_f=0.05"]) in (0, 1)
    assert (out / "2a" / "notes.txt").exists() and not (out / "comparison" / "2a").exists()
    assert (out / "2b" / "metrics.json").exists()
    md = (out / "report.md").read_text()
    assert "Settings overridden with `--set`" in md and "`controller.gamma_f=0.05`" in md
