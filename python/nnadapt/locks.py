"""One writer per output folder: ``DIR/.nnadapt.lock``.

Two drivers on one ``--out`` (two ``nnadapt study`` started at once, a tune
beside a tune) would both count the same missing runs and both write them.
The lock is an ``flock`` on ``DIR/.nnadapt.lock``, which holds who took it
(pid, host, start time, command): the kernel drops it when its process dies,
however it dies, so a stale lock is taken over without guessing from pids.
The file is removed on release; a process that opened it just before is made
to try again (it compares the inode it locked with the one the name holds).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Iterator

from nnadapt.exceptions import OutputError

LOCK_NAME = ".nnadapt.lock"


class FolderBusy(OutputError):
    """Another nnadapt process writes into this folder (exit 1, as any output that cannot be written)."""


class FolderLock:
    """A held lock on ``folder`` (see the module's docs); :meth:`release` gives it back."""

    def __init__(self, folder: Path, fd: int, created: bool) -> None:
        self.folder, self.path, self._fd, self._created = folder, folder / LOCK_NAME, fd, created

    def release(self) -> None:
        if self._fd < 0:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()  # while still held: the next taker finds a fresh file
        os.close(self._fd)
        self._fd = -1
        if self._created:  # a command refused after taking the lock leaves no folder behind
            with contextlib.suppress(OSError):
                self.folder.rmdir()  # only if empty


def _holder(path: Path) -> str:
    """Who holds the lock, from its file; the holder writes it just after taking the lock, so an empty
    file is looked at again for up to half a second."""
    for _ in range(10):
        try:
            h = json.loads(path.read_text(encoding="utf-8"))
            return (f"pid {h['pid']} on {h['host']}, started {h['started']}"
                    + (f" ({h['command']})" if h.get("command") else ""))
        except (OSError, ValueError, KeyError, TypeError):
            time.sleep(0.05)
    return "another nnadapt process (it is starting)"


def acquire(folder: str | os.PathLike[str]) -> FolderLock:
    """Takes ``folder``'s lock (creating the folder), or raises :class:`FolderBusy` naming its holder."""
    folder = Path(folder)
    path = folder / LOCK_NAME
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise FolderBusy(f"--out {folder}: in use by {_holder(path)}; wait for it, or use another folder") from None
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # released and removed between our open and our lock: take the new file
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": " ".join(sys.argv[1:3])}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
    except OSError as e:
        raise OutputError(f"cannot write {folder}: {e.strerror or e}") from None
    return FolderLock(folder, fd, created)


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike[str]) -> Iterator[FolderLock]:
    lock = acquire(folder)
    try:
        yield lock
    finally:
        lock.release()


#: Locks a command holds until it ends (``nnadapt run``/``compare``/``reproduce``: see cli.main).
HELD: list[FolderLock] = []


def hold(folder: str | os.PathLike[str]) -> None:
    """Takes ``folder``'s lock for the rest of the command (:func:`release_held` gives it back)."""
    HELD.append(acquire(folder))


def release_held() -> None:
    while HELD:
        HELD.pop().release()
