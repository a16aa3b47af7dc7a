"""Frame kinematics (docs/method.md §9.1): poses, Jacobians and J̇q̇ against Pinocchio
(framesForwardKinematics, computeFrameJacobian, getFrameClassicalAcceleration) on the URDFs the
dynamics oracle uses, and against central differences of our own poses and Jacobians."""

from __future__ import annotations

import numpy as np
import pytest

import nnadapt
from test_arms import MODELS, _example_robot_data_urdfs, _pin_q, needs_pin, pin


def _pin_frames(m, ours):
    """Our frames that Pinocchio has as body frames, with Pinocchio's frame id."""
    out = []
    for name in ours.frame_names:
        if m.existFrame(name, pin.FrameType.BODY):
            out.append((name, m.getFrameId(name, pin.FrameType.BODY)))
    return out


def _compare_with_pinocchio(m, ours, perm, rng, states=20, frames=None):
    d = m.createData()
    worst = {"pose": 0.0, "J world": 0.0, "J local": 0.0, "Jdqd world": 0.0, "Jdqd local": 0.0}
    pairs = _pin_frames(m, ours)
    if frames is not None:
        pairs = pairs[:frames] + pairs[-2:]
    assert pairs
    for _ in range(states):
        q, qd = rng.uniform(-np.pi, np.pi, ours.nq), rng.uniform(-3, 3, ours.nq)
        theirs_q, theirs_v = np.empty(ours.nq), np.empty(ours.nq)
        theirs_q[perm], theirs_v[perm] = q, qd
        pq = _pin_q(m, theirs_q)
        pin.forwardKinematics(m, d, pq, theirs_v, np.zeros(m.nv))
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, pq)
        for name, fid in pairs:
            checks = {
                "pose": (ours.frame_pose(q, name), d.oMf[fid].homogeneous),
                "J world": (ours.frame_jacobian(q, name), pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:, perm]),
                "J local": (ours.frame_jacobian(q, name, "local"), pin.getFrameJacobian(m, d, fid, pin.LOCAL)[:, perm]),
                "Jdqd world": (ours.frame_acceleration_bias(q, qd, name),
                               pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector),
                "Jdqd local": (ours.frame_acceleration_bias(q, qd, name, "local"),
                               pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL).vector),
            }
            for k, (a, b) in checks.items():
                worst[k] = max(worst[k], float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))))
    return worst


@pytest.mark.oracle
@needs_pin
@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_frames_agree_with_pinocchio(name):
    """Every link frame of the bundled arms at 20 random states: pose, both Jacobians, both J̇q̇, ≤ 1e-9."""
    ours = nnadapt.load_plant(name)
    m = pin.buildModelFromUrdf(str(MODELS / f"{name}.urdf"))
    worst = _compare_with_pinocchio(m, ours, np.arange(ours.nq), np.random.default_rng(3))
    assert all(v <= 1e-9 for v in worst.values()), worst


@pytest.mark.oracle
@needs_pin
def test_frames_agree_with_pinocchio_on_example_robot_data():
    """The fixed-base arms of example-robot-data that load (joints matched by name): the first few
    and the last two frames of each (the end effectors), 3 states each, ≤ 1e-9."""
    files = _example_robot_data_urdfs()
    if not files:
        pytest.skip("example-robot-data is not installed")
    checked = 0
    for f in files:
        try:
            m = pin.buildModelFromUrdf(str(f))
            ours = nnadapt.load_plant(f)
        except Exception:  # noqa: BLE001 - either side refuses it (test_arms says which may)
            continue
        names = [m.names[i] for i in range(1, m.njoints)]
        if m.nv != ours.nq or sorted(names) != sorted(ours.joint_names):
            continue
        perm = np.array([names.index(n) for n in ours.joint_names])
        worst = _compare_with_pinocchio(m, ours, perm, np.random.default_rng(5), states=3, frames=4)
        assert all(v <= 1e-9 for v in worst.values()), (f, worst)
        checked += 1
    assert checked >= 40, checked


def _central(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("name", ["two_link", "panda", "ur5"])
def test_jacobian_and_bias_are_derivatives_of_the_pose(name):
    """Along q(s) = q + s q̇: d p/ds = J_lin q̇ (central differences of the pose), the angular rows
    give dR/ds Rᵀ = [J_ang q̇]×, and J̇q̇ = d(J q̇)/ds (central differences of the Jacobian)."""
    p = nnadapt.load_plant(name)
    rng = np.random.default_rng(11)
    frame = p.frame_names[-1]
    for _ in range(10):
        q, qd = rng.uniform(-2, 2, p.nq), rng.uniform(-2, 2, p.nq)
        pose = lambda s: p.frame_pose(q + s * qd, frame)  # noqa: E731
        j = p.frame_jacobian(q, frame)
        dt = _central(pose, 0.0)
        assert np.allclose(dt[:3, 3], j[:3] @ qd, rtol=0, atol=1e-7)
        w = dt[:3, :3] @ pose(0.0)[:3, :3].T
        assert np.allclose([w[2, 1], w[0, 2], w[1, 0]], j[3:] @ qd, rtol=0, atol=1e-7)
        jdot_qd = _central(lambda s: p.frame_jacobian(q + s * qd, frame) @ qd, 0.0)
        assert np.allclose(p.frame_acceleration_bias(q, qd, frame), jdot_qd, rtol=0, atol=1e-6)


def test_two_link_frames_are_the_papers_arm():
    """The two-link arm's tip is l1 (sin q1, 0, cos q1) + l2 (sin q2, 0, cos q2): absolute angles
    from the upward vertical; its potential energy is m g z of the point masses."""
    p = nnadapt.load_plant("two_link")
    assert p.frame_names == ["base", "link1", "link2"]
    q = np.array([0.3, -1.1])
    tip = p.frame_pose(q, "link2")
    assert np.allclose(tip[:3, 3], [np.sin(0.3) + np.sin(-1.1), 0.0, np.cos(0.3) + np.cos(-1.1)], atol=1e-15)
    elbow_z, tip_z = p.frame_pose(q, "link1")[2, 3], tip[2, 3]
    assert np.isclose(p.energy(q, np.zeros(2)), 9.81 * (1.0 * elbow_z + 1.0 * tip_z), rtol=1e-14)
    with pytest.raises(ValueError, match="no frame is named 'hand'.*link2"):
        p.frame_pose(q, "hand")
