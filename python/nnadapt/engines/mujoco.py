"""``sim.engine = "mujoco"``: MuJoCo integrates the plant (its RK4 at
``sim.dt``, no contacts, limits, damping or armature: the rigid arm of eq. 1),
nnadapt's controller computes u once per control period (held over the
period), and the loop runs in Rust through MuJoCo's C API (``nnadapt_sim::mujoco``,
the simulator's loop for an externally integrated plant; this module makes the
model and applies events), writing the same trace and metrics as the native engine. ``[sensors]`` and ``[actuators]`` act as
in the native sampled loop, through the same Rust models and noise streams
(``closed_loop::Io``; docs/robustness.md).

Differences from the native engine, by construction:
- the unmodelled torques (friction, disturbances) are evaluated once per
  MuJoCo step, at its start, and held over it (the native RK4 evaluates them
  in every stage): an O(dt) difference where they are present;
- the paper's two-link arm (absolute angles q) runs as the bundled MJCF in
  relative angles θ = (q1, q2 − q1); states and torques are mapped exactly
  (crates/nnadapt-sim/models/README.md), and its point masses carry
  1e-9 kg m² of rotational inertia, which MuJoCo requires."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from nnadapt import _core
from nnadapt.exceptions import ConfigError, SimulationDiverged


def _need_mujoco():
    try:
        import mujoco
    except ImportError:
        raise ConfigError("sim.engine: \"mujoco\" needs the mujoco package (pip install 'nnadapt[engines]')",
                          "sim.engine", "mujoco is not installed") from None
    return mujoco


def urdf_for_mujoco(text: str) -> str:
    """The URDF as the loader reads it (visuals, collisions... dropped: MuJoCo would look for their
    meshes), its own ``<mujoco>`` options replaced by ours: static links fused, inertias as given."""
    root = ET.fromstring(_core.urdf_dynamics_only(text))
    for e in root.findall("mujoco"):
        root.remove(e)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "true", "fusestatic": "true", "balanceinertia": "false", "strippath": "false"})
    return ET.tostring(root, encoding="unicode")


def rigid_only(mujoco, m) -> None:
    """Eq. (1)'s rigid arm: no contacts, joint limits, equality constraints, actuators (the torque is
    applied as qfrc_applied), passive forces (springs, damping, gravity compensation), friction loss or
    armature. With all of those off no constraint is left, and the constraint stage is skipped
    (mjDSBL_CONSTRAINT: the same trajectory, ≈ 5 % less of MuJoCo's step; docs/performance.md)."""
    for flag in ("mjDSBL_CONSTRAINT", "mjDSBL_CONTACT", "mjDSBL_LIMIT", "mjDSBL_EQUALITY", "mjDSBL_ACTUATION", "mjDSBL_PASSIVE",
                 "mjDSBL_SPRING", "mjDSBL_DAMPER", "mjDSBL_FRICTIONLOSS"):
        if hasattr(mujoco.mjtDisableBit, flag):
            m.opt.disableflags |= int(getattr(mujoco.mjtDisableBit, flag))
    m.dof_damping[:] = 0.0
    m.dof_armature[:] = 0.0
    m.dof_frictionloss[:] = 0.0
    m.jnt_stiffness[:] = 0.0
    m.body_gravcomp[:] = 0.0
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)


def _compile(mujoco, text: str, what: str):
    """MuJoCo's model of an XML text; its refusal as a ConfigError naming the file."""
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ConfigError(f"sim.engine: MuJoCo cannot compile {what}: {msg}", "sim.engine", msg) from None


class _Arm:
    """A MuJoCo model of the scenario's plant and the map between its joints and nnadapt's."""

    def __init__(self, mujoco, plant: dict, joint_names: list[str]) -> None:
        self.mj = mujoco
        self.two_link = plant["model"] == "two_link"
        if self.two_link:
            m = _compile(mujoco, _core.bundled_model("two_link", "mjcf"), "the bundled two_link MJCF")
            self._set_two_link(m, plant)
            self.source = "two_link"
        elif plant["model"] == "urdf":
            text = _core.bundled_model(plant["file"], "urdf")
            if text is None:
                from nnadapt.inputs import read_text

                text = read_text(plant["file"], ConfigError, shown=f"plant.file: {plant['file']}")
            self.source = plant["file"]
            m = _compile(mujoco, urdf_for_mujoco(text), plant["file"])
            m.opt.gravity[:] = plant.get("gravity", [0.0, 0.0, -9.81])
        elif plant["model"] == "chain" and str(plant.get("source", "")).startswith("mjcf:"):
            from nnadapt.engines.mjcf import load_model

            self.source = plant["source"][5:]
            m = load_model(self.source)
            m.opt.gravity[:] = plant.get("gravity", [0.0, 0.0, -9.81])
        else:
            raise ConfigError("sim.engine: \"mujoco\" needs the plant as a URDF or MJCF file (or model = \"two_link\")",
                              "sim.engine", "the plant has no file for MuJoCo")
        rigid_only(mujoco, m)
        self.m = m
        if self.two_link:
            ids = [0, 1]
        else:
            from nnadapt.engines.mjcf import arm_bodies, mujoco_id

            ids = []
            for name in joint_names:
                j = mujoco_id(m, False, name)
                if j < 0:
                    raise ConfigError(f"sim.engine: MuJoCo's model of {self.source} has no joint '{name}'", "sim.engine", "joint missing")
                ids.append(j)
            # The arm's moving joints; a scene's other bodies (an object on slide joints) are apart from the arm
            # once contacts are off (rigid_only), so they may move as they like.
            arm = arm_bodies(m, list(joint_names), self.source)
            moving = [j for j in range(m.njnt) if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
                      and int(m.jnt_bodyid[j]) in arm]
            if sorted(ids) != sorted(moving):
                extra = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in moving if j not in ids]
                raise ConfigError(f"sim.engine: \"mujoco\" needs every moving joint of {self.source} actuated; "
                                  f"the locked joints {extra} would move in MuJoCo",
                                  "plant.joints", "locked joints are not supported with engine = mujoco")
        self.qadr = np.array([m.jnt_qposadr[j] for j in ids])
        self.vadr = np.array([m.jnt_dofadr[j] for j in ids])
        self.d = mujoco.MjData(m)

    def _set_two_link(self, m, a: dict) -> None:
        l1, l2, m1, m2, g = (float(a[k]) for k in ("l1", "l2", "m1", "m2", "gravity"))
        b1 = self.mj.mj_name2id(m, self.mj.mjtObj.mjOBJ_BODY, "link1")
        b2 = self.mj.mj_name2id(m, self.mj.mjtObj.mjOBJ_BODY, "link2")
        m.body_ipos[b1] = [0, 0, l1]
        m.body_mass[b1] = m1
        m.body_pos[b2] = [0, 0, l1]
        m.body_ipos[b2] = [0, 0, l2]
        m.body_mass[b2] = m2
        m.opt.gravity[:] = [0.0, 0.0, -g]
        self.arm = dict(l1=l1, l2=l2, m1=m1, m2=m2, gravity=g)

    def set_state(self, q, qd) -> None:
        if self.two_link:  # θ = (q1, q2 − q1)
            q = [q[0], q[1] - q[0]]
            qd = [qd[0], qd[1] - qd[0]]
        self.d.qpos[self.qadr] = q
        self.d.qvel[self.vadr] = qd
        self.mj.mj_forward(self.m, self.d)

    def event(self, what: str, values: list[float]) -> None:
        mj, m = self.mj, self.m
        if self.two_link:
            self.arm[what] = values[0]
            self._set_two_link(m, self.arm)
            return
        from nnadapt.engines.mjcf import mujoco_id

        b = mujoco_id(m, True, what)
        if b < 0:
            raise ConfigError(f"events: MuJoCo's model of {self.source} has no body '{what}'", "events", "body missing")
        p = np.asarray(values)
        mass, h = p[0], p[1:4]
        ibar = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
        c = h / mass
        ic = ibar - mass * (c @ c * np.eye(3) - np.outer(c, c))
        w, v = np.linalg.eigh(ic)
        if np.linalg.det(v) < 0:
            v[:, 0] = -v[:, 0]
        quat = np.zeros(4)
        mj.mju_mat2Quat(quat, v.ravel())
        m.body_mass[b], m.body_ipos[b], m.body_iquat[b], m.body_inertia[b] = mass, c, quat, np.maximum(w, 0.0)


def shared_library(mujoco) -> str:
    """The MuJoCo shared library the package loaded (shipped beside it: libmujoco.so.X, libmujoco.X.dylib, mujoco.dll)."""
    here = Path(mujoco.__file__).parent
    found = sorted(p for pat in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll") for p in here.glob(pat))
    mine = [p for p in found if mujoco.__version__ in p.name] or found  # the loop checks it is the loaded one
    if not mine:
        raise ConfigError(f"sim.engine: \"mujoco\" needs MuJoCo's shared library beside the package; none in {here}",
                          "sim.engine", "MuJoCo's shared library not found")
    return str(mine[0])


def run(scenario, *, trace: bool = True, initial_state=None):
    """One scenario with MuJoCo as the plant (see the module's notes): the model made here, the loop
    run in Rust through MuJoCo's C API (``nnadapt_sim::mujoco``), events applied here."""
    from nnadapt.result import from_core

    mujoco = _need_mujoco()
    init = None if initial_state is None else [float(x) for x in np.asarray(initial_state, dtype=float).ravel()]
    ext = _core.External.from_scenario(scenario._inner, init)
    d = scenario.to_dict()
    arm = _Arm(mujoco, d["plant"], _core.Plant.from_scenario(scenario._inner).joint_names)
    _, _, _, dt = ext.timing()
    arm.m.opt.timestep = dt
    q0, qd0 = ext.initial()
    arm.set_state(q0, qd0)
    events = ext.events()
    st = mujoco.mjtState
    sig = (int(st.mjSTATE_QPOS), int(st.mjSTATE_QVEL), int(st.mjSTATE_QFRC_APPLIED), int(st.mjSTATE_TIME))
    for s in sig:  # MuJoCo's errors are exceptions here, but end the process when Rust calls it
        mujoco.mj_stateSize(arm.m, s)

    def event(i: int) -> None:
        _, what, values = events[i]
        arm.event(what, values)

    try:
        out = ext.run_mujoco(shared_library(mujoco), mujoco.mj_versionString(), arm.m, arm.d, sig,
                             [int(a) for a in arm.qadr], [int(a) for a in arm.vadr], arm.two_link, event, trace)
    except SimulationDiverged as e:
        raise type(e)(f"{scenario.name}: {e}", e.time, e.signal, e.reason) from None
    return from_core(scenario, out)
