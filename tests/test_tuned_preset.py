"""The tuned preset scenarios/tuned/ (issue 11, item 7) as numeric tests: the paper's files with one
[controller] table shared by all six, under the paper's structure, meeting every bound of
claims.PRESET_BOUNDS, robust over the Monte Carlo of 3c."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import nnadapt
from nnadapt.claims import PRESET_BOUNDS, preset_bounds
from nnadapt.scenario import PAPER_DIR, PAPER_IDS
from nnadapt.studies.spec import load_study

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "scenarios" / "tuned"
# How the recorded values were made: studies/montecarlo_3c_tuned.summary.json ("how").
RECORDED_MC = json.loads((ROOT / "studies/montecarlo_3c_tuned.summary.json").read_text())


@pytest.fixture(scope="module")
def tuned_results():
    scs = [nnadapt.load_scenario(TUNED / f"{i}.toml") for i in PAPER_IDS]
    return dict(zip(PAPER_IDS, nnadapt.simulate_many(scs, threads=2)))


def _p95_worst_joint(results) -> float:
    r = np.array([np.max(x.metrics["rms_e_last5"]) for x in results])
    return float(np.quantile(r, 0.95))


def test_tuned_files_are_the_papers_with_one_shared_controller_table():
    tables = []
    for i in PAPER_IDS:
        tuned = tomllib.loads((TUNED / f"{i}.toml").read_text())
        paper = tomllib.loads((ROOT / "scenarios/paper" / f"{i}.toml").read_text())
        assert {k: v for k, v in tuned.items() if k != "controller"} == {k: v for k, v in paper.items() if k != "controller"}
        tables.append(tuned["controller"])
        # Shipped inside the package as the paper's files are.
        assert (PAPER_DIR.parent / "tuned" / f"{i}.toml").read_text() == (TUNED / f"{i}.toml").read_text()
    assert all(t == tables[0] for t in tables)


def test_tuned_controller_keeps_the_papers_structure():
    """Normalised RBFs on the paper's grids, per-joint projection (10), (11), (13), the continuous loop."""
    for i in PAPER_IDS:
        c = nnadapt.load_scenario(TUNED / f"{i}.toml").to_dict()
        p = nnadapt.load_scenario(ROOT / "scenarios/paper" / f"{i}.toml").to_dict()
        assert c["controller"]["kind"] == "nn_adaptive" and c["controller"]["projection"] == "per_joint"
        assert c["controller"]["rbf"] == p["controller"]["rbf"] and c["controller"]["rbf"]["normalized"] is True
        for k in ("f_inputs", "g_inputs", "q_lyap", "law_sign"):
            assert c["controller"][k] == p["controller"][k]
        assert c["sim"] == p["sim"]


def test_tuned_preset_meets_every_bound(tuned_results):
    bounds = preset_bounds(tuned_results)
    measured = [b for b in bounds if b.value is not None]
    assert len(measured) == 5  # all but the Monte Carlo, tested below
    for b in measured:
        assert b.held, f"{b.what}: {b.value} (bound {b.test})"
    # And each bound per experiment, as the issue states them.
    for i in ("2a", "2b", "2c"):
        assert np.all(tuned_results[i].metrics["max_abs_e_last5"] <= PRESET_BOUNDS["regulation_max_e"])
    for i in ("3a", "3b", "3c"):
        assert np.all(tuned_results[i].metrics["rms_e_last5"] <= PRESET_BOUNDS["tracking_rms_e"])
    assert tuned_results["3c"].metrics["recovery_time"] <= PRESET_BOUNDS["recovery_time"]
    for r in tuned_results.values():
        assert np.all(r.metrics["max_abs_u"] <= PRESET_BOUNDS["max_u"]) and r.metrics["bounds_held"]


def test_paper_setting_misses_the_tracking_bounds_the_preset_meets(paper_results, tuned_results):
    """The preset is not the paper's setting under another name: the paper's misses the tracking bound."""
    paper = {b.what: b for b in preset_bounds(paper_results)}
    tuned = {b.what: b for b in preset_bounds(tuned_results)}
    key = "RMS e_i over the last 5 s, 3a–3c"
    assert paper[key].held is False and paper[key].value > 0.3 and tuned[key].held is True


def _montecarlo(runs: int):
    spec = load_study(ROOT / "studies/montecarlo_3c_tuned.toml", runs=runs)
    return nnadapt.simulate_many([spec.scenario(r)[0] for r in range(runs)], threads=2)


def test_tuned_preset_is_robust_over_100_monte_carlo_runs():
    """The first 100 runs of the recorded 1,000-run Monte Carlo (the same draws: they derive from
    (seed, run_id)), against the same bound: the recorded 95th percentile over 1,000 runs is 0.0075 rad
    and its maximum 0.0083 rad, both well below 0.05 rad, so 100 runs test the bound itself, not a looser one."""
    p95 = _p95_worst_joint(_montecarlo(100))
    assert p95 <= PRESET_BOUNDS["montecarlo_p95"]
    assert p95 <= RECORDED_MC["worst_joint_rms_e_last5"]["max"]  # 100 of the 1,000 recorded runs


@pytest.mark.slow
def test_tuned_preset_is_robust_over_1000_monte_carlo_runs():
    results = _montecarlo(1000)
    p95 = _p95_worst_joint(results)
    assert p95 <= PRESET_BOUNDS["montecarlo_p95"]
    # Regression against the recorded run (same draws; the core is bit-identical across thread counts, and
    # agrees to ~1e-12 across instruction sets, so 1e-6 relative allows for a different machine).
    assert p95 == pytest.approx(RECORDED_MC["worst_joint_rms_e_last5"]["q95"], rel=1e-6)
    assert all(r.metrics["bounds_held"] for r in results)


def test_reproduce_shows_both_settings_and_compare_runs_the_tuned_controller(tmp_path):
    from test_cli import nnadapt_cmd

    out = tmp_path / "rep"
    p = nnadapt_cmd("reproduce", "--out", out, "--only", "2b,3b", "--set", "sim.horizon=6.0")
    assert p.returncode == 0, p.stderr
    md = (out / "report.md").read_text()
    assert "| experiment | paper's claim | numeric test | paper's setting | numbers | tuned preset | numbers (tuned) |" in md
    assert "## The tuned preset's bounds (scenarios/tuned/)" in md and "| RMS e_i over the last 5 s, 3a–3c |" in md
    tuned = nnadapt.simulate(nnadapt.load_scenario(TUNED / "3b.toml").set(sim__horizon=6.0), trace=False)
    assert json.loads((out / "tuned/3b/metrics.json").read_text()) == tuned.metrics_json()
    # The comparison has the tuned controller beside the baselines; on 3b it is the same run.
    assert json.loads((out / "comparison/3b/nn_adaptive_tuned/metrics.json").read_text()) == tuned.metrics_json()
    assert "nn_adaptive_tuned" in (out / "comparison/comparison.md").read_text()
    p = nnadapt_cmd("compare", "2a", "--controllers", "pd,nn_adaptive_tuned", "--out", tmp_path / "c", "--set", "sim.horizon=2.0")
    assert p.returncode == 0, p.stderr
    ref = nnadapt.simulate(nnadapt.load_scenario(TUNED / "2a.toml").set(sim__horizon=2.0), trace=False)
    assert json.loads((tmp_path / "c/2a/nn_adaptive_tuned/metrics.json").read_text()) == ref.metrics_json()
