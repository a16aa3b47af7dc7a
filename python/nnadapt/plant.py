"""Rigid-arm dynamics, numpy in and out: the paper's two-link arm, any URDF,
any MJCF (read with ``mujoco``), or a bundled model (``panda``, ``ur5``,
``two_link``). The algorithms are the Rust core's (RNEA, CRBA, ABA)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from nnadapt import _core

#: Bundled models by name (crates/nnadapt-sim/models/README.md).
BUNDLED = ("panda", "ur5", "two_link")


def _vec(name: str, v, n: int) -> np.ndarray:
    a = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
    if a.shape[0] != n:
        raise ValueError(f"{name}: expected {n} values, got {a.shape[0]}")
    return a


class Plant:
    """A rigid arm: ``nq`` joints named ``joint_names``; M(q), c + g, g,
    forward and inverse dynamics. Not shared between threads at once."""

    __slots__ = ("_inner", "source")

    def __init__(self, inner: _core.Plant, source: str) -> None:
        self._inner = inner
        self.source = source

    @property
    def nq(self) -> int:
        return self._inner.nq

    @property
    def joint_names(self) -> list[str]:
        return self._inner.joint_names

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), nq × nq."""
        return self._inner.mass_matrix(_vec("q", q, self.nq))

    def bias(self, q, qd) -> np.ndarray:
        """c(q, q̇) + g(q)."""
        return self._inner.bias(_vec("q", q, self.nq), _vec("qd", qd, self.nq))

    def gravity(self, q) -> np.ndarray:
        """g(q)."""
        return self._inner.gravity(_vec("q", q, self.nq))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q̈ = M(q)⁻¹ (τ − c − g) (ABA for chains)."""
        return self._inner.forward_dynamics(_vec("q", q, self.nq), _vec("qd", qd, self.nq), _vec("tau", tau, self.nq))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ = M(q) q̈ + c(q, q̇) + g(q) (RNEA for chains)."""
        return self._inner.inverse_dynamics(_vec("q", q, self.nq), _vec("qd", qd, self.nq), _vec("qdd", qdd, self.nq))

    def regressor(self, q, qd, qdd) -> np.ndarray:
        """Chains: Y (nq × 10 nq) with Y @ params() = inverse_dynamics(q, qd, qdd)."""
        return self._inner.regressor(_vec("q", q, self.nq), _vec("qd", qd, self.nq), _vec("qdd", qdd, self.nq))

    def params(self) -> np.ndarray:
        """Chains: the ten inertial parameters of each body (fixed links merged), Pinocchio's order:
        m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz (about the body's origin)."""
        return self._inner.params()

    def energy(self, q, qd) -> float:
        """Kinetic plus potential energy."""
        return self._inner.energy(_vec("q", q, self.nq), _vec("qd", qd, self.nq))

    @property
    def frame_names(self) -> list[str]:
        """Every frame: a chain's links (fixed ones included), the two-link arm's base, link1, link2."""
        return self._inner.frame_names

    @property
    def frame_parents(self) -> list[int | None]:
        """Each frame's parent, as an index into ``frame_names`` (None for the root): the links' tree."""
        return self._inner.frame_parents

    def frame_pose(self, q, frame: str) -> np.ndarray:
        """The frame's world pose at q, a 4 × 4 homogeneous transform (docs/method.md §9.1)."""
        return self._inner.frame_pose(_vec("q", q, self.nq), frame)

    def frame_jacobian(self, q, frame: str, reference: str = "world_aligned") -> np.ndarray:
        """The frame's Jacobian, 6 × nq with the linear rows first, at the frame's origin in
        world-aligned axes (Pinocchio's LOCAL_WORLD_ALIGNED) or, with ``reference="local"``, its own."""
        return self._inner.frame_jacobian(_vec("q", q, self.nq), frame, reference)

    def frame_acceleration_bias(self, q, qd, frame: str, reference: str = "world_aligned") -> np.ndarray:
        """J̇(q, q̇) q̇: the frame's classical acceleration (linear, angular) at q̈ = 0, shape (6,)."""
        return self._inner.frame_acceleration_bias(_vec("q", q, self.nq), _vec("qd", qd, self.nq), frame, reference)

    def __repr__(self) -> str:
        return f"Plant({self.source!r}, nq={self.nq}, joints={self.joint_names})"


def plant_of(sc) -> Plant:
    """The rigid arm of a scenario (its ``[plant]`` at t = 0, without unmodelled terms)."""
    return Plant(_core.Plant.from_scenario(sc._inner), sc.name)


def plant_table(path_or_name: str | os.PathLike[str], *, joints: Iterable[str] | None = None,
                locked_q: Mapping[str, float] | None = None, gravity=None) -> dict:
    """The scenario ``[plant]`` table that ``load_plant`` reads."""
    from nnadapt.exceptions import ScenarioError
    from nnadapt.inputs import check_path

    spec = check_path(path_or_name, ScenarioError, key="plant.file")  # NUL, a lone surrogate: ScenarioError
    if spec == "two_link":
        if joints is not None or locked_q or gravity is not None:
            raise ValueError("two_link: the paper's arm takes no joints, locked_q or gravity vector "
                             "(use the bundled URDF, load_plant('two_link.urdf')... or file = 'two_link' with model = 'urdf')")
        return {"model": "two_link"}
    fmt = "mjcf" if spec.endswith((".xml", ".mjcf")) else "urdf"
    table: dict = {"model": fmt, "file": spec}
    if joints is not None:
        table["joints"] = list(joints)
    if locked_q:
        table["locked_q"] = {k: float(v) for k, v in locked_q.items()}
    if gravity is not None:
        table["gravity"] = [float(x) for x in gravity]
    return table


def load_plant(path_or_name: str | os.PathLike[str], *, joints: Iterable[str] | None = None,
               locked_q: Mapping[str, float] | None = None, gravity=None) -> Plant:
    """A URDF or MJCF file, or a bundled model (``"panda"``, ``"ur5"``; ``"two_link"``
    is the paper's native arm in its absolute angles). ``joints`` picks the actuated
    joints (the rest are locked at ``locked_q``, 0 by default); gravity is
    (0, 0, −9.81) m/s² in the base frame unless given.

    Raises:
        ScenarioError: missing file, unknown joint type, bad inertia, a loop... naming file and element.
    """
    from nnadapt.scenario import Scenario

    table = plant_table(path_or_name, joints=joints, locked_q=locked_q, gravity=gravity)
    if table["model"] == "urdf" and table["file"] not in BUNDLED:
        table["file"] = str(Path(table["file"]).resolve())
    sc = Scenario.from_dict({"plant": table}, name="plant")
    return Plant(_core.Plant.from_scenario(sc._inner), os.fspath(path_or_name))
