"""Ctrl-C and SIGTERM in the CLI, kept even where Python swallows them.

A signal's handler runs between two bytecodes of the main thread, and the
exception it raises is *lost* when those bytecodes belong to a weakref
callback or a ``__del__`` (Python prints "Exception ignored in ..." and goes
on): a Ctrl-C one second into ``nnadapt tune`` was once lost that way and the
tune ran to its end. So the handlers record the signal before raising, and the
long loops call :func:`check` at each progress update, which raises it again;
:func:`quiet_unraisable` keeps the lost one from printing a traceback.
Inside Dask's client and cluster the signals are held instead (:func:`deferred`)
and acted on at the next :func:`check`, between two calls into Dask.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Callable, Iterator

#: The signals that came, in order.
CAME: list[int] = []

#: Signals held by :func:`deferred`, with the handler each was held from, not yet acted on.
_HELD: list[tuple[int, Callable]] = []


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt for SIGINT."""


def _raise(signum: int) -> None:
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated()


def on_signal(signum, frame) -> None:
    CAME.append(signum)
    _raise(signum)


def check() -> None:
    """Acts on the signals :func:`deferred` holds (their own handlers, which raise), then raises the
    first signal that came, if any (once it was lost where it first rose)."""
    _act_on_held()
    if CAME:
        _raise(CAME[0])


def _act_on_held() -> None:
    while _HELD:
        signum, handler = _HELD.pop(0)
        handler(signum, None)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held inside the block: their handlers run at the block's next
    :func:`check`, or as it ends. For Dask's client and cluster, which an exception raised at any of
    their bytecodes can leave half-way (a study once hung for a minute after a Ctrl-C) or which
    swallow it (a gc callback's, which then printed an AssertionError's traceback). A signal that
    comes after one was acted on runs its handler at once: the user insists (say while the cluster
    closes). Signals with a Python handler only; off the main thread, nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    acted = False

    def hold(handler: Callable) -> Callable:
        def act(signum, frame) -> None:
            nonlocal acted
            acted = True
            handler(signum, frame)

        def held(signum, frame) -> None:
            if acted:
                act(signum, frame)
            else:
                _HELD.append((signum, act))
        return held

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s, h in previous.items():
        if callable(h):
            signal.signal(s, hold(h))
    try:
        yield
    finally:
        for s, h in previous.items():
            if callable(h):
                signal.signal(s, h)
        _act_on_held()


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
