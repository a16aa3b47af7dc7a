"""The paper's six experiments (docs/method.md §5): Theorem 1's invariants at every
sample, and each claim as a numeric bound. Where the claim does not hold
under the default reading, the test asserts what the model does give (docs/method.md
§5 says what to expect) and says so."""

import numpy as np
import pytest

from nnadapt import claims

F_MAX, G_MIN, G_MAX = 20.0, 0.5, 2.5  # docs/method.md §4, as in the shipped scenarios


@pytest.mark.parametrize("eid", ["2a", "2b", "2c", "3a", "3b", "3c"])
def test_theorem1_bounds_every_sample(paper_results, eid):
    r = paper_results[eid]
    tr = r.trace
    assert r.metrics["bounds_held"] is True
    for i in (1, 2):
        assert tr[f"theta_f_norm{i}"].max() <= F_MAX * (1 + 1e-12)
        assert tr[f"theta_g_norm{i}"].max() <= G_MAX * (1 + 1e-12)
        assert tr[f"theta_g_min{i}"].min() >= G_MIN * (1 - 1e-12)
        # ĝ_i ≥ g_m: normalised networks are a partition of unity (docs/method.md §2).
        assert tr[f"g_hat{i}"].min() >= G_MIN * (1 - 1e-12)
        # Bounded e and u: finite, and within a generous physical envelope.
        assert np.all(np.isfinite(tr[f"u{i}"])) and np.abs(tr[f"u{i}"]).max() < 200.0
        assert np.abs(tr[f"q_ref{i}"] - tr[f"q{i}"]).max() < 3.0


def test_claims_under_the_default_reading(paper_results):
    """2a–2c hold; 3a–3c do not (the tracking error stays ~0.4 rad RMS, and
    the payload change of 3c is not compensated), exactly as docs/method.md §5 expects
    with γ1 = 0.01, γ2 = 0.001."""
    got = {c.experiment: c for c in claims.evaluate(paper_results)}
    assert [got[e].held for e in ("2a", "2b", "2c")] == [True, True, True], [got[e].numbers for e in got]
    assert [got[e].held for e in ("3a", "3b", "3c")] == [False, False, False]


def test_regulation_numbers(paper_results):
    # 2a: no steady-state error: max |e| over the last 5 s < 1e-3 rad (measured 2.4e-5, 9.9e-5).
    m = paper_results["2a"].metrics
    assert np.all(m["max_abs_e_last5"] < 1e-3)
    # 2b: friction and disturbances leave a small offset: < 0.05 rad, and above the nominal's.
    m2b = paper_results["2b"].metrics
    assert np.all(m2b["max_abs_e_last5"] < 0.05)
    assert np.all(m2b["max_abs_e_last5"] > m["max_abs_e_last5"])
    # 2c: the payload change moves the error by little and it recovers: peak after 15 s < 0.05 rad.
    r = paper_results["2c"]
    after = r.trace["t"] >= 15.0
    assert np.abs(r.trace["q_ref1"] - r.trace["q1"])[after].max() < 0.05


def test_tracking_numbers_what_the_model_gives(paper_results):
    """Not the paper's claim: the model's own behaviour under the default
    reading. 3a's last-5-s RMS error is about 0.39 rad on joint 1 (not small);
    3c's is more than twice 3b's (the payload change is not compensated)."""
    a, b, c = (paper_results[e].metrics for e in ("3a", "3b", "3c"))
    assert 0.1 < a["rms_e_last5"][0] < 1.0
    assert np.all(b["rms_e_last5"] < 1.0)
    assert np.all(c["rms_e_last5"] > 2.0 * b["rms_e_last5"])
    # 3c: mainly the torques change: max |u1| after the change well above before it.
    tr = paper_results["3c"].trace
    before, late = (tr["t"] >= 15) & (tr["t"] < 20), tr["t"] >= 35
    assert np.abs(tr["u1"][late]).max() > 1.5 * np.abs(tr["u1"][before]).max()


def test_sign_flip_is_clearly_worse():
    """docs/method.md §6: flipping the adaptation laws' sign makes 3b clearly worse
    (measured: joint-1 last-5-s RMS 0.42 → 0.90 rad)."""
    import nnadapt

    sc = nnadapt.load_scenario("3b")
    good = nnadapt.simulate(sc, trace=False).metrics
    bad = nnadapt.simulate(sc.set(controller__law_sign=-1), trace=False).metrics
    assert bad["rms_e_last5"][0] > 1.5 * good["rms_e_last5"][0]


def test_regression_snapshot(paper_results):
    """Regression, not ground truth: values of our own output recorded when
    this test was written (RK4 1 ms, default reading); a change here means the
    numerics changed. Tolerance 1e-6 relative allows for libm differences."""
    recorded = {
        "2a": {"rms_e": [0.11106955231192374, 0.042756936447143866]},
        "3b": {"rms_e_last5": [0.4207613575716797, 0.13443912412230644]},
        "3c": {"rms_e_last5": [1.030336304421317, 0.7199160163443652]},
    }
    for eid, vals in recorded.items():
        for key, v in vals.items():
            np.testing.assert_allclose(paper_results[eid].metrics[key], v, rtol=1e-6)
