"""Chain dynamics on a Panda, in one run (docs/performance.md, "Any serial arm"):

    .venv/bin/python benches/arms.py       # about 1 minute

nnadapt's RNEA, CRBA and ABA per call (Rust, crates/nnadapt-sim/examples/chain_timing.rs)
against Pinocchio's (`pin`) and MuJoCo's `mj_step` called from Python — their figures
include Python's call overhead (about 0.1-1 µs), ours do not; ABA on serial chains of
2 … 32 bodies; one closed-loop control period of the Panda scenario per controller; the
MuJoCo engine against the native one on the Panda scenarios (whole runs, side by side).
Nothing is asserted: speed lives in benchmarks."""

from __future__ import annotations

import platform
import subprocess
import sys
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def per_call_us(f, n: int = 20000) -> float:
    f()
    return min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6


def main() -> int:
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()}, Python {platform.python_version()}")
    out = subprocess.run(["cargo", "run", "--release", "-q", "-p", "nnadapt-sim", "--example", "chain_timing"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    ours = {}
    for line in out.splitlines():
        parts = line.split()
        if parts[0] in ("panda_rnea_ns", "panda_crba_ns", "panda_aba_ns"):
            ours[parts[0][6:-3]] = float(parts[1]) / 1000
    import pinocchio as pin
    import mujoco

    model = pin.buildModelFromUrdf(str(ROOT / "crates/nnadapt-sim/models/panda.urdf"))
    data = model.createData()
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1, 1, 7) for _ in range(3))
    theirs = {
        "rnea": per_call_us(lambda: pin.rnea(model, data, q, v, a)),
        "crba": per_call_us(lambda: pin.crba(model, data, q)),
        "aba": per_call_us(lambda: pin.aba(model, data, q, v, a)),
    }
    # Frame kinematics of the hand: Pinocchio's from Python, ours from Python (both with call overhead).
    import nnadapt

    hand = model.getFrameId("panda_hand", pin.FrameType.BODY)
    qd = rng.uniform(-1, 1, 7)

    def pin_jacobian():
        pin.computeFrameJacobian(model, data, q, hand, pin.LOCAL_WORLD_ALIGNED)

    def pin_bias():
        pin.forwardKinematics(model, data, q, qd, 0 * qd)
        pin.getFrameClassicalAcceleration(model, data, hand, pin.LOCAL_WORLD_ALIGNED)

    plant = nnadapt.load_plant("panda")
    theirs_frames = {"frame_jacobian": per_call_us(pin_jacobian), "frame_acceleration_bias": per_call_us(pin_bias)}
    ours_py = {"frame_jacobian": per_call_us(lambda: plant.frame_jacobian(q, "panda_hand")),
               "frame_acceleration_bias": per_call_us(lambda: plant.frame_acceleration_bias(q, qd, "panda_hand"))}
    for line in out.splitlines():
        parts = line.split()
        if parts[0] in ("panda_frame_jacobian_ns", "panda_frame_acceleration_bias_ns"):
            ours[parts[0][6:-3]] = float(parts[1]) / 1000
    from nnadapt.engines.mujoco import rigid_only, urdf_for_mujoco

    m = mujoco.MjModel.from_xml_string(urdf_for_mujoco((ROOT / "crates/nnadapt-sim/models/panda.urdf").read_text()))
    rigid_only(mujoco, m)
    d = mujoco.MjData(m)
    mj_step = per_call_us(lambda: mujoco.mj_step(m, d))
    print("\nPanda, µs per call (Pinocchio and MuJoCo from Python: call overhead included)")
    print(f"{'':8}{'nnadapt':>10}{'pin':>10}{'pin/ours':>10}")
    for k in ("rnea", "crba", "aba"):
        print(f"{k:8}{ours[k]:10.3f}{theirs[k]:10.3f}{theirs[k] / ours[k]:10.1f}")
    print(f"MuJoCo mj_step (RK4: 4 forward passes): {mj_step:.3f} µs = {mj_step / ours['aba']:.1f}x our ABA")
    print("\nPanda hand frame, µs per call: ours from Rust, ours from Python, Pinocchio from Python")
    for k in ("frame_jacobian", "frame_acceleration_bias"):
        print(f"{k:26}{ours[k]:10.3f}{ours_py[k]:10.3f}{theirs_frames[k]:10.3f}")
    print("\n" + "\n".join(l for l in out.splitlines() if not l.startswith("panda_") or l.startswith("panda_period")))
    engines()
    return 0


def mujoco_alone(sc) -> float:
    """Seconds of MuJoCo's own steps on the engine's model of `sc`, as many as its run takes, in MuJoCo's C++
    rollout (no controller, no loop of ours, zero torque), without MuJoCo's profiling timer (as the
    engine's loop runs them): the floor of the MuJoCo engine's time. Best of 3."""
    import ctypes
    import time

    import mujoco
    from mujoco import rollout

    import nnadapt
    from nnadapt.engines.mujoco import _Arm, shared_library

    arm = _Arm(mujoco, sc.to_dict()["plant"], nnadapt._core.Plant.from_scenario(sc._inner).joint_names)
    _, sub, nperiods, arm.m.opt.timestep = nnadapt._core.External.from_scenario(sc._inner, None).timing()
    sig = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(arm.m, sig))
    mujoco.mj_getState(arm.m, arm.d, state, sig)
    # mjcb_time: the Python package sets it to read the clock, and offers no way to clear it.
    timer = ctypes.c_void_p.in_dll(ctypes.CDLL(shared_library(mujoco)), "mjcb_time")
    found, timer.value = timer.value, None
    try:
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            rollout.rollout(arm.m, arm.d, state[None], nstep=sub * nperiods)
            best = min(best, time.perf_counter() - t0)
    finally:
        timer.value = found
    return best


def engines(horizon: float = 12.0) -> None:
    """Whole runs of the Panda scenarios (12 s: past the payload event at 10 s; 4 kHz, trace on) on both engines,
    best of 3 each, interleaved; and MuJoCo's steps alone on the same model (`mujoco_alone`), the floor of the
    MuJoCo engine's ratio."""
    import time

    import nnadapt

    print(f"\nPanda scenarios, {horizon:g} s, whole run (simulate, trace on), best of 3; 'alone': MuJoCo's steps only")
    print(f"{'scenario':12}{'native [ms]':>13}{'mujoco [ms]':>13}{'ratio':>8}{'alone [ms]':>12}{'alone/native':>14}{'max |dq| [rad]':>16}")
    for name in ("tracking", "friction", "payload"):
        sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / f"{name}.toml").set(sim__horizon=horizon)
        best = {"native": np.inf, "mujoco": np.inf}
        for _ in range(3):
            for engine in best:
                t0 = time.perf_counter()
                res = nnadapt.simulate(sc.set(sim__engine=engine))
                best[engine] = min(best[engine], time.perf_counter() - t0)
                q = {engine: res.trace} if engine == "native" else q | {engine: res.trace}
        alone = mujoco_alone(sc)
        dq = max(float(np.max(np.abs(q["native"][f"q{i}"] - q["mujoco"][f"q{i}"]))) for i in range(1, sc.nq + 1))
        print(f"{name:12}{best['native'] * 1e3:13.1f}{best['mujoco'] * 1e3:13.1f}{best['mujoco'] / best['native']:8.2f}"
              f"{alone * 1e3:12.1f}{alone / best['native']:14.2f}{dq:16.2e}")


if __name__ == "__main__":
    sys.exit(main())
