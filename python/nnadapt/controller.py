"""A controller for your own loop: :class:`Controller` steps any controller
kind of a scenario, with numpy in and out, as the C ABI does (the same code
as the simulator's sampled-data loop)."""

from __future__ import annotations

import os

import numpy as np

from nnadapt import _core
from nnadapt.exceptions import ConfigError
from nnadapt.scenario import Scenario, with_source
from nnadapt.state import load_state, save_state


def _vec(name: str, v, n: int) -> np.ndarray:
    a = np.ascontiguousarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return a


class Controller:
    """The controller of a scenario, ready to step::

        ctl = nnadapt.Controller.from_scenario(nnadapt.load_scenario("3b"))
        tau = ctl.step(t, q, qd, q_ref, qd_ref, qdd_ref, dt)   # (nq,) arrays in, (nq,) out
        ctl.state                                               # (state_len,) weights/estimates

    One instance per control loop; not for two threads at once.
    """

    __slots__ = ("_inner", "scenario")

    def __init__(self, inner: _core.Controller, scenario: Scenario) -> None:
        self._inner = inner
        self.scenario = scenario

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "Controller":
        """Builds the scenario's ``[controller]`` (with its plant for a nominal model's defaults).

        Raises:
            ConfigError: an invalid setting (the message names the key path).
        """
        if not isinstance(scenario, Scenario):
            raise TypeError(f"Controller.from_scenario expects a nnadapt.Scenario, got {type(scenario).__name__}")
        try:
            return cls(_core.Controller.from_scenario(scenario._inner), scenario)
        except ConfigError as e:
            raise with_source(e, scenario.source) from None

    @property
    def kind(self) -> str:
        return self._inner.kind

    @property
    def nq(self) -> int:
        return self._inner.nq

    @property
    def state_len(self) -> int:
        return self._inner.state_len

    def step(self, t: float, q, qd, q_ref, qd_ref, qdd_ref, dt: float) -> np.ndarray:
        """u at the current adaptive state, then the state advanced by ``dt``
        (explicit Euler, put back on its constraint set). Every array has shape (nq,).

        Raises:
            ValueError: an array of the wrong shape.
            StepError: a non-finite input or result, or a law undefined at this state;
                the state is unchanged.
        """
        n = self.nq
        return self._inner.step(float(t), _vec("q", q, n), _vec("qd", qd, n), _vec("q_ref", q_ref, n),
                                _vec("qd_ref", qd_ref, n), _vec("qdd_ref", qdd_ref, n), float(dt))

    def reset(self) -> None:
        """Back to the initial adaptive state."""
        self._inner.reset()

    @property
    def state(self) -> np.ndarray:
        """A copy of the adaptive state, shape (state_len,)."""
        return self._inner.state()

    def set_state(self, state) -> None:
        """Sets the adaptive state (projected onto the controller's constraint set).

        Raises:
            ValueError: a wrong length or a non-finite value.
        """
        self._inner.set_state(np.ascontiguousarray(state, dtype=np.float64).ravel())

    def save_state(self, path: str | os.PathLike[str]) -> None:
        """Writes the adaptive state to a state file (see :mod:`nnadapt.state`)."""
        save_state(path, self.state, controller=self.kind, nq=self.nq, scenario=self.scenario.name)

    def load_state(self, path: str | os.PathLike[str]) -> None:
        """Sets the adaptive state from a state file of the same controller kind and length."""
        self.set_state(load_state(path, controller=self.kind, state_len=self.state_len))

    def __repr__(self) -> str:
        return f"Controller(kind={self.kind!r}, nq={self.nq}, state_len={self.state_len})"
