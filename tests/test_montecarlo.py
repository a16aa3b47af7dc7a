"""Monte Carlo: reproducible draws, results independent of the thread count."""

import csv
import json

import numpy as np

import nnadapt
from nnadapt.montecarlo import perturbed_scenarios

from test_cli import nnadapt_cmd


def base():
    return nnadapt.load_scenario("3c").set(sim__horizon=3.0, events__0__t=1.5)


def test_draws_are_seeded_and_stay_in_their_ranges():
    a = perturbed_scenarios(base(), runs=20, seed=7)
    b = perturbed_scenarios(base(), runs=20, seed=7)
    c = perturbed_scenarios(base(), runs=20, seed=8)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    assert [s.to_dict() for s in a] != [s.to_dict() for s in c]
    m2 = np.array([s.to_dict()["events"][0]["value"] for s in a])
    assert np.all((m2 >= 2.0) & (m2 <= 4.0)) and m2.std() > 0.1  # 3 kg × U(2/3, 4/3)
    visc = np.array([s.to_dict()["uncertainty"][0]["coeff"] for s in a])
    assert np.all((visc >= 0.5 * np.array([2.0, 1.2])) & (visc <= 1.5 * np.array([2.0, 1.2])))


def test_results_do_not_depend_on_threads():
    scs = perturbed_scenarios(base(), runs=8, seed=3)
    one = nnadapt.simulate_many(scs, threads=1)
    two = nnadapt.simulate_many(scs, threads=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.metrics["rms_e"], b.metrics["rms_e"])
        np.testing.assert_array_equal(a.metrics["max_abs_u"], b.metrics["max_abs_u"])


def test_montecarlo_cli(tmp_path):
    out = tmp_path / "mc"
    p = nnadapt_cmd("montecarlo", "3c", "--runs", "6", "--seed", "1", "--threads", "2", "--out", out,
                    "--set", "sim.horizon=3.0", "--set", "events.0.t=1.5")
    assert p.returncode == 0, p.stderr
    with open(out / "montecarlo.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 6 and s["failed"] == 0 and s["bounds_held_all"] is True
    p = nnadapt_cmd("montecarlo", "3c", "--runs", "0", "--out", tmp_path / "x")
    assert p.returncode == 2 and "--runs: expected an integer >= 1, got 0" in p.stderr
