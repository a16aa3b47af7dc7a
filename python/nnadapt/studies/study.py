"""``nnadapt study``: sweeps and Monte Carlo on Dask that resume after a crash (docs/studies.md).

The dataset is ``DIR/runs/part-<first>-<last>.parquet``, one row per run, each
part written whole by the driver (temporary name, then rename) once its
chunk has come back. ``DIR/study.json`` holds the study's identity: rerunning
the same study on the same ``DIR`` reads the parts there and runs only the
run_ids that no part holds, so every run_id ends in the dataset exactly once,
after a killed worker (Dask reruns its task; only the driver writes) or a
``kill -9`` of the driver (a part is either all there or not there).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from nnadapt import __version__, interrupts
from nnadapt.studies.dask_runner import bounded_map, cluster, metric_columns, metric_value, nworkers, run_batch
from nnadapt.exceptions import OutputError
from nnadapt.locks import LOCK_NAME, folder_lock
from nnadapt.output import atomic_path, check_writable, ensure_space, write_text
from nnadapt.studies.spec import StudySpec

PART = re.compile(r"^part-(\d{8})-(\d{8})\.parquet$")
#: Where parts of another study, schema or nnadapt version are moved (kept for the user to look at).
SET_ASIDE = "set-aside"
#: The Parquet metadata key of a part's identity (:func:`part_identity`).
IDENTITY_KEY = b"nnadapt.part_identity"
#: What nnadapt writes in a study folder: what ``--force`` removes (and nothing else).
STUDY_FILES = ("study.json", "summary.json", "study.html", "study.md", "figures/metrics_vs_varied.png",
               "figures/histograms.png")


class StudyRefused(OutputError):
    """A study folder that holds another study (exit 2 unless ``--force``)."""


# --- the rows --------------------------------------------------------------


def schema(spec: StudySpec):
    """The dataset's columns, fixed before anything runs (every part has exactly these): run_id, base,
    the varied values, every metric (from a 5-step probe run of each base), status, message, wall_s."""
    import pyarrow as pa

    from nnadapt.api import simulate

    metrics: dict[str, tuple[str, int | None]] = {}
    for b in spec.bases:
        dt = b.to_dict()["sim"]["dt"]
        probe = simulate(b.set(sim__horizon=5 * dt, sim__control_period=dt), trace=False)
        for col, name, j in metric_columns(probe.metrics):
            metrics.setdefault(col, (name, j))
    fields = [pa.field("run_id", pa.int64()), pa.field("base", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in spec.varied_columns]
    fields += [pa.field(c, pa.bool_() if name == "bounds_held" else pa.float64()) for c, (name, _) in metrics.items()]
    fields += [pa.field("status", pa.string()), pa.field("message", pa.string()), pa.field("wall_s", pa.float64())]
    sch = pa.schema(fields)
    return sch.with_metadata({IDENTITY_KEY: part_identity(spec, sch).encode()}), metrics


def part_identity(spec: StudySpec, sch) -> str:
    """What a part must have been written by to be one of this study's: a hash of the study's digest,
    its base scenarios resolved, the nnadapt version and the columns. A part of another study (another
    seed, say) or another schema would otherwise enter the dataset as if it were this one's."""
    import hashlib

    doc = {"study": spec.digest(), "resolved": [b.to_toml() for b in spec.bases], "nnadapt": __version__,
           "schema": [[f.name, str(f.type)] for f in sch]}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def run_chunk(payload: tuple[StudySpec, dict, Path], run_ids: tuple[int, int]) -> dict[str, list]:
    """One task: runs ``first … last`` of the study (on one thread) and returns their rows by column.
    With ``study.trace`` it also writes each run's trace, ``traces/run-<run_id>.parquet``, itself: a name
    fixed by the run_id, written whole, so a rerun task replaces it by the same file."""
    from nnadapt.output import write_parquet

    spec, metrics, out = payload
    ids = list(range(run_ids[0], run_ids[1] + 1))
    scenarios, values, bases = [], [], []
    for r in ids:
        b, vals, overrides = spec.run(r)
        bases.append(spec.bases[b].name)
        values.append(vals)
        try:
            scenarios.append(spec.bases[b].with_overrides(overrides).with_name(f"{spec.bases[b].name}-{r}"))
        except Exception as e:  # noqa: BLE001 -- a drawn value the schema refuses is this run's row, not the study's end
            scenarios.append(e)
    outs, wall = run_batch(scenarios, trace=spec.trace)
    if spec.trace:
        for r, (_, _, res) in zip(ids, outs):
            if res is not None:
                write_parquet(out / "traces" / f"run-{r:08d}.parquet", res.trace)
    cols: dict[str, list] = {"run_id": ids, "base": bases}
    for c in spec.varied_columns:
        cols[c] = [v.get(c) for v in values]
    for c, (name, j) in metrics.items():
        cols[c] = [metric_value(res.metrics if res is not None else None, name, j) for _, _, res in outs]
    cols["status"] = [s for s, _, _ in outs]
    cols["message"] = [m for _, m, _ in outs]
    cols["wall_s"] = [wall / len(ids)] * len(ids)  # the chunk's batch time, shared equally
    return cols


# --- the folder ------------------------------------------------------------


def done_ranges(runs_dir: Path) -> list[tuple[int, int]]:
    """The run_id ranges of the complete parts in ``runs_dir``."""
    if not runs_dir.is_dir():
        return []
    out = []
    for f in runs_dir.iterdir():
        m = PART.match(f.name)
        if m and f.is_file():  # a FIFO of that name would hang the reader
            out.append((int(m.group(1)), int(m.group(2))))
    return sorted(out)


def todo_chunks(runs: int, chunk: int, done: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The run_ids no part holds, as chunks that never cross a multiple of ``chunk``."""
    have = bytearray(runs)
    for a, b in done:
        have[a:min(b, runs - 1) + 1] = b"\x01" * (min(b, runs - 1) + 1 - a)
    out = []
    r = 0
    while r < runs:
        if have[r]:
            r += 1
            continue
        end = min(runs, (r // chunk + 1) * chunk)
        s = r
        while r < end and not have[r]:
            r += 1
        out.append((s, r - 1))
    return out


#: A multiple of the runs the core packs into one SIMD pack (4, or 8 with AVX-512; docs/performance.md,
#: "Trajectories in lanes"), whichever the workers' CPUs have: a piece of a chunk that is a multiple of
#: it leaves no run to the slower path alone.
LANES = 8


def auto_chunk(runs: int, workers: int) -> int:
    """Runs per task where the study file sets no ``chunk``, from the runs left and the workers at the
    start: at most eight tasks per worker (the fewest runs a task that allow it), in multiples of
    ``LANES``, from 32 to 128 runs (below 32 runs per worker some workers wait). Each task costs the
    driver ≈ 10 ms of CPU, on the cores the workers run on: at 10,000 runs on 2 workers, 128 runs a task
    (instead of 32) took 4.2 s of the driver's CPU instead of 7.5 s (docs/performance.md)."""
    per = -(-runs // (8 * max(1, workers)))
    return min(128, max(32, -(-per // LANES) * LANES))


def tail_split(chunks: list[tuple[int, int]], workers: int) -> list[tuple[int, int]]:
    """``chunks`` (those left to run) with the last ``2 · workers`` cut into up to four pieces of
    ⌈size/4⌉ runs, rounded up to a multiple of ``LANES``, when there are more than ``4 · workers`` of
    them and more than one worker: the workers then finish within a quarter chunk of each other, where
    one of them would otherwise run a whole last chunk alone. Short studies, and one worker, keep their
    chunks (and so their parts)."""
    k = 2 * workers
    if workers < 2 or len(chunks) <= 2 * k:
        return chunks
    out = chunks[:-k]
    for a, b in chunks[-k:]:
        step = -(-(b - a + 1) // 4)
        step = -(-step // LANES) * LANES
        out += [(s, min(b, s + step - 1)) for s in range(a, b + 1, step)]
    return out


def leftovers(out: Path) -> list[Path]:
    """What a killed process left: the temporary files of ``atomic_path`` (``.<name>.<random>.part``) in
    ``out``, ``runs/``, ``traces/`` and ``figures/``, and the Dask workers' scratch folders (``out/.dask-*``):
    nnadapt's own, never a result."""
    found = []
    for d in (out, out / "runs", out / "traces", out / "figures"):
        if d.is_dir():
            found += [f for f in d.iterdir() if f.name.startswith(".") and f.name.endswith(".part") and f.is_file()]
    if out.is_dir():
        found += [f for f in out.iterdir() if f.name.startswith(".dask-") and f.is_dir()]
    return found


def remove_leftovers(out: Path) -> None:
    for f in leftovers(out):
        if f.is_dir():
            shutil.rmtree(f, ignore_errors=True)
        else:
            f.unlink(missing_ok=True)


def read_meta(out: Path, meta: Path) -> tuple[dict | None, bool]:
    """After checking that ``out`` can be written: the identity file ``meta`` of what ``out`` holds (None if
    none) and whether ``out`` holds other files instead (a killed run's temporary files do not count)."""
    check_writable(out)
    try:
        existing = json.loads(meta.read_text(encoding="utf-8")) if meta.is_file() else None
        stray = set(leftovers(out))
        others = out.is_dir() and any(f not in stray and f.name != LOCK_NAME for f in out.iterdir())
        return existing, others and existing is None
    except (OSError, ValueError) as e:
        raise OutputError(f"cannot read {meta}: {e}") from None


def prepare(out: Path, spec: StudySpec, sch, *, force: bool, say: Callable[[str], None] = print) -> list[tuple[int, int]]:
    """Makes ``out`` ready (its lock held by the caller): refuses a folder of another study (unless
    ``force``, which removes nnadapt's files there), removes stray temporary files, sets aside the parts
    that are not this study's (:func:`check_parts`), writes ``study.json``. Returns the done ranges."""
    runs_dir = out / "runs"
    meta = out / "study.json"
    existing, foreign = read_meta(out, meta)
    if existing is not None and not isinstance(existing, dict):
        if not force:
            raise StudyRefused(f"{meta}: not a study's identity file (expected a JSON object); "
                               "use another folder, or --force to replace its results")
        existing = {}
    if existing is not None and existing.get("digest") != spec.digest() and not force:
        raise StudyRefused(f"--out {out}: holds a different study ({existing.get('study_file')}, {existing.get('runs')} runs); "
                           "use another folder, or --force to replace its results")
    if foreign and not force:
        raise StudyRefused(f"--out {out}: folder is not empty and holds no study (use --force to write into it)")
    try:
        if force and (existing is None or existing.get("digest") != spec.digest()):
            for d in (runs_dir, out / SET_ASIDE):
                for a, b in done_ranges(d):
                    (d / f"part-{a:08d}-{b:08d}.parquet").unlink()
            if (out / "traces").is_dir():
                for f in (out / "traces").glob("run-*.parquet"):
                    f.unlink()
            for name in STUDY_FILES:
                (out / name).unlink(missing_ok=True)
        remove_leftovers(out)
        moved = check_parts(runs_dir, sch, out / SET_ASIDE)
    except OSError as e:
        raise OutputError(f"cannot write {out}: {e.strerror or e}") from None
    for name, why in moved:
        say(f"{runs_dir / name}: {why}; set aside in {out / SET_ASIDE} and its runs run again")
    done = done_ranges(runs_dir)
    write_text(meta, json.dumps({"study_file": spec.source, "digest": spec.digest(), "runs": spec.runs,
                                 "chunk": spec.chunk, "nnadapt": __version__, "identity": spec.identity()},
                                indent=1) + "\n")
    (runs_dir).mkdir(parents=True, exist_ok=True)
    return done


def check_parts(runs_dir: Path, sch, aside: Path) -> list[tuple[str, str]]:
    """Deletes the parts that do not read back whole (cut short by a crash of the machine, or damaged:
    nothing in them can be trusted) and moves to ``aside`` those of another identity or schema and those
    overlapping a part before them (two writers): every run_id then comes from one part of this study.
    Returns ``(part name, why)`` of each part moved or deleted."""
    import pyarrow.parquet as pq

    want = sch.metadata[IDENTITY_KEY]
    out: list[tuple[str, str]] = []
    covered = -1
    for a, b in done_ranges(runs_dir):
        part = runs_dir / f"part-{a:08d}-{b:08d}.parquet"
        try:
            meta = pq.read_metadata(part)
            got = pq.read_schema(part)
        except Exception:  # noqa: BLE001 - pyarrow's errors for unreadable files are of several kinds
            part.unlink()
            out.append((part.name, "does not read back whole (damaged); deleted"))
            continue
        why = None
        if meta.num_rows != b - a + 1:
            why = f"holds {meta.num_rows} rows for {b - a + 1} runs"
        elif (got.metadata or {}).get(IDENTITY_KEY) != want:
            why = "was written by another study or nnadapt version"
        elif not got.remove_metadata().equals(sch.remove_metadata()):
            why = "has other columns than this study's"
        elif a <= covered:
            why = f"overlaps the runs of another part (up to {covered})"
        if why is None:
            covered = b
            continue
        aside.mkdir(parents=True, exist_ok=True)
        dest, k = aside / part.name, 1
        while dest.exists():
            dest, k = aside / f"{part.stem}.{k}.parquet", k + 1
        os.replace(part, dest)
        out.append((part.name, why))
    return out


def write_part(runs_dir: Path, cols: dict[str, list], schema) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    first, last = cols["run_id"][0], cols["run_id"][-1]
    path = runs_dir / f"part-{first:08d}-{last:08d}.parquet"
    table = pa.table({f.name: pa.array(cols[f.name], type=f.type) for f in schema}, schema=schema)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def load_runs(out: Path, runs: int | None = None):
    """The study's dataset as one pyarrow Table sorted by run_id (the first ``runs`` run_ids if given)."""
    import pyarrow.compute as pc
    import pyarrow.dataset as ds

    runs_dir = Path(out) / "runs"
    parts = [runs_dir / f"part-{a:08d}-{b:08d}.parquet" for a, b in done_ranges(runs_dir)]
    if not parts:
        raise OutputError(f"{runs_dir}: no results")
    # One dataset over the parts, read on several threads: 0.43 s for 412 parts where reading them one by
    # one took 0.83–0.97 s (docs/performance.md).
    table = ds.dataset([str(p) for p in parts], format="parquet").to_table()
    if runs is not None:
        table = table.filter(pc.less(table["run_id"], runs))
    return table.sort_by("run_id")


# --- progress --------------------------------------------------------------


@dataclass
class Tally:
    total: int
    done: int = 0
    failed: int = 0
    started: float = 0.0
    at_start: int = 0

    def eta(self) -> float | None:
        ran = self.done - self.at_start
        if ran <= 0:
            return None
        return (time.perf_counter() - self.started) / ran * (self.total - self.done)


@dataclass
class Progress:
    """A rich bar (runs done, failures, ETA) on a terminal; a plain line every ``every`` seconds otherwise."""

    tally: Tally
    label: str
    unit: str = "runs"
    stream: object = None
    every: float = 10.0

    def __enter__(self) -> "Progress":
        self.stream = self.stream or sys.stderr
        self._last = 0.0
        self._bar = None
        if self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeRemainingColumn

            self._bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("[red]{task.fields[failed]} failed"), TimeRemainingColumn(),
                            console=Console(file=self.stream), transient=False)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.label, total=self.tally.total, completed=self.tally.done,
                                            failed=self.tally.failed)
        else:
            self.line(force=True)
        return self

    def update(self) -> None:
        interrupts.check()  # a Ctrl-C that Python swallowed stops the loop here
        if self._bar is not None:
            self._bar.update(self._task, completed=self.tally.done, failed=self.tally.failed)
        else:
            self.line()

    def line(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last < self.every:
            return
        self._last = now
        t = self.tally
        eta = t.eta()
        eta_s = f", ETA {eta:.0f} s" if eta is not None and t.done < t.total else ""
        print(f"{self.label}: {t.done}/{t.total} {self.unit} done, {t.failed} failed{eta_s}", file=self.stream, flush=True)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
        elif exc[0] is None:
            self.line(force=True)


# --- the study -------------------------------------------------------------


#: Set while a study runs: what an interrupted command says was saved.
STATE: dict[str, object] = {}
#: The last study's phases [s]: cluster start, runs (first task submitted to last part written), report.
TIMINGS: dict[str, float] = {}


def run_study(spec: StudySpec, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              force: bool = False, progress: Callable[[Tally], Progress] | None = None,
              say: Callable[[str], None] = print) -> int:
    """Runs (or continues) the study into ``out``; writes the dataset, ``summary.json``, figures and
    ``study.html``. Returns 0, or 1 if a run failed (each failed run is a row with its status and message)."""
    sch, metrics = schema(spec)
    check_writable(out)  # before the lock makes the folder
    with folder_lock(out):  # one driver per folder: two would both run the missing run_ids
        return _run_locked(spec, out, sch, metrics, scheduler=scheduler, workers=workers, force=force,
                           progress=progress, say=say)


def _run_locked(spec: StudySpec, out: Path, sch, metrics, *, scheduler, workers, force, progress, say) -> int:
    from nnadapt.studies import study_report

    done = prepare(out, spec, sch, force=force, say=say)
    left = todo_chunks(spec.runs, spec.runs, done)  # the run_id ranges no part holds
    ndone = spec.runs - sum(b - a + 1 for a, b in left)
    # Parquet rows are ≈ 8 bytes per column, traces ≈ 9 bytes per value; refuse a study the disk cannot hold.
    per_run = len(sch) * 10 + (trace_bytes(spec) if spec.trace else 0)
    ensure_space(out, (spec.runs - ndone) * per_run + 1e6)
    runs_dir = out / "runs"
    tally = Tally(spec.runs, done=ndone, started=time.perf_counter(), at_start=ndone)
    STATE["what"] = lambda: f"{tally.done} of {tally.total} runs are saved in {runs_dir}"
    if ndone:
        tally.failed = _failed_so_far(out, spec.runs)
        say(f"{out}: {ndone} of {spec.runs} runs already done; running the other {spec.runs - ndone}")
    lost: list[str] = []
    TIMINGS.clear()
    importer = None
    try:
        if left:
            t0 = time.perf_counter()
            with cluster(scheduler, workers, out, task_modules=(__name__,)) as client, (progress or _default_progress)(tally) as bar:
                t1 = time.perf_counter()
                TIMINGS["cluster_start_s"] = t1 - t0
                importer = _import_report_in_background()
                payload = (spec, metrics, out.resolve())
                n = nworkers(client)
                todo = todo_chunks(spec.runs, spec.chunk or auto_chunk(spec.runs - ndone, n), done)
                for (a, b), cols in bounded_map(client, run_chunk, payload, tail_split(todo, n), in_flight=2 * n):
                    if isinstance(cols, Exception):
                        lost.append(f"runs {a}-{b}: {type(cols).__name__}: {cols}")
                        continue
                    write_part(runs_dir, cols, sch)
                    tally.done += b - a + 1
                    tally.failed += sum(s != "ok" for s in cols["status"])
                    bar.update()
                TIMINGS["runs_s"] = time.perf_counter() - t1
        if lost:
            STATE.clear()
            for line in lost[:5]:
                print(f"nnadapt: task lost: {line}", file=sys.stderr)
            say(f"{len(lost)} chunk(s) could not be run (the cluster lost them); rerun the same command to run them")
            return 1
        table = load_runs(out, spec.runs)
        ids = table["run_id"].to_pylist()
        if ids != list(range(spec.runs)):
            raise OutputError(f"{runs_dir}: the dataset holds {len(ids)} rows for {spec.runs} runs "
                              "(rerun the same command: it sets aside what is not this study's and runs the rest)")
        STATE.clear()
        t2 = time.perf_counter()
        if importer is not None:
            importer.join()
        summary = study_report.write(out, spec, table)
        TIMINGS["report_s"] = time.perf_counter() - t2
        say(f"{spec.runs} runs ({summary['failed']} failed) -> {runs_dir} ; report {out / 'study.html'}")
        return 0 if summary["failed"] == 0 else 1
    finally:
        if importer is not None:
            importer.join()  # never stopped mid-import (see _import_report_in_background)


def _import_report_in_background():
    """Starts importing matplotlib (≈ 0.5 s) while the runs go on and the driver mostly waits, rather
    than after them (during the cluster's start it would slow that by as much). Returns the thread,
    which the caller joins before the report (a failed import is raised there, by the report's own) and
    on every way out (an interpreter stopped in the middle of matplotlib's first import, which builds
    its font cache, would leave that cache's lock file behind)."""
    import threading

    from nnadapt.report import plots

    def imp() -> None:
        try:
            plots.pyplot()
        except Exception:  # noqa: BLE001 -- the report imports it again and says what is missing
            pass

    t = threading.Thread(target=imp, name="nnadapt-import-matplotlib", daemon=True)
    t.start()
    return t


def trace_bytes(spec: StudySpec) -> float:
    """The largest base's trace in Parquet: ≈ 9 bytes per value."""
    worst = 0.0
    for b in spec.bases:
        sim = b.to_dict()["sim"]
        rows = sim["horizon"] / sim.get("control_period", sim["dt"]) / sim["trace_every"] + 1
        worst = max(worst, rows * (6 * b.nq + 8) * 9)
    return worst


def _failed_so_far(out: Path, runs: int) -> int:
    t = load_runs(out, runs)
    return sum(s != "ok" for s in t["status"].to_pylist())


def _default_progress(tally: Tally) -> Progress:
    return Progress(tally, "study")
