"""Writing results: every file appears whole or not at all (written to a
temporary name in the same folder, then renamed over the final name); a run
folder is complete or says it is not (``INCOMPLETE``); an OS error is one
:class:`~nnadapt.exceptions.OutputError` naming the path and the cause."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from nnadapt.result import Result, Trace
from nnadapt.exceptions import OutputError

#: The files nnadapt writes in a run folder: what ``--force`` replaces there (and nothing else).
RUN_FILES = ("trace.csv", "trace.parquet", "metrics.json", "scenario.toml", "FAILED.txt", "figure.png", "task_space.png",
             "animation.gif", "comparison.png", "INCOMPLETE")
INCOMPLETE = "INCOMPLETE"


def _os_error(path, e: OSError) -> OutputError:
    return OutputError(f"cannot write {path}: {e.strerror or e}")


def nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists."""
    p = Path(os.path.abspath(path))
    while not os.path.lexists(p) and p != p.parent:  # lexists: False, not an error, for a name too long
        p = p.parent
    return p


def check_writable(out: Path) -> None:
    """Refuses, before any work, an output folder that cannot be made or written."""
    base = nearest_existing(out)
    if not base.is_dir():
        raise OutputError(f"cannot write {out}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {out}: {base} is not writable")


def ensure_space(out: Path, nbytes: float) -> None:
    """Refuses a write of about ``nbytes`` that the file system cannot hold."""
    free = shutil.disk_usage(nearest_existing(out)).free
    if nbytes > free:
        raise OutputError(f"cannot write {out}: about {nbytes / 1e6:.0f} MB needed, {free / 1e6:.0f} MB free")


def estimated_bytes(results, *, csv: bool = True, trace: bool = True) -> float:
    """Disk use of writing these runs, an upper bound: ≈ 20 bytes per traced value in CSV, 9 in Parquet
    (zstd makes it ≈ 4–5 on arms' traces), 64 kB of the rest."""
    if not trace:
        return 65536.0 * len(results)
    per_value = (20 if csv or not have_parquet() else 0) + (9 if have_parquet() else 0)
    return sum(r.trace.array.size * per_value + 65536 for r in results if isinstance(r, Result) and r.trace is not None)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; on success renames it to
    ``path``, on any error removes it, so ``path`` never holds a partial file."""
    final = Path(path)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent)
    except OSError as e:
        raise _os_error(final, e) from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
    try:
        yield Path(tmp)
        # On disk before it gets its name: after a crash of the machine the name holds the whole file.
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise _os_error(final, e) from None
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
        # Float columns: byte-stream split + zstd is ≈ 40 % smaller than the default (and faster);
        # dictionaries do not help floats.
        pq.write_table(table, tmp, compression="zstd", use_dictionary=False, use_byte_stream_split=True)


#: Run folders completed by this process, in order (what an interrupted command reports).
COMPLETED: list[Path] = []


@contextlib.contextmanager
def run_folder(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """A run folder being written: stray temporary files of an earlier killed
    run and the files nnadapt wrote there before are removed (nothing else),
    ``INCOMPLETE`` marks it until every file is in place."""
    d = Path(folder)
    try:
        d.mkdir(parents=True, exist_ok=True)
        for f in d.iterdir():
            if f.is_file() and (f.name in RUN_FILES or (f.name.startswith(".") and f.name.endswith(".part"))):
                f.unlink()
    except OSError as e:
        raise _os_error(d, e) from None
    write_text(d / INCOMPLETE, "this run's files were being written when nnadapt stopped; they are not complete\n")
    yield d
    try:
        (d / INCOMPLETE).unlink()
    except OSError as e:
        raise _os_error(d / INCOMPLETE, e) from None
    COMPLETED.append(d)


def write_run(folder: str | os.PathLike[str], result: Result, *, parquet: bool = True, csv: bool = True,
              trace: bool = True) -> list[Path]:
    """Writes ``metrics.json``, ``scenario.toml`` (the resolved scenario) and the trace: ``trace.csv`` (unless ``csv`` is false and pyarrow can write
    ``trace.parquet`` instead) and, when pyarrow is installed, ``trace.parquet``; no trace with
    ``trace=False``. Returns the paths written."""
    d = Path(folder)
    written = []
    if result.trace is not None and trace:
        if csv or not have_parquet():
            write_text(d / "trace.csv", trace_csv(result.trace))
            written.append(d / "trace.csv")
        if parquet and have_parquet():
            write_parquet(d / "trace.parquet", result.trace)
            written.append(d / "trace.parquet")
    write_metrics(d / "metrics.json", result)
    written.append(d / "metrics.json")
    # The resolved scenario: what ran, to rerun it or to animate the run (`nnadapt animate`).
    write_text(d / "scenario.toml", result.scenario.to_toml())
    written.append(d / "scenario.toml")
    return written


def load_run(folder: str | os.PathLike[str]) -> Result:
    """A run folder written by ``nnadapt run`` or ``compare`` back as a :class:`Result`: its
    ``scenario.toml``, ``metrics.json`` and trace (Parquet, else CSV; None if written without).

    Raises:
        OutputError: the folder is not a complete run folder (naming what is missing).
    """
    from nnadapt.result import metrics_from_json
    from nnadapt.scenario import Scenario

    d = Path(folder)
    for name in ("scenario.toml", "metrics.json"):
        if not (d / name).is_file():
            why = "the run failed (FAILED.txt)" if (d / "FAILED.txt").exists() else f"no {name}"
            raise OutputError(f"{d}: not a complete run folder: {why}")
    sc = Scenario.from_toml((d / "scenario.toml").read_text(encoding="utf-8"), name=d.name)
    metrics = metrics_from_json((d / "metrics.json").read_text(encoding="utf-8"))
    trace = None
    if (d / "trace.parquet").is_file() and have_parquet():
        import pyarrow.parquet as pq

        t = pq.read_table(d / "trace.parquet")
        trace = Trace(np.column_stack([t.column(c).to_numpy() for c in t.column_names]), t.column_names)
    elif (d / "trace.csv").is_file():
        with open(d / "trace.csv", encoding="utf-8") as f:
            columns = f.readline().strip().split(",")
        trace = Trace(np.loadtxt(d / "trace.csv", delimiter=",", skiprows=1, ndmin=2), columns)
    return Result(sc, metrics, trace)
