"""The exception hierarchy. This module must not import ``nnadapt._core``:
the compiled module imports these classes to raise them."""

from __future__ import annotations


class NnadaptError(Exception):
    """Base class of every error nnadapt raises on purpose."""


class ConfigError(NnadaptError, ValueError):
    """An invalid setting. ``path`` is the scenario key path (``controller.g_min``),
    ``detail`` what was expected and what was found."""

    def __init__(self, text: str, path: str = "", detail: str = "") -> None:
        super().__init__(text)
        self.path = path
        self.detail = detail


class ScenarioError(ConfigError):
    """A scenario that cannot be read: missing or empty file, TOML syntax,
    unknown key, wrong type. The message starts with the file name when there is one."""


class SimulationDiverged(NnadaptError, RuntimeError):
    """A run that stopped: non-finite state or torque, or a non-positive ĝ_i.
    ``time`` [s], ``signal`` (``q2``, ``u1``, ``g_hat1``), ``reason``;
    ``batch_index`` for runs from :func:`nnadapt.simulate_many`."""

    def __init__(self, text: str, time: float = float("nan"), signal: str = "", reason: str = "",
                 batch_index: int | None = None) -> None:
        super().__init__(text)
        self.time = time
        self.signal = signal
        self.reason = reason
        self.batch_index = batch_index


class StepError(NnadaptError, RuntimeError):
    """A :meth:`nnadapt.Controller.step` that could not be taken; the state was
    not advanced. ``status`` is ``"non_finite_input"``, ``"non_finite_result"``
    or ``"controller"`` (the law is undefined there, e.g. ĝ_i ≤ 0), as the C
    ABI's NNADAPT_ERR_* codes."""

    def __init__(self, text: str, status: str = "") -> None:
        super().__init__(text)
        self.status = status


class OutputError(NnadaptError, OSError):
    """A result that cannot be written: the message names the path and the cause
    (a read-only or missing folder, a full disk, a name too long, a file where a
    folder should be). Raised before any simulation where it can be foreseen."""


class InternalError(NnadaptError):
    """A bug in nnadapt (a panic in the Rust core, caught at the boundary). Please report it."""
