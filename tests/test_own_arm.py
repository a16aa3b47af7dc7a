"""Your own arm (issue 18): defaults derived from the arm, the step size checked against it,
torque limits, honest verdicts, decimated traces."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import nnadapt
from nnadapt import ConfigError, SimulationDiverged
from nnadapt.plant import plant_of

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "crates" / "nnadapt-sim" / "models"
BASE_KINDS = ["nn_adaptive", "pd", "computed_torque", "slotine_li"]


def own(arm: str, kind: str, **sets) -> nnadapt.Scenario:
    """The shipped tracking scenario of `arm` with only [plant], [initial], [reference] and `kind` kept."""
    d = nnadapt.load_scenario(ROOT / "scenarios" / arm / "tracking.toml").to_dict()
    sc = nnadapt.Scenario.from_dict({"name": f"{arm}_{kind}", "plant": {"model": "urdf", "file": arm},
                                     "initial": d["initial"], "reference": d["reference"],
                                     "controller": {"kind": kind}, "sim": {"horizon": 20.0}})
    return sc.set(**sets) if sets else sc


@pytest.mark.parametrize("arm", ["panda", "ur5"])
@pytest.mark.parametrize("kind", BASE_KINDS)
def test_derived_defaults_track_on_the_bundled_arms(arm, kind):
    res = nnadapt.simulate(own(arm, kind), trace=False)
    m = res.metrics
    assert m["tracking"] and m["verdict"].startswith("tracking"), m["verdict"]
    assert m["rms_e_last5"].max() <= 0.05
    assert m["saturation_fraction"].max() == 0.0  # within the URDF's effort limits


def scaled_two_link(tmp_path: Path, factor: float) -> Path:
    text = (MODELS / "two_link.urdf").read_text().replace('<mass value="1"', f'<mass value="{factor:g}"')
    p = tmp_path / f"two_link_x{factor:g}.urdf"
    p.write_text(text)
    return p


@pytest.mark.parametrize("factor", [10.0, 0.1])
@pytest.mark.parametrize("kind", BASE_KINDS)
def test_derived_defaults_scale_with_the_masses(tmp_path, factor, kind):
    urdf = scaled_two_link(tmp_path, factor)
    sc = nnadapt.Scenario.from_dict({"plant": {"model": "urdf", "file": str(urdf)}, "initial": {"q": [0.3, 0.2]},
                                     "reference": {"kind": "sines", "amplitude": [[0.5], [0.4]], "frequency": [[1.0], [1.5]]},
                                     "controller": {"kind": kind}, "sim": {"horizon": 20.0}})
    m = nnadapt.simulate(sc, trace=False).metrics
    assert m["tracking"] and m["rms_e_last5"].max() <= 0.05, m["verdict"]


def test_derived_values_follow_the_inertia(tmp_path):
    light, heavy = (nnadapt.Scenario.from_dict({"plant": {"model": "urdf", "file": str(scaled_two_link(tmp_path, f))},
                                                "controller": {"kind": "pd"}}).to_dict()["controller"] for f in (0.1, 10.0))
    # K = [ω² M_ii, 2ζω M_ii]: M scales with the masses, so do the gains (100×); gravity compensated.
    assert np.allclose(np.array(heavy["gains"]), 100 * np.array(light["gains"]), rtol=1e-12)
    assert heavy["gravity_compensation"] is True
    shown = nnadapt.Scenario.from_dict({"plant": {"model": "urdf", "file": str(scaled_two_link(tmp_path, 10.0))},
                                        "controller": {"kind": "pd", "gains": [[1.0, 1.0]] * 2}}).to_toml()
    assert "# derived from the arm's inertia" in shown and "controller.gravity_compensation" in shown
    assert "controller.gains" not in shown.splitlines()[0]  # given, not derived
    nn = nnadapt.Scenario.from_dict({"plant": {"model": "urdf", "file": str(scaled_two_link(tmp_path, 10.0))}}).to_dict()["controller"]
    plant = nnadapt.load_plant(str(scaled_two_link(tmp_path, 10.0)))
    minv = np.linalg.inv(plant.mass_matrix(np.zeros(2))).diagonal()
    assert nn["theta_g0"] == pytest.approx(list(minv), rel=1e-12)  # ĝ_ii(0) = (M⁻¹)_ii at the initial pose
    assert nn["gains"] == [[400.0, 40.0], [400.0, 40.0]] and nn["g_min"] < minv.min() and nn["g_max"] > 3 * minv.max()
    # The paper's arm keeps the paper's numbers.
    paper = nnadapt.Scenario.from_dict({}).to_dict()["controller"]
    assert paper["gains"] == [[16.0, 8.0], [16.0, 8.0]] and paper["gamma_f"] == 0.01 and paper["theta_g0"] == 0.5


def test_a_dt_too_large_is_refused_naming_the_joint_and_the_proposal_runs():
    stiff = own("panda", "pd", sim__loop="sampled", sim__dt=1e-3, sim__control_period=1e-3,
                controller__gains=[[100.0, 20.0]] * 7)
    with pytest.raises(ConfigError, match=r"sim\.control_period: 0\.001 s is too large for this arm: .* joint 7 \(panda_joint7\)") as ei:
        stiff.check()
    proposal = float(re.search(r"use sim\.control_period = ([0-9.e+-]+) or less", str(ei.value)).group(1))
    ok = stiff.set(sim__dt=proposal, sim__control_period=proposal, sim__horizon=2.0)
    ok.check()
    assert np.isfinite(nnadapt.simulate(ok, trace=False).metrics["max_abs_u"]).all()
    # The continuous loop: dt itself; "auto" picks one that holds.
    cont = own("panda", "pd", sim__dt=1e-3, controller__gains=[[100.0, 20.0]] * 7)
    with pytest.raises(ConfigError, match=r"sim\.dt: 0\.001 s is too large for this arm: RK4 at this step makes joint \d \(panda_joint\d\) grow by"):
        cont.check()
    auto = nnadapt.simulate(cont.set(sim__dt="auto", sim__horizon=1.0), trace=True)
    assert auto.trace["t"][1] <= 5e-4 + 1e-15


def test_without_the_check_the_run_diverges_and_says_what_grew():
    sc = own("panda", "pd", sim__dt=2e-3, sim__horizon=1.0, sim__check_step=False, controller__gains=[[100.0, 20.0]] * 7,
             actuators__saturate=False)
    with pytest.raises(SimulationDiverged, match=r"the closed loop diverged") as ei:
        nnadapt.simulate(sc, trace=False)
    assert "positive definite" not in str(ei.value) and ei.value.time < 0.5


@pytest.mark.parametrize("loop", ["continuous", "sampled"])
def test_torques_are_clipped_at_the_limits_and_the_verdict_says_so(loop):
    limit = [5.0, 5.0, 3.0, 3.0, 1.0, 1.0, 0.5]
    sc = own("panda", "computed_torque", sim__horizon=4.0, actuators__torque_limit=limit, sim__loop=loop)
    # The reference needs more than these limits: refused up front, naming the joint, the time and the need.
    with pytest.raises(ConfigError, match=r"reference: tracking it takes [\d.]+ N·m at joint \d \(panda_joint\d\) at t = "
                                          r"[\d.]+ s .*past that joint's torque limit [\d.]+ N·m: no controller can track it"):
        nnadapt.simulate(sc, trace=False)
    sc = sc.set(actuators__check_reference=False)  # run it saturated
    res = nnadapt.simulate(sc)
    u = np.column_stack([res.trace[f"u{i}"] for i in range(1, 8)])
    assert np.all(np.abs(u) <= np.array(limit))  # every recorded sample
    sat = res.metrics["saturation_fraction"]
    assert sat.max() > 0.4 and re.search(r"saturated \d+ % of the time \(joint \d\)", res.metrics["verdict"]), res.metrics["verdict"]
    # The URDF's effort limits are the default, and `saturate = false` switches limits off.
    assert own("panda", "pd").to_dict()["actuators"]["torque_limit"] == [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    free = nnadapt.simulate(sc.set(actuators__saturate=False), trace=False).metrics
    assert free["saturation_fraction"].max() == 0.0 and free["max_abs_u"].max() > max(limit)


def test_verdicts_of_a_tracking_and_a_non_tracking_run():
    good = nnadapt.simulate(own("panda", "computed_torque", sim__horizon=6.0), trace=False).metrics
    assert good["verdict"] == "tracking" and good["tracking"]
    bad = nnadapt.simulate(nnadapt.load_scenario("3b"), trace=False).metrics  # the paper's own setting does not track
    assert not bad["tracking"]
    assert re.fullmatch(r"not tracking: joint 1 last-5-s RMS 0\.4\d+ rad > 0\.05", bad["verdict"]), bad["verdict"]


def test_chain_traces_are_decimated_to_500_hz():
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "tracking.toml").set(sim__horizon=1.0)
    res = nnadapt.simulate(sc)
    assert sc.to_dict()["sim"]["trace_every"] == 8 and res.trace.nrow == 501  # 4 kHz loop, 500 Hz trace
    assert np.allclose(np.diff(res.trace["t"]), 2e-3)
    every = nnadapt.simulate(sc.set(sim__trace_every=1))
    assert every.trace.nrow == 4001 and np.array_equal(every.trace["q3"][::8], res.trace["q3"])


def test_a_7_joint_run_draws_7_labelled_panels(monkeypatch):
    from nnadapt.report import plots

    monkeypatch.setattr(plots, "_png", lambda fig: fig)  # the figure itself, not its PNG
    res = nnadapt.simulate(nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "tracking.toml").set(sim__horizon=0.2))
    fig = plots.experiment_figure(res)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible() and ax.get_title()]
    assert titles == [f"joint {i}: panda_joint{i}" for i in range(1, 8)]
    cmp = plots.comparison_figure([("nn_adaptive", res)], "panda")
    assert [ax.get_title(loc="left") for ax in cmp.axes if ax.get_title(loc="left")] == [f"joint {i}: panda_joint{i}" for i in range(1, 8)]
    assert cmp.get_size_inches()[0] <= 12  # one row per joint: as wide for 7 joints as for 2


def test_the_torque_a_refused_reference_needs_is_its_inverse_dynamics():
    # The message's torque and time, against the model's inverse dynamics of the sines at that time
    # (computed here from the reference's formula), and the first sample past the limit.
    limit = [30.0, 10.0, 30.0, 30.0, 12.0, 12.0, 12.0]  # the shoulder (joint 2) needs ≈ 11.4 N·m
    sc = own("panda", "computed_torque", sim__horizon=4.0, actuators__torque_limit=limit)
    with pytest.raises(ConfigError) as ei:
        nnadapt.simulate(sc, trace=False)
    m = re.search(r"takes ([\d.]+) N·m at joint (\d) .* at t = ([\d.]+) s", str(ei.value))
    need, j, t = float(m.group(1)), int(m.group(2)) - 1, float(m.group(3))
    r = sc.to_dict()["reference"]
    off, a, w = np.array(r["offset"]), np.array(r["amplitude"])[:, 0], np.array(r["frequency"])[:, 0]
    ph = np.array(r.get("phase", [[0.0]] * 7))[:, 0]
    plant = plant_of(sc)
    tau = lambda t: plant.inverse_dynamics(off + a * np.sin(w * t + ph), a * w * np.cos(w * t + ph), -a * w * w * np.sin(w * t + ph))  # noqa: E731
    assert j == 1 and abs(abs(tau(t)[j]) - need) < 1e-3 * need and need > limit[j]
    assert all(np.all(np.abs(tau(s)) <= limit) for s in np.arange(0.0, t - 1e-9, 0.01))  # nothing earlier
