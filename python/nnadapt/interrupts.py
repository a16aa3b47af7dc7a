"""Ctrl-C and SIGTERM in the CLI, kept even where Python swallows them.

A signal's handler runs between two bytecodes of the main thread, and the
exception it raises is *lost* when those bytecodes belong to a weakref
callback or a ``__del__`` (Python prints "Exception ignored in ..." and goes
on): a Ctrl-C one second into ``nnadapt tune`` was once lost that way and the
tune ran to its end. So the handlers record the signal before raising, and the
long loops call :func:`check` at each progress update, which raises it again;
:func:`quiet_unraisable` keeps the lost one from printing a traceback.
"""

from __future__ import annotations

import signal
import sys

#: The signals that came, in order.
CAME: list[int] = []


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt for SIGINT."""


def _raise(signum: int) -> None:
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated()


def on_signal(signum, frame) -> None:
    CAME.append(signum)
    _raise(signum)


def check() -> None:
    """Raises the first signal that came, if any (once it was lost where it first rose)."""
    if CAME:
        _raise(CAME[0])


def _unraisable(hook):
    def quiet(info) -> None:
        if CAME and isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
            return  # recorded in CAME and raised again by check(): not an error to print
        hook(info)

    quiet.nnadapt_quiet = True
    return quiet


def quiet_unraisable() -> None:
    """Installs (once) an unraisable-exception hook silent for the signals' own exceptions."""
    if not getattr(sys.unraisablehook, "nnadapt_quiet", False):
        sys.unraisablehook = _unraisable(sys.unraisablehook)
