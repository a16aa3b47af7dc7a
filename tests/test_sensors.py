"""[sensors] and [actuators] in the sampled loop, seen from outside: an open-loop Python controller shows
the actuator delay shifting u by exactly d periods, a recording one shows what the sensors gave it
(against their definitions applied to the true trace); the keys work in compare, study (per-run_id seeds)
and tune and on the MuJoCo engine; bad input is exit 2 naming the file and key."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

import nnadapt
from nnadapt import ConfigError

from test_cli import nnadapt_cmd

ROOT = Path(__file__).resolve().parents[1]

MODULE = textwrap.dedent('''
    import numpy as np

    class OpenLoop:
        """u_i(t) = amplitude · sin(3 t + i): independent of the state, so the applied torque shows the actuators alone."""
        def __init__(self, nq=2, amplitude=5.0):
            self.nq, self.state_len, self.amplitude = nq, 0, amplitude
        def initial_state(self):
            return np.zeros(0)
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            return self.amplitude * np.sin(3.0 * t + np.arange(self.nq)), np.zeros(0)

    class Recorder:
        """A PD that keeps every (q, q̇) it is given."""
        def __init__(self, nq=2):
            self.nq, self.state_len, self.seen = nq, 0, []
        def initial_state(self):
            return np.zeros(0)
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            self.seen.append((q.copy(), qd.copy()))
            return 30.0 * (q_ref - q) + 10.0 * (qd_ref - qd), np.zeros(0)
''')


@pytest.fixture(scope="module")
def mine(importable):
    return importable("sensor_controllers", MODULE)


def sampled(**kw):
    return nnadapt.load_scenario("3c").set(sim__loop="sampled", sim__control_period=0.002, sim__horizon=3.0,
                                           events=[], **kw)


def u_of(res) -> np.ndarray:
    return np.column_stack([res.trace["u1"], res.trace["u2"]])


@pytest.mark.parametrize("d", [1, 3, 10])
def test_actuator_delay_shifts_u_by_exactly_d_periods(mine, d):
    ideal = u_of(nnadapt.simulate(sampled(), controller=mine.OpenLoop()))
    late = u_of(nnadapt.simulate(sampled(actuators__delay=d), controller=mine.OpenLoop()))
    assert np.all(late[:d] == 0.0)
    assert np.array_equal(late[d:], ideal[:-d])


def test_bandwidth_and_limit_follow_their_definitions_in_the_loop(mine):
    T, fb, lim = 0.002, 20.0, 4.0
    cmd = u_of(nnadapt.simulate(sampled(), controller=mine.OpenLoop()))
    got = u_of(nnadapt.simulate(sampled(actuators__bandwidth=fb, actuators__torque_limit=lim, actuators__check_reference=False), controller=mine.OpenLoop()))
    b = math.exp(-2 * math.pi * fb * T)
    y, want = np.zeros(2), []
    for x in cmd:  # y[k] = b y[k-1] + (1 - b) x[k], y[-1] = 0, then clipped
        y = b * y + (1 - b) * x
        want.append(np.clip(y, -lim, lim))
    assert np.array_equal(got, np.array(want))
    assert np.abs(got).max() == lim  # the limit is reached, and never exceeded


def test_the_controller_sees_what_the_sensors_define(mine):
    bits, fc, d, T = 10, 50.0, 2, 0.002
    sc = sampled(sensors={"encoder_bits": bits, "velocity": "filtered", "velocity_cutoff": fc, "delay": d})
    rec = mine.Recorder()
    res = nnadapt.simulate(sc, controller=rec)
    q = np.column_stack([res.trace["q1"], res.trace["q2"]])  # the plant's true q, every sample
    delta = 2 * math.pi / 2**bits
    qm = delta * np.round(q / delta)
    v = np.vstack([np.zeros(2), np.diff(qm, axis=0) / T])  # q_m[-1] = q_m[0]
    a = math.exp(-2 * math.pi * fc * T)
    y = v.copy()
    for k in range(1, len(v)):
        y[k] = a * y[k - 1] + (1 - a) * v[k]
    idx = np.maximum(np.arange(len(q)) - d, 0)
    seen_q = np.array([s[0] for s in rec.seen])
    seen_qd = np.array([s[1] for s in rec.seen])
    assert len(seen_q) == len(q)
    assert np.array_equal(seen_q, qm[idx])
    assert np.allclose(seen_qd, y[idx], rtol=0, atol=1e-9)  # the same recurrence, summed in another order
    assert not np.array_equal(seen_q, q)


def test_position_noise_has_its_standard_deviation(mine):
    rec = mine.Recorder()
    res = nnadapt.simulate(sampled(sensors={"position_noise": 1e-3}), controller=rec)
    q = np.column_stack([res.trace["q1"], res.trace["q2"]])
    n = np.array([s[0] for s in rec.seen]) - q
    assert abs(n.std() / 1e-3 - 1) < 0.05 and abs(n.mean()) < 4e-3 / math.sqrt(n.size)


def test_continuous_loop_refuses_sensors_naming_file_and_key(tmp_path):
    p = tmp_path / "cont.toml"
    p.write_text((ROOT / "scenarios/paper/3b.toml").read_text() + "\n[sensors]\nencoder_bits = 16\n")
    r = nnadapt_cmd("check", p)
    assert r.returncode == 2
    assert str(p) in r.stderr and "sensors.encoder_bits" in r.stderr and 'sim.loop = "sampled"' in r.stderr
    r = nnadapt_cmd("check", ROOT / "scenarios/paper/3b.toml", "--set", "actuators.torque_noise=0.1")
    assert r.returncode == 2 and "actuators.torque_noise" in r.stderr
    r = nnadapt_cmd("check", ROOT / "scenarios/paper/3b.toml", "--set", "sim.loop=\"sampled\"", "--set", "sensors.velocity=\"derivative\"")
    assert r.returncode == 2 and "sensors.velocity" in r.stderr


def test_run_writes_a_realistic_scenarios_trace(tmp_path):
    r = nnadapt_cmd("run", ROOT / "scenarios/realistic/3c.toml", "--out", tmp_path, "--set", "sim.horizon=1.0")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "3c" / "metrics.json").exists()


def test_shipped_realistic_scenarios_run_with_every_model():
    for name in ("3b", "3c"):
        sc = nnadapt.load_scenario(ROOT / "scenarios/realistic" / f"{name}.toml")
        d = sc.to_dict()
        assert d["sim"]["loop"] == "sampled" and d["sim"]["control_period"] == 0.001
        assert d["sensors"]["encoder_bits"] == 16 and d["sensors"]["velocity"] == "filtered"
        assert d["sensors"]["velocity_cutoff"] == 100.0 and d["actuators"]["torque_limit"] == 100.0
        assert d["actuators"]["delay"] == 1 and d["sensors"]["delay"] == 0
        res = nnadapt.simulate(sc.set(sim__horizon=2.0), trace=False)
        assert res.metrics["max_abs_u"].max() <= 100.0


NOISY = ["sim.loop=\"sampled\"", "sim.control_period=0.002", "sim.horizon=2.0", "events.0.t=1.0",
         "sim.metrics_window=0.5", "sensors.position_noise=0.002", "actuators.torque_noise=0.5", "actuators.delay=0"]


def test_study_runs_get_their_own_reproducible_noise_seeds(tmp_path):
    from nnadapt.studies.study import run_chunk, schema
    from nnadapt.studies.spec import load_study

    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(f'''
        [study]
        scenarios = ["{ROOT / 'scenarios/paper/3c.toml'}"]
        set = {NOISY!r}
        runs = 4
        seed = 3
        [[vary]]
        key = "metrics.threshold"
        dist = "uniform"
        low = 0.05
        high = 0.06
    '''))
    spec = load_study(p)
    seeds = [next(o for o in spec.run(r)[2] if o.startswith("seed=")) for r in range(4)]
    assert len(set(seeds)) == 4 and seeds == [next(o for o in spec.run(r)[2] if o.startswith("seed=")) for r in range(4)]
    # Every key can be varied where the base sets it.
    q = tmp_path / "g.toml"
    q.write_text(p.read_text().replace("runs = 4\n", "").replace('key = "metrics.threshold"\ndist = "uniform"\nlow = 0.05\nhigh = 0.06',
                                                             'key = "actuators.delay"\ngrid = [0, 2]'))
    grid = load_study(q)
    assert grid.runs == 2 and [grid.scenario(r)[0].to_dict()["actuators"]["delay"] for r in (0, 1)] == [0, 2]
    _, metrics = schema(spec)
    a = run_chunk((spec, metrics, tmp_path), (0, 3))
    b = run_chunk((spec, metrics, tmp_path), (2, 3))  # another chunking: the same rows
    assert a["status"] == ["ok"] * 4
    rms = a["rms_e_1"]
    assert len(set(rms)) == 4, "each run_id its own noise"
    assert b["rms_e_1"] == rms[2:]


def test_compare_and_tune_run_with_sensors(tmp_path):
    from nnadapt import compare

    sc = nnadapt.load_scenario("3c", overrides=NOISY)
    runs = compare.plan([sc], ["pd", "nn_adaptive", "slotine_li"])
    assert compare.run_comparison(runs, tmp_path / "cmp", threads=1, traces=False) == 0
    assert all(r.ok for r in runs)
    p = tmp_path / "t.toml"
    p.write_text(textwrap.dedent(f'''
        [tune]
        scenarios = ["{ROOT / 'scenarios/paper/3c.toml'}"]
        set = {NOISY!r}
        trials = 3
        seed = 1
        [[param]]
        name = "gamma_f"
        key = "controller.gamma_f"
        low = 0.001
        high = 1.0
        log = true
        [[objective]]
        metric = "rms_e_last5"
    '''))
    r = nnadapt_cmd("tune", p, "--out", tmp_path / "tune", "--workers", "1")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "tune" / "summary.json").read_text())
    assert summary["trials"] == 3 and summary["chosen"] is not None
    # The chosen trial's objective is that of its setting run with the sensors' noise (the base's seed).
    gamma_f = summary["chosen"]["values"]["gamma_f"]
    noisy = nnadapt.simulate(sc.set(controller__gamma_f=gamma_f), trace=False).metrics["rms_e_last5"].max()
    ideal = nnadapt.simulate(sc.set(controller__gamma_f=gamma_f, sensors={}, actuators__torque_noise=0.0), trace=False)
    (objective,) = [v for k, v in summary["chosen"]["measures"].items()]
    assert objective == pytest.approx(noisy, rel=1e-12) and objective != ideal.metrics["rms_e_last5"].max()


def test_the_mujoco_engine_applies_the_same_models():
    pytest.importorskip("mujoco")
    sc = nnadapt.load_scenario("3c", overrides=NOISY + ["sim.engine=\"mujoco\"", "sensors.encoder_bits=14",
                                                      "sensors.velocity=\"difference\"", "actuators.delay=1",
                                                      "actuators.torque_limit=30.0", "actuators.check_reference=false", "sensors.delay=1"])
    res = nnadapt.simulate(sc)  # the same Rust models measure MuJoCo's state and shape its torque
    assert np.abs(u_of(res)).max() <= 30.0
    with pytest.raises(ConfigError, match="sensors.delay"):
        nnadapt.simulate(sc.set(sensors__delay=10**7))


def test_noisy_runs_are_bit_identical_across_repeats_and_thread_counts():
    scs = [nnadapt.load_scenario("3c", overrides=NOISY + [f"seed={s}"]) for s in (1, 2, 3, 1)]
    one = nnadapt.simulate_many(scs, trace=True, threads=1)
    two = nnadapt.simulate_many(scs, trace=True, threads=2)
    for a, b in zip(one, two):
        assert np.array_equal(u_of(a), u_of(b))
    assert np.array_equal(u_of(one[0]), u_of(one[3])) and not np.array_equal(u_of(one[0]), u_of(one[1]))
