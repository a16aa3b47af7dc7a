"""The Python API: scenarios, simulate, simulate_many, errors."""

import inspect

import numpy as np
import pytest

import nnadapt
from nnadapt import ConfigError, ScenarioError, _core

COLUMNS = (["t"] + [f"{g}{i}" for g in ("q", "qd", "q_ref", "qd_ref", "u", "f_hat", "g_hat",
                                         "theta_f_norm", "theta_g_norm", "theta_g_min") for i in (1, 2)])
METRIC_KEYS = {"rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u", "final_theta_f_norm",
               "final_theta_g_norm", "theta_g_min", "bounds_held"}


def short(eid="3b", **kw):
    return nnadapt.load_scenario(eid).set(sim__horizon=2.0, **kw)


def test_readme_example():
    sc = nnadapt.load_scenario("scenarios/paper/3b.toml")
    res = nnadapt.simulate(sc)
    assert res.metrics["rms_e_last5"].shape == (2,)
    assert res.trace["q1"].shape == res.trace["u2"].shape == (40001,)
    assert list(res.trace) == COLUMNS
    assert METRIC_KEYS <= set(res.metrics)
    # The trace starts at x(0) = [0.5, 2, -0.5, 1] and the reference at its t = 0 value.
    assert res.trace["q1"][0] == 0.5 and res.trace["qd1"][0] == 2.0 and res.trace["q_ref2"][0] == 2.0


def test_trace_every_and_sampled_loop():
    r = nnadapt.simulate(short(sim__trace_every=10))
    assert r.trace.nrow == 201 and r.trace["t"][1] == pytest.approx(0.01)
    r = nnadapt.simulate(short(sim__loop="sampled", sim__control_period=0.005))
    assert r.trace.nrow == 401 and r.metrics["bounds_held"]


def test_set_reaches_the_core():
    a = nnadapt.simulate(short(), trace=False).metrics["final_theta_f_norm"]
    b = nnadapt.simulate(short(controller__gamma_f=0.1), trace=False).metrics["final_theta_f_norm"]
    assert np.all(b > 5 * a)  # θ̇_f = −γ1 s φ: ten times γ1, about ten times the weights


def test_from_dict_and_show_round_trip():
    sc = nnadapt.Scenario.from_dict({"sim": {"horizon": 1.0}, "initial": {"q": [0.1, 0.2]}}, name="mine")
    assert sc.name == "mine"
    d = sc.to_dict()
    assert d["controller"]["gains"] == [[16.0, 8.0], [16.0, 8.0]]
    again = nnadapt.Scenario.from_toml(sc.to_toml())
    assert again.to_dict() == d


@pytest.mark.parametrize("sets, path, text", [
    ({"controller__rbf__position__width": -1.0}, "controller.rbf.position.width", "expected a finite width > 0, got -1"),
    ({"controller__g_min": 3.0}, "controller.g_min", "expected g_min < g_max, got g_min = 3 and g_max = 2.5"),
    ({"controller__theta_g0": 0.1}, "controller.theta_g0", "expected theta_g0 >= g_min = 0.5"),
    ({"controller__gains": [[16.0, -8.0], [16.0, 8.0]]}, "controller.gains[0]", "must be Hurwitz"),
    ({"initial__q": [0.0, 0.0, 0.0]}, "initial.q", "expected 2 entries, got 3"),
    ({"controller__gains": [[16.0, 8.0]]}, "controller.gains", "expected 2 entries, got 1"),
])
def test_invalid_settings_raise_value_errors(sets, path, text):
    sc = nnadapt.load_scenario("3b").set(**sets)
    with pytest.raises(ConfigError, match=text) as ei:
        nnadapt.simulate(sc)
    assert isinstance(ei.value, ValueError)
    assert ei.value.path == path
    assert str(ei.value).startswith("3b: " + path) or str(ei.value).startswith(path)


def test_unknown_key_suggests_nearest():
    with pytest.raises(ScenarioError, match=r"unknown key `gama_f`; did you mean `gamma_f`\?"):
        nnadapt.load_scenario("3b", overrides=["controller.gama_f=1"])


def test_simulate_many_matches_simulate_and_ignores_threads():
    scs = [short(controller__gamma_f=g) for g in (0.0, 0.01, 0.1, 1.0)]
    one = [nnadapt.simulate(s, trace=False).metrics for s in scs]
    for threads in (1, 2):
        many = nnadapt.simulate_many(scs, threads=threads)
        for a, b in zip(one, many):
            for k in METRIC_KEYS:
                np.testing.assert_array_equal(a[k], b.metrics[k])


def test_lanes_give_the_runs_alone_bit_for_bit():
    # One structure, per-run payload, event time and x(0): packed four or eight at a time (plus one alone).
    scs = [nnadapt.load_scenario("3c").set(sim__horizon=3.0, events__0__t=1.0 + 0.2 * k, events__0__value=2.0 + 0.1 * k,
                                           initial__q=[0.5 + 0.01 * k, -0.5]) for k in range(9)]
    scs[6] = scs[6].set(initial__qd=[1e200, 0.0])  # one failing run inside the second pack
    alone = nnadapt.simulate_many(scs, lanes=1, raise_on_failure=False)
    for lanes in (4, 8, None):  # None: the CPU's
        if lanes == 8 and 8 not in _core.pack_lane_counts():
            # Not in this build, or not on this CPU: says which (the feature, or the CPU's missing extensions).
            with pytest.raises(ConfigError, match="lanes8.*AVX-512"):
                nnadapt.simulate_many(scs, lanes=8)
            continue
        packed = nnadapt.simulate_many(scs, lanes=lanes, raise_on_failure=False)
        for k, (a, b) in enumerate(zip(alone, packed)):
            if k == 6:
                assert isinstance(b, nnadapt.SimulationDiverged) and b.batch_index == 6 and (b.time, b.signal) == (a.time, a.signal)
                continue
            assert a.metrics_json() == b.metrics_json(), (lanes, k)
            assert np.array_equal(a.final_state, b.final_state), (lanes, k)
    with pytest.raises(ConfigError) as ei:
        nnadapt.simulate_many(scs[:1], lanes=3)
    assert ei.value.path == "lanes"


def test_the_set_up_builds_packs_of_8_exactly_where_the_core_runs_them():
    # scripts/setup.sh reads the CPU's flags (Linux's spelling) and the core asks the CPU itself
    # (nnadapt-core's cpu::AVX512): the two lists must name the same features.
    import os
    import platform
    import re
    from pathlib import Path
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        pytest.skip("the set-up's check reads x86-64 Linux's /proc/cpuinfo")
    setup = (Path(__file__).resolve().parent.parent / "scripts" / "setup.sh").read_text()
    wanted = re.search(r"for f in (.*?); do", setup, re.S).group(1).replace("\\", " ").split()
    flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags")).split(":")[1].split()
    setup_sees = all(f in flags for f in wanted)
    if not setup_sees:
        assert 8 not in _core.pack_lane_counts(), f"the core runs packs of 8 on a CPU where scripts/setup.sh sees none of {sorted(set(wanted) - set(flags))}"
    elif os.environ.get("NNADAPT_LANES8", "auto") == "0":
        pytest.skip("NNADAPT_LANES8=0: built without packs of 8")
    else:
        assert 8 in _core.pack_lane_counts(), ("scripts/setup.sh builds packs of 8 on this CPU, but the core offers none: "
                                               "an extension built another way (rerun scripts/setup.sh), or the two feature lists disagree")


def test_simulate_many_reports_failures_once():
    bad = short(initial__qd=[1e200, 0.0])
    with pytest.raises(nnadapt.SimulationDiverged) as ei:
        nnadapt.simulate_many([short(), bad])
    assert ei.value.batch_index == 1
    out = nnadapt.simulate_many([short(), bad], raise_on_failure=False)
    assert isinstance(out[0], nnadapt.Result) and isinstance(out[1], nnadapt.SimulationDiverged)


def test_divergence_names_time_and_signal():
    with pytest.raises(nnadapt.SimulationDiverged) as ei:
        nnadapt.simulate(short(initial__qd=[1e200, 0.0]))
    e = ei.value
    assert e.signal and 0.0 <= e.time < 1.0
    assert "simulation stopped at t = " in str(e)


def test_no_kwargs_catch_alls():
    """Public functions take named parameters only (no **kwargs swallowing typos);
    Scenario.set is the one deliberate exception: its keys are checked by the schema."""
    for fn in (nnadapt.simulate, nnadapt.simulate_many, nnadapt.load_scenario, nnadapt.Scenario.from_toml,
               nnadapt.Scenario.from_dict):
        kinds = {p.kind for p in inspect.signature(fn).parameters.values()}
        assert inspect.Parameter.VAR_KEYWORD not in kinds, fn.__name__
    with pytest.raises(ScenarioError, match="unknown key `horizn`"):
        nnadapt.load_scenario("3b").set(sim__horizn=1.0)
