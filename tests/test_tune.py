"""nnadapt tune: a small tuning on shortened scenarios, resumed from its Optuna storage; the best
setting written as scenario files that differ from their sources only in [controller]; bad
tune files answered like bad scenarios."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from nnadapt.studies.spec import SpecError
from nnadapt.studies.tune import load_tune, replace_controller

from test_cli import nnadapt_cmd
from test_study import assert_refused_before_running

ROOT = Path(__file__).resolve().parents[1]

# 2a and 3b shortened to 3 s (window 1 s): a trial takes ≈ 10 ms.
TUNE = f"""
[tune]
description = "small"
scenarios = ["{ROOT / 'scenarios/paper/2a.toml'}", "{ROOT / 'scenarios/paper/3b.toml'}"]
set = ["sim.horizon=3.0", "sim.metrics_window=1.0"]
trials = 6
seed = 3

[[objective]]
name = "tracking"
metric = "rms_e_last5"
scenarios = ["3b"]

[[constraint]]
name = "torque"
metric = "max_abs_u"
max = 150.0

[[constraint]]
name = "bounds"
metric = "bounds_held"
min = 1.0

[[param]]
name = "kp"
keys = ["controller.gains[0][0]", "controller.gains[1][0]"]
low = 10.0
high = 40.0

[[param]]
name = "gamma_f"
key = "controller.gamma_f"
low = 0.01
high = 1000.0
log = true
"""


def tune_file(tmp_path: Path, text: str = TUNE) -> Path:
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


def test_tune_writes_best_scenarios_and_resumes(tmp_path):
    p = tune_file(tmp_path)
    out = tmp_path / "out"
    r = nnadapt_cmd("tune", p, "--out", out, "--workers", "1")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["trials"] == 6 and s["chosen"] is not None
    assert (out / "optuna.sqlite3").is_file() and (out / "pareto.png").is_file() and (out / "tune.html").is_file()
    # The best setting as scenario files: each its source file with only [controller] changed, one value
    # tied to both joints' k_p.
    for name in ("2a", "3b"):
        best = tomllib.loads((out / "best" / f"{name}.toml").read_text())
        src = tomllib.loads((ROOT / f"scenarios/paper/{name}.toml").read_text())
        assert {k: v for k, v in best.items() if k != "controller"} == {k: v for k, v in src.items() if k != "controller"}
        c = best["controller"]
        assert c["gains"][0][0] == c["gains"][1][0] == pytest.approx(s["chosen"]["values"]["kp"], rel=1e-5)
        assert c["gamma_f"] == pytest.approx(s["chosen"]["values"]["gamma_f"], rel=1e-5)
    # A rerun with more trials goes on from the storage (6 done, 3 more).
    r = nnadapt_cmd("tune", p, "--out", out, "--trials", "9", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "6 trials already done; running 3 more" in r.stdout
    assert json.loads((out / "summary.json").read_text())["trials"] == 9
    # A different tune file on the same folder is refused.
    q = tune_file(tmp_path, TUNE.replace("seed = 3", "seed = 4"))
    r = nnadapt_cmd("tune", q, "--out", out)
    assert r.returncode == 2 and "holds a different tuning" in r.stderr


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace('key = "controller.gamma_f"', 'key = "controller.gama_f"'), r"param\.1\.keys: 'controller\.gama_f' is not a key"),
    (lambda s: s.replace('"controller.gains[0][0]", ', '"controller.gains", '), r"param\.0\.keys: 'controller\.gains' is a list"),
    (lambda s: s.replace('scenarios = ["3b"]', 'scenarios = ["3x"]'), r"objective\.0\.scenarios: expected a non-empty subset of 2a, 3b"),
    (lambda s: s.replace("max = 150.0", "max = 150.0\nmin = 1.0"), r"constraint\.0: expected exactly one of `max`"),
    (lambda s: s.replace("low = 10.0\nhigh = 40.0", "low = 10.0\nhigh = 5.0"), r"param\.0\.high: expected low < high"),
    (lambda s: s.replace("trials = 6", "trials = 6\nsampler = \"grid\""), r"tune\.sampler: expected one of 'tpe', 'cmaes'"),
    (lambda s: s.replace("low = 0.01\nhigh = 1000.0\nlog = true", "low = -2.0\nhigh = -1.0"),
     r"param: the middle of every range must make a valid scenario; it gives: .*gamma_f"),
])
def test_bad_tune_files_name_the_file_and_key(tmp_path, edit, match):
    p = tune_file(tmp_path, edit(TUNE))
    with pytest.raises(SpecError, match=match):
        load_tune(p)
    assert_refused_before_running("tune", p, tmp_path / "o")


def test_replace_controller_keeps_everything_else():
    text = (ROOT / "scenarios/paper/3c.toml").read_text()
    new = replace_controller(text, '[controller]\nkind = "nn_adaptive"\ngamma_f = 5.0\n', "# tuned\n")
    assert "# docs/method.md §3-§4 defaults, written out." not in new and "# tuned\n[controller]" in new
    a, b = tomllib.loads(text), tomllib.loads(new)
    assert b["controller"] == {"kind": "nn_adaptive", "gamma_f": 5.0}
    assert {k: v for k, v in a.items() if k != "controller"} == {k: v for k, v in b.items() if k != "controller"}
    assert new.count("\n") < text.count("\n")  # the old table's lines are gone, the others all kept
    assert "# tau_c = [2 qd1" in new and "# Payload change" in new
