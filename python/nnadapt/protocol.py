"""The protocol of your own controller in nnadapt's loop (docs/contributing.md).

Any object with these members runs in the same closed loop as the built-in
controllers — continuous and sampled loops, the same trace, metrics, events,
``compare``, ``study`` and ``tune``: give it as
``nnadapt.simulate(scenario, controller=obj)``, or in a scenario as::

    [controller]
    kind = "python"
    object = "mypackage.mymodule:MyController"   # imported by name (also on Dask workers)
    options = { kp = 100.0 }                      # keyword arguments of its constructor
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ControllerProtocol(Protocol):
    """u = κ(t, q, q̇, q_r, q̇_r, q̈_r; x), ẋ = ρ(…) with an adaptive state x
    of ``state_len`` values that nnadapt integrates (RK4 in the continuous
    loop, one Euler step per control period in the sampled loop)."""

    #: Number of joints (the plant's).
    nq: int
    #: Length of the adaptive state (0: none).
    state_len: int

    def initial_state(self) -> np.ndarray:
        """x(0), shape (state_len,)."""
        ...

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
                qdd_ref: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, rate): the torques, shape (nq,), and ẋ, shape (state_len,), at
        this instant. Must not change its inputs; the arrays are reused from
        call to call, so copy one to keep it. An exception stops the run with
        its message. Optional method ``put_back(state) -> state`` puts the
        state back onto its constraint set after each step."""
        ...
