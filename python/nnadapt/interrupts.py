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
    """Acts on the signal :func:`deferred` holds (its own handler, which raises), then raises the
    first signal that came, if any (once it was lost where it first rose). Off the main thread, only
    the latter: a held signal is the main thread's to act on."""
    if threading.current_thread() is threading.main_thread():
        _act_on_held()
    if CAME:
        _raise(CAME[0])


def reset() -> None:
    """Forgets the signals of an earlier command in this process (tests, notebooks)."""
    CAME.clear()
    _HELD.clear()


def _act_on_held() -> None:
    # A loop: in nested blocks, the inner block's handler is the outer's holder, which holds it again.
    while _HELD:
        signum, handler = _HELD.pop(0)
        handler(signum, None)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held inside the block: the first one's handler runs at the block's next
    :func:`check`, or as the block ends; any later one acts at once (the user insists, say while the
    cluster starts or closes). For Dask's client and cluster, which an exception raised at any of
    their bytecodes can leave half-way (a study once hung for a minute after a Ctrl-C) or which
    swallow it (a gc callback's, which then printed an AssertionError's traceback).

    A Python handler runs as it would have; a signal at its default action (SIGTERM in a script)
    raises :class:`Terminated` to leave the block in order, then ends the process as the default
    would once the block is left. Ignored signals stay ignored; off the main thread nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came = False  # a signal has come in this block (held or acted on)
    default: list[int] = []  # a signal at its default action that was acted on

    def hold(handler) -> Callable:
        def act(signum, frame) -> None:
            if handler == signal.SIG_DFL:
                default.append(signum)
                raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt
            handler(signum, frame)

        def held(signum, frame) -> None:
            nonlocal came
            if came:
                act(signum, frame)
            else:
                came = True
                _HELD.append((signum, act))
        return held

    installed: dict[int, object] = {}
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            h = signal.getsignal(s)
            if callable(h) or h == signal.SIG_DFL:
                installed[s] = h
                signal.signal(s, hold(h))
        yield
    finally:
        for s, h in installed.items():
            signal.signal(s, h)
        try:
            _act_on_held()
        finally:
            if default:  # the default action, now that the block is left
                signal.raise_signal(default[0])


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
