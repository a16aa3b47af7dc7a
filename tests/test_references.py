"""References beyond sines (issue 20, docs/method.md §9.2-9.3): CSV files, waypoints planned by
Ruckig, sequences, cartesian paths through inverse kinematics; task-space metrics; and their
errors. Each reference's q̇_r and q̈_r are checked against central differences of its own q_r."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import nnadapt
from nnadapt import _core

ROOT = Path(__file__).resolve().parents[1]
CLI = str(Path(sys.executable).with_name("nnadapt"))
PANDA_HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


def reference(sc: nnadapt.Scenario):
    """t -> (q_r, q̇_r, q̈_r) of a scenario, as the loop evaluates it."""
    ext = _core.External.from_scenario(sc._inner)
    return lambda t: tuple(np.array(v) for v in ext.reference(t))


def assert_consistent(ref, times, h=1e-5, tol=(1e-6, 1e-4)):
    """q̇_r and q̈_r are the derivatives of q_r (central differences at each time)."""
    for t in times:
        q, qd, qdd = ref(t)
        (qa, qda, _), (qb, qdb, _) = ref(t + h), ref(t - h)
        scale = 1.0 + np.abs(qd).max()
        assert np.allclose((qa - qb) / (2 * h), qd, rtol=0, atol=tol[0] * scale), t
        assert np.allclose((qda - qdb) / (2 * h), qdd, rtol=0, atol=tol[1] * (1.0 + np.abs(qdd).max())), t


def write_sines_csv(path: Path, sc_file: Path, horizon: float, step=1e-3) -> None:
    r = tomllib.loads(sc_file.read_text())["reference"]
    t = np.arange(0.0, horizon + step / 2, step)
    cols = [t]
    n = len(r["amplitude"])
    phase = r.get("phase", [[0.0] * len(a) for a in r["amplitude"]])
    for off, a, w, ph in zip(r.get("offset", [0.0] * n), r["amplitude"], r["frequency"], phase):
        cols.append(off + sum(ai * np.sin(wi * t + pi) for ai, wi, pi in zip(a, w, ph)))
    header = "t," + ",".join(f"q{i + 1}" for i in range(len(cols) - 1))
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="", fmt="%.17g")


def test_csv_of_sines_tracks_like_the_sines(tmp_path):
    """The paper's 3a sines sampled at 1 ms, read back through the C² cubic spline: the same run to
    1e-4 rad in every error metric."""
    src = ROOT / "scenarios" / "paper" / "3a.toml"
    sines = nnadapt.load_scenario(src)
    horizon = float(sines.to_dict()["sim"]["horizon"])
    write_sines_csv(tmp_path / "3a.csv", src, horizon)
    (tmp_path / "3a_csv.toml").write_text(src.read_text().split("[reference]")[0]
                                          + '[reference]\nkind = "csv"\nfile = "3a.csv"\n'
                                          + "\n[" + src.read_text().split("[reference]")[1].split("\n[", 1)[1])
    csv = nnadapt.load_scenario(tmp_path / "3a_csv.toml")
    assert csv.to_dict()["reference"]["kind"] == "csv"
    a, b = nnadapt.simulate(sines, trace=False).metrics, nnadapt.simulate(csv, trace=False).metrics
    for key in ("rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5"):
        assert np.abs(np.asarray(a[key]) - np.asarray(b[key])).max() <= 1e-4, key
    ref = reference(csv)
    assert_consistent(ref, np.linspace(0.3, horizon - 0.3, 17))


def test_csv_quintic_with_derivative_columns_is_exact_at_the_rows(tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    q, qd, qdd = np.sin(3 * t), 3 * np.cos(3 * t), -9 * np.sin(3 * t)
    f = tmp_path / "r.csv"
    np.savetxt(f, np.column_stack([t, q, 0.5 * q, qd, 0.5 * qd, qdd, 0.5 * qdd]), delimiter=",",
               header="t,q1,q2,qd1,qd2,qdd1,qdd2", comments="# recorded\n", fmt="%.17g")
    sc = nnadapt.Scenario.from_dict({"reference": {"kind": "csv", "file": str(f), "interpolation": "quintic"},
                                     "sim": {"horizon": 2.0}})
    ref = reference(sc)
    for k in (3, 17, 29):
        rq, rqd, rqdd = ref(t[k])
        assert np.allclose(rq, [q[k], 0.5 * q[k]], atol=1e-12) and np.allclose(rqd, [qd[k], 0.5 * qd[k]], atol=1e-9)
        assert np.allclose(rqdd, [qdd[k], 0.5 * qdd[k]], atol=1e-7)
    assert_consistent(ref, np.linspace(0.1, 1.9, 13))
    # Before the first and after the last row: the end values, at rest.
    end = ref(5.0)
    assert np.allclose(end[0], [q[-1], 0.5 * q[-1]], atol=1e-12) and not end[1].any() and not end[2].any()


@pytest.mark.parametrize("rows,expected", [
    ("t,q1,q2\n0,0,0\n0.1,1,1\n0.1,2,2\n", "row 4, column 't': the times must increase"),
    ("t,q1,q2\n0,0,0\n0.1,nan,1\n", "row 3, column 'q1': expected a finite number, got 'nan'"),
    ("t,q1,q3\n0,0,0\n", "no column for joint 2"),
    ("t,q1,q2,extra\n0,0,0,0\n", "column 'extra' is not t"),
    ("t,q1,q2\n0,0,0\n0.1,1\n", "row 3"),
    ("# logged by the robot\n#\nt,q1,q2\n0,0,0\n\n0.1,1,inf\n", "row 6, column 'q2'"),  # rows are the file's lines
])
def test_bad_csv_exits_2_naming_file_row_and_column(tmp_path, rows, expected):
    (tmp_path / "bad.csv").write_text(rows)
    sc = tmp_path / "sc.toml"
    sc.write_text('[reference]\nkind = "csv"\nfile = "bad.csv"\n[sim]\nhorizon = 1.0\n')
    r = subprocess.run([CLI, "check", str(sc)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "reference.file" in r.stderr and "bad.csv" in r.stderr and expected in r.stderr, r.stderr


def test_waypoints_stay_within_their_limits_and_reach_every_point():
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "waypoints.toml")
    d = sc.to_dict()["reference"]
    points, vmax, amax = np.array(d["points"]), np.array(d["max_velocity"]), np.array(d["max_acceleration"])
    ref = reference(sc)
    ts = np.arange(0.0, 6.0, 1e-3)
    q, qd, qdd = (np.array(x) for x in zip(*(ref(t) for t in ts)))
    assert (np.abs(qd) <= vmax * (1 + 1e-9)).all(), np.abs(qd).max(axis=0) / vmax
    assert (np.abs(qdd) <= amax * (1 + 1e-9)).all(), np.abs(qdd).max(axis=0) / amax
    for p in points:
        assert np.abs(q - p).max(axis=1).min() <= 1e-9, p
    # Some joint reaches its speed limit on some leg (time-optimal), and the plan is consistent.
    assert (np.abs(qd).max(axis=0) >= 0.99 * vmax).any()
    assert_consistent(ref, np.linspace(0.2, 5.8, 23), tol=(1e-5, 5e-2))
    # The run tracks them and reports the hand's error.
    res = nnadapt.simulate(sc, trace=True)
    assert res.metrics["ee_frame"] == "panda_hand" and res.metrics["ee_max_position_error"] < 0.05
    assert {"ee_x", "ee_ref_z"} <= set(res.trace.columns)


def test_waypoints_with_times_pass_through_them():
    sc = nnadapt.Scenario.from_dict({"reference": {"kind": "waypoints", "points": [[0, 0], [1, -1], [0.5, 0.2]], "times": [0, 1, 2.5]},
                                     "sim": {"horizon": 3.0}})
    ref = reference(sc)
    for t, p in zip([0, 1, 2.5], [[0, 0], [1, -1], [0.5, 0.2]]):
        assert np.allclose(ref(t)[0], p, atol=1e-12)
    assert_consistent(ref, [0.3, 0.9, 1.7, 2.2])


def test_waypoints_with_times_refuse_the_planning_keys_and_start_and_end_at_rest():
    ref = {"kind": "waypoints", "points": [[0, 0], [1, -1]], "times": [0, 1]}
    with pytest.raises(nnadapt.ConfigError, match=r"reference\.max_velocity: is not used with times"):
        nnadapt.Scenario.from_dict({"reference": {**ref, "max_velocity": 1.0}}).check()
    r = reference(nnadapt.Scenario.from_dict({"reference": ref, "sim": {"horizon": 2.0}}))
    assert np.abs(r(1e-9)[1]).max() < 1e-6 and np.abs(r(1.0 - 1e-9)[1]).max() < 1e-6


def test_cartesian_line_and_waypoints_paths_are_consistent_and_bad_values_exit_2(tmp_path):
    base = (ROOT / "scenarios" / "panda" / "circle.toml").read_text().split("[reference]")
    rest = "\n[controller]" + base[1].split("[controller]", 1)[1]
    for path in ('path = "line"\nend = [0.3, 0.1, 0.5]\nduration = 2.0\n',
                 'path = "waypoints"\npoints = [[0.3, 0.05, 0.55], [0.25, -0.05, 0.6]]\ntimes = [1.0, 2.5]\n'):
        f = tmp_path / "p.toml"
        f.write_text(base[0] + '[reference]\nkind = "cartesian"\nframe = "panda_hand"\n' + path + rest)
        sc = nnadapt.load_scenario(f).set(**{"sim.horizon": 3.0})
        ref = reference(sc)
        assert_consistent(ref, np.linspace(0.05, 2.95, 12), tol=(1e-5, 1e-3))
        assert np.abs(ref(0.0)[2]).max() < 50.0  # no spike where the path starts from rest
    f.write_text(base[0] + '[reference]\nkind = "cartesian"\nframe = "panda_hand"\npath = "circle"\nradius = 0.05\nperiod = 4.0\ncenter = [nan, 0.0, 0.5]\n' + rest)
    r = subprocess.run([CLI, "check", str(f)], capture_output=True, text=True)
    assert r.returncode == 2 and "reference.center: expected finite coordinates" in r.stderr, r.stderr


def test_operational_space_refuses_a_frame_fixed_to_the_base():
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "circle.toml").with_controller("operational_space", frame="panda_link0")
    with pytest.raises(nnadapt.ConfigError, match=r"controller\.frame: 'panda_link0' is fixed to the base"):
        sc.check()


def test_sequence_of_a_constant_then_sines_is_continuous():
    sc = nnadapt.Scenario.from_dict({"reference": {"kind": "sequence", "blend": 0.4, "segments": [
        {"kind": "constant", "duration": 2.0, "value": [0.2, -0.1]},
        {"kind": "sines", "duration": 3.0, "offset": [0.0, 0.5], "amplitude": [[0.3], [0.2]], "frequency": [[2.0], [1.0]]},
        {"kind": "constant"}]}, "sim": {"horizon": 8.0}})
    ref = reference(sc)
    for t in (2.0, 2.4, 5.0, 5.4):
        a, b = ref(t - 1e-9), ref(t + 1e-9)
        for x, y in zip(a, b):
            assert np.allclose(x, y, atol=1e-6), t
    assert np.allclose(ref(1.0)[0], [0.2, -0.1])
    assert np.allclose(ref(3.0)[0], [0.3 * np.sin(2.0), 0.5 + 0.2 * np.sin(1.0)], atol=1e-12)
    # The last constant holds where the sines ended.
    assert np.allclose(ref(7.0)[0], [0.3 * np.sin(6.0), 0.5 + 0.2 * np.sin(3.0)], atol=1e-12)
    assert_consistent(ref, [0.5, 2.1, 2.3, 3.5, 5.2, 6.0])


def test_cartesian_circle_is_followed_by_the_joint_reference():
    """The IK'd joint reference puts the hand on the circle to 1e-6 m with the orientation held,
    and q̇_r, q̈_r are its derivatives."""
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "circle.toml").set(**{"sim.horizon": 6.0})
    plant = nnadapt.load_plant("panda")
    ref = reference(sc)
    x0 = plant.frame_pose(PANDA_HOME, "panda_hand")
    r, period, ramp = 0.05, 4.0, 0.5
    c = x0[:3, 3] - [r, 0.0, 0.0]
    worst_p = worst_o = 0.0
    for t in np.linspace(0.0, 6.0, 121):
        x = t / ramp
        s = ramp * x**4 * (2.5 - 3 * x + x * x) if t < ramp else t - ramp / 2
        th = 2 * np.pi / period * s
        want = c + r * np.array([np.cos(th), np.sin(th), 0.0])
        pose = plant.frame_pose(ref(t)[0], "panda_hand")
        worst_p = max(worst_p, np.linalg.norm(pose[:3, 3] - want))
        worst_o = max(worst_o, np.linalg.norm(pose[:3, :3] - x0[:3, :3]))
    assert worst_p <= 1e-6 and worst_o <= 1e-5, (worst_p, worst_o)
    assert_consistent(ref, np.linspace(0.1, 5.9, 15), tol=(1e-5, 1e-3))


def test_unreachable_cartesian_path_exits_2_naming_the_time(tmp_path):
    sc = tmp_path / "far.toml"
    sc.write_text((ROOT / "scenarios" / "panda" / "circle.toml").read_text().replace("radius = 0.05", "radius = 2.0"))
    r = subprocess.run([CLI, "check", str(sc)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "reference.path" in r.stderr and "unreachable: at t = " in r.stderr and "m from the path" in r.stderr, r.stderr


def test_operational_space_gives_the_task_space_closed_form():
    """With the exact model and λ = 0, at random states: ë_x + K_d ė_x + K_p e_x = 0 for the hand
    (linear rows in p, angular rows in ω), to 1e-6."""
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "circle.toml").with_controller(
        "operational_space", damping=0.0, gains=[100.0, 20.0])
    ctl = nnadapt.Controller.from_scenario(sc)
    plant = nnadapt.load_plant("panda")
    ref = reference(sc)
    rng = np.random.default_rng(2)
    kp, kd = 100.0, 20.0
    for _ in range(10):
        t = rng.uniform(0, 4)
        qr, qdr, qddr = ref(t)
        q, qd = qr + rng.uniform(-0.05, 0.05, 7), qdr + rng.uniform(-0.2, 0.2, 7)
        u = ctl.step(t, q, qd, qr, qdr, qddr, 1e-3)
        qdd = plant.forward_dynamics(q, qd, u)
        jr, j = plant.frame_jacobian(qr, "panda_hand"), plant.frame_jacobian(q, "panda_hand")
        xdd_r = jr @ qddr + plant.frame_acceleration_bias(qr, qdr, "panda_hand")
        xdd = j @ qdd + plant.frame_acceleration_bias(q, qd, "panda_hand")
        pr, p = plant.frame_pose(qr, "panda_hand"), plant.frame_pose(q, "panda_hand")
        rot = pr[:3, :3] @ p[:3, :3].T
        angle = np.arccos(np.clip((np.trace(rot) - 1) / 2, -1, 1))
        axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]) / (2 * np.sin(angle))
        e = np.concatenate([pr[:3, 3] - p[:3, 3], axis * angle])
        residual = (xdd_r - xdd) + kd * (jr @ qdr - j @ qd) + kp * e
        assert np.abs(residual).max() <= 1e-6 * max(1.0, np.abs(xdd).max()), residual


def test_operational_space_runs_in_compare_and_tracks_the_circle(tmp_path):
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "circle.toml").with_controller("operational_space").set(**{"sim.horizon": 8.0})
    m = nnadapt.simulate(sc, trace=False).metrics
    assert m["ee_frame"] == "panda_hand"
    assert m["ee_rms_position_error_last5"] < 1e-3 and m["ee_rms_orientation_error_last5"] < 1e-2, m


def test_compare_writes_the_end_effector_figure_and_columns(tmp_path):
    out = tmp_path / "cmp"
    r = subprocess.run([CLI, "compare", str(ROOT / "scenarios" / "panda" / "circle.toml"), "--set", "sim.horizon=1.5",
                        "--controllers", "nn_adaptive,operational_space", "--no-trace", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    png = out / "panda_circle" / "task_space.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "comparison.csv").read_text().splitlines()[0].split(",")
    assert {"ee_rms_position_error", "ee_max_position_error_last5", "ee_rms_orientation_error"} <= set(header)
    html = (out / "comparison.html").read_text()
    assert "EE RMS pos [mm]" in html and "the end effector (panda_hand)" in html
