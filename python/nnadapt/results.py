"""Writing results: every file appears whole or not at all (written to a
temporary name in the same folder, then renamed over the final name)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from .api import Result, Trace


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; on success renames it to
    ``path``, on any error removes it, so ``path`` never holds a partial file."""
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
    try:
        yield Path(tmp)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def trace_csv(trace: Trace) -> str:
    """The trace as CSV text: a header row, then one row per sample (12 significant digits)."""
    buf = io.StringIO()
    np.savetxt(buf, trace.array, delimiter=",", fmt="%.12g", header=",".join(trace.columns), comments="")
    return buf.getvalue()


def write_metrics(path: str | os.PathLike[str], result: Result) -> None:
    write_text(path, json.dumps(result.metrics_json(), indent=2) + "\n")


def have_parquet() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_parquet(path: str | os.PathLike[str], trace: Trace) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({c: trace[c] for c in trace.columns})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


#: Run folders completed by this process, in order (what an interrupted command reports).
COMPLETED: list[Path] = []


def write_run(folder: str | os.PathLike[str], result: Result, *, parquet: bool = True) -> list[Path]:
    """Writes ``trace.csv``, ``metrics.json`` and, when pyarrow is installed,
    ``trace.parquet`` into ``folder``. Returns the paths written."""
    d = Path(folder)
    written = []
    if result.trace is not None:
        write_text(d / "trace.csv", trace_csv(result.trace))
        written.append(d / "trace.csv")
        if parquet and have_parquet():
            write_parquet(d / "trace.parquet", result.trace)
            written.append(d / "trace.parquet")
    write_metrics(d / "metrics.json", result)
    written.append(d / "metrics.json")
    COMPLETED.append(d)
    return written
