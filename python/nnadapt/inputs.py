"""The one way nnadapt opens an input file (scenario, study, tune, state, model, MJCF include).

A path given by a user may name anything: a FIFO (reading it blocks until a
writer comes), ``/dev/zero`` (endless, and ``stat`` says 0 bytes), a socket,
a folder, a symlink loop. :func:`read_input` opens without blocking
(``O_NONBLOCK``), asks the open descriptor what it is (``fstat``, so that the
answer is about the file read, not a name that may change), refuses all but
regular files, and reads at most :data:`MAX_INPUT_BYTES` (one byte more is
asked, so a file that grows while read is caught too). The Rust side has the
same function (``crates/nnadapt-sim/src/input.rs``) for the model files it reads.
"""

from __future__ import annotations

import errno
import os
import stat
from typing import Type

from nnadapt.exceptions import ConfigError, ScenarioError

#: Largest input file read (64 MiB, as the core's model files): scenarios and studies are kilobytes.
MAX_INPUT_BYTES = 64 << 20

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def check_path(path: str | os.PathLike[str], error: Type[ConfigError] = ScenarioError, *, key: str = "") -> str:
    """``path`` as a ``str`` the OS can take: a NUL byte or a lone surrogate is ``error``, not
    ``ValueError``/``UnicodeEncodeError`` from deep inside ``open``."""
    try:
        p = os.fspath(path)
    except TypeError:
        raise error(f"{key + ': ' if key else ''}expected a file path, got {type(path).__name__}", key, "a file path") from None
    if isinstance(p, bytes):
        p = os.fsdecode(p)
    shown = ascii(p)[1:-1] if not p.isprintable() else p
    if "\0" in p:
        raise error(f"{key + ': ' if key else ''}{shown}: a file path cannot hold a NUL character", key, "no NUL character")
    try:
        os.fsencode(p)
    except UnicodeEncodeError:
        raise error(f"{key + ': ' if key else ''}{shown}: not a valid file name (a lone surrogate)", key,
                    "a valid file name") from None
    return p


def _open(p: str, bad, limit: int) -> int:
    """An open descriptor of the regular file ``p`` of at most ``limit`` bytes (``bad(why)`` otherwise)."""
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise bad("no such file") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise bad("a symlink loop (a link that leads back to itself)") from None
        raise bad(f"cannot read: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        for test, kind in _KINDS:
            if test(st.st_mode):
                raise bad(f"is {kind}, expected a regular file")
        if not stat.S_ISREG(st.st_mode):
            raise bad("is not a regular file")
        if st.st_size > limit:
            raise bad(f"{st.st_size} bytes, more than the {limit} an input file may have")
    except BaseException:
        os.close(fd)
        raise
    return fd


def _bad(error: Type[ConfigError], src: str):
    return lambda why: error(f"{src}: {why}", "", why)


def check_input(path: str | os.PathLike[str], error: Type[ConfigError] = ScenarioError, *, shown: str | None = None,
                limit: int = MAX_INPUT_BYTES) -> None:
    """What :func:`read_input` checks, without reading: for files another library opens (MJCF assets)."""
    p = check_path(path, error)
    os.close(_open(p, _bad(error, p if shown is None else shown), limit))


def read_input(path: str | os.PathLike[str], error: Type[ConfigError] = ScenarioError, *, shown: str | None = None,
               limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``; anything else is ``error`` naming the file (``shown``,
    the path by default) and what it is: no such file, a folder, a FIFO, a device, a socket, a symlink
    loop, more than ``limit`` bytes, unreadable."""
    p = check_path(path, error)
    bad = _bad(error, p if shown is None else shown)
    fd = _open(p, bad, limit)
    try:
        chunks, got = [], 0
        while got <= limit:
            b = os.read(fd, min(1 << 20, limit + 1 - got))
            if not b:
                break
            chunks.append(b)
            got += len(b)
        if got > limit:
            raise bad(f"more than the {limit} bytes an input file may have")
        return b"".join(chunks)
    except OSError as e:
        raise bad(f"cannot read: {e.strerror or e}") from None
    finally:
        os.close(fd)


def read_text(path: str | os.PathLike[str], error: Type[ConfigError] = ScenarioError, *, shown: str | None = None,
              limit: int = MAX_INPUT_BYTES) -> str:
    """:func:`read_input` decoded as UTF-8 (a file that is not is ``error`` naming it)."""
    data = read_input(path, error, shown=shown, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        src = str(path) if shown is None else shown
        raise error(f"{src}: not UTF-8 text (byte {e.start})", "", "UTF-8 text") from None
