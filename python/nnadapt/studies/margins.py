"""``nnadapt margins``: how far each controller survives along each axis (docs/robustness.md).

A margins file names base scenarios, controllers, criteria (metric bounds)
and axes (a scenario key path, or several set together, from ``from``
towards ``to``). For every scenario × controller × axis the margin is the
value farthest from ``from`` at which every criterion holds: a coarse scan of
``scan`` evenly spaced values first (which also says whether the axis is
monotone: no pass after the first failure), then bisection between the last
value that held and the first that failed, to the axis' ``tolerance`` (1 on an
integer axis). A run that stops (diverges) fails every criterion. Each value
runs with the scenario's own ``seed``: one noise realisation along the axis.

Runs go to Dask in rounds (every pending scan value, then one bisection step
of every axis at a time). Each finished task's runs are written whole to
``DIR/points/part-*.json``; a rerun of the same file on the same ``DIR``
reads them and runs only what is missing, so a killed driver loses at most
the tasks in flight, and the margins come out the same.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from nnadapt import __version__
from nnadapt.compare import CONTROLLERS, for_controller
from nnadapt.exceptions import ConfigError, OutputError
from nnadapt.inputs import read_text
from nnadapt.locks import folder_lock
from nnadapt.output import check_writable, write_text
from nnadapt.scenario import Scenario, toml_literal
from nnadapt.studies.dask_runner import bounded_map, cluster, nworkers, run_batch
from nnadapt.studies.spec import MAX_RUNS, Table, apply, fail, lookup_element, read_head
from nnadapt.studies.study import Progress, StudyRefused, Tally, read_meta, remove_leftovers

OWN = "own"
#: What nnadapt writes in a margins folder: what ``--force`` removes (with ``points/``), and nothing else.
MARGINS_FILES = ("margins.json", "margins.csv", "margins.md", "margins.html", "summary.json")
PART = re.compile(r"^part-(\d{6})\.json$")
#: Points of each run's error kept for the report's figures.
SERIES_POINTS = 100


@dataclass(frozen=True)
class Criterion:
    """``metric`` (its worst joint, or one joint as ``name_j``) ``<= max`` or ``>= min``; ``relative``: the
    metric divided, joint by joint, by its value at the axis' ``from`` (0/0 = 1), so that the bound reads
    "at most ``max`` times this controller's own value without the effect"."""

    metric: str
    max: float | None = None
    min: float | None = None
    relative: bool = False

    def __str__(self) -> str:
        bound = f"<= {self.max:g}" if self.max is not None else f">= {self.min:g}"
        return f"{self.metric} {bound}{' × its value at from' if self.relative else ''}"

    def _joints(self, metrics: dict) -> np.ndarray | None:
        name, j = self.metric, None
        if name not in metrics:
            m = re.fullmatch(r"(.+)_(\d+)", name)
            if m and m.group(1) in metrics:
                name, j = m.group(1), int(m.group(2)) - 1
        v = metrics.get(name)
        if v is None:
            return None
        a = np.atleast_1d(np.asarray(v, dtype=float))
        return a[j:j + 1] if j is not None else a

    def value(self, metrics: dict, ref: dict | None = None) -> float:
        """The worst value over joints (relative: of the ratios to ``ref``'s); NaN where the run has none."""
        a = self._joints(metrics)
        if a is None or a.size == 0:
            return math.nan
        if self.relative:
            r = self._joints(ref or {})
            if r is None or r.size != a.size:
                return math.nan
            with np.errstate(divide="ignore", invalid="ignore"):
                a = np.where((a == 0) & (r == 0), 1.0, a / r)
        return float(a.max() if self.max is not None else a.min())

    def holds(self, metrics: dict, ref: dict | None = None) -> bool:
        v = self.value(metrics, ref)
        return bool(v <= self.max) if self.max is not None else bool(v >= self.min)


def judge(spec: "MarginsSpec", row: dict, ref: dict | None) -> str | None:
    """The first criterion a run fails (its status if it did not finish), or None; ``ref``: the run at ``from``."""
    if row["status"] != "ok":
        return f"{row['status']}: {row['message']}"
    ref_metrics = ref["metrics"] if ref and ref["status"] == "ok" else None
    return next((str(c) for c in spec.criteria if not c.holds(row["metrics"], ref_metrics)), None)


@dataclass(frozen=True)
class Axis:
    keys: tuple[str, ...]
    start: float
    stop: float
    integer: bool = False
    op: str = "set"  # "scale": each key's base value × the axis value
    tolerance: float = 1.0
    sets: tuple[str, ...] = ()  # this axis' own overrides, applied before its value

    @property
    def name(self) -> str:
        return self.keys[0] if len(self.keys) == 1 else f"{self.keys[0]} (+{len(self.keys) - 1})"

    def value(self, x: float) -> float | int:
        return int(round(x)) if self.integer else float(x)

    def scan(self, n: int) -> list:
        return list(dict.fromkeys(self.value(self.start + (self.stop - self.start) * k / (n - 1)) for k in range(n)))

    def mid(self, lo, hi):
        """A value strictly between lo and hi, or None once they are within the tolerance."""
        if self.integer:
            return None if abs(hi - lo) <= 1 else lo + (hi - lo) // 2 if hi > lo else lo - (lo - hi) // 2
        return None if abs(hi - lo) <= self.tolerance else 0.5 * (lo + hi)


@dataclass
class MarginsSpec:
    source: str
    bases: list[Scenario]
    texts: list[str]
    controllers: list[str]
    criteria: list[Criterion]
    axes: list[Axis]
    scan: int = 5
    chunk: int = 2
    sets: list[str] = field(default_factory=list)
    description: str = ""

    def cases(self) -> list[tuple[int, str, int]]:
        """(base index, controller, axis index) of every margin, base-major."""
        return [(b, c, a) for b in range(len(self.bases)) for c in self.controllers for a in range(len(self.axes))]

    def controlled(self, b: int, controller: str) -> Scenario:
        base = self.bases[b]
        return base if controller == OWN else for_controller(base, controller)

    def scenario(self, case: tuple[int, str, int], x) -> Scenario:
        """The run of ``case`` at axis value ``x``."""
        b, c, a = case
        ax = self.axes[a]
        sc = self.controlled(b, c).with_overrides(ax.sets)
        if ax.op == "set":
            sets = [f"{k}={toml_literal(x)}" for k in ax.keys]
        else:
            d = sc.to_dict()
            sets = apply(d, {k: (np.asarray(lookup_element(d, k), dtype=float) * x).tolist() for k in ax.keys})
        if any(k.startswith("actuators.torque_limit") for k in ax.keys):
            # A margin on the limit is where the saturated loop stops meeting the criteria: run it saturated.
            sets.append("actuators.check_reference=false")
        label = self.bases[b].name if c == OWN else f"{self.bases[b].name}-{c}"
        return sc.with_overrides(sets).with_name(f"{label}-{a}")

    def identity(self) -> dict:
        """What decides the runs (not ``chunk``); the nnadapt version too: another version's runs are not reused."""
        return {"nnadapt": __version__, "bases": [[t, list(self.sets)] for t in self.texts], "controllers": self.controllers,
                "criteria": [c.__dict__ for c in self.criteria], "axes": [a.__dict__ for a in self.axes], "scan": self.scan}

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()


def point_id(case: tuple[int, str, int], x) -> str:
    return json.dumps([case[0], case[1], case[2], x])


def _axis(raw: Any, source: str, where: str) -> Axis:
    t = Table(raw, source, where)
    keys = t.take("key", (str, list), what="a scenario key path or a list of them")
    keys = (keys,) if isinstance(keys, str) else tuple(keys)
    if not keys or not all(isinstance(k, str) and k for k in keys):
        raise fail(source, t.at("key"), "expected a scenario key path or a non-empty list of them")
    start, stop = t.number("from"), t.number("to")
    if start == stop:
        raise fail(source, t.at("to"), f"expected a value other than from = {start:g}")
    integer = t.take("integer", bool, False)
    if integer and not (start.is_integer() and stop.is_integer()):
        raise fail(source, t.at("from"), "expected whole numbers for an integer axis")
    op = t.choice("op", ("set", "scale"), "set")
    tol = t.number("tolerance", abs(stop - start) / 100, positive=True)
    if integer:
        tol = 1.0
    sets = t.take("set", list, [])
    if not all(isinstance(x, str) for x in sets):
        raise fail(source, t.at("set"), "expected a list of \"key.path=value\" strings")
    t.done()
    return Axis(keys, start, stop, integer, op, tol, tuple(sets))


def _criterion(raw: Any, source: str, where: str) -> Criterion:
    t = Table(raw, source, where)
    metric = t.take("metric", str, what="a metric name, e.g. \"rms_e_last5\" (its worst joint) or \"rms_e_last5_2\"")
    hi, lo = t.number("max", None), t.number("min", None)
    if (hi is None) == (lo is None):
        raise fail(source, where, "expected exactly one of `max` or `min`")
    relative = t.take("relative", bool, False)
    t.done()
    return Criterion(metric, hi, lo, relative)


def load_margins_spec(path: str | Path) -> MarginsSpec:
    """Reads and checks a margins file (docs/robustness.md).

    Raises:
        SpecError: a bad margins file (file, key path, what was expected);
        ScenarioError: a bad base scenario or override.
    """
    source, top, head, bases, sets = read_head(path, "margins")
    top.done()
    ctrls = head.take("controllers", list, [OWN])
    for i, c in enumerate(ctrls):
        if c != OWN and c not in CONTROLLERS:
            raise fail(source, f"margins.controllers[{i}]", f"expected one of {', '.join(CONTROLLERS)} or \"own\", got {c!r}")
    crit_raw, axes_raw = head.take("criteria", list, []), head.take("axis", list, [])
    scan = head.integer("scan", 5, minimum=2, maximum=1000)
    chunk = head.integer("chunk", 2, minimum=1, maximum=MAX_RUNS)
    description = head.take("description", str, "")
    head.done()  # an unknown key (a typo of `axis`, say) before "required"
    crit = [_criterion(c, source, f"margins.criteria[{i}]") for i, c in enumerate(crit_raw)]
    if not crit:
        raise fail(source, "margins.criteria", "expected at least one criterion, e.g. criteria = [{ metric = \"rms_e_last5\", max = 0.02 }]")
    axes = [_axis(a, source, f"margins.axis[{i}]") for i, a in enumerate(axes_raw)]
    if not axes:
        raise fail(source, "margins.axis", "expected at least one [[margins.axis]] table (key, from, to)")
    spec = MarginsSpec(source=source, bases=bases, texts=[read_text(b.source) for b in bases], controllers=list(dict.fromkeys(ctrls)),
                       criteria=crit, axes=axes, scan=scan, chunk=chunk, sets=list(sets), description=description)
    # Every axis' two ends make valid scenarios and every criterion names a metric, before anything runs.
    from nnadapt.api import simulate

    for b in range(len(bases)):
        for c in spec.controllers:
            for a, ax in enumerate(axes):
                for x in (ax.value(ax.start), ax.value(ax.stop)):
                    try:
                        spec.scenario((b, c, a), x).check()
                    except ConfigError as e:  # the base file's message, within this file's axis
                        raise fail(source, f"margins.axis[{a}]", f"at {ax.keys[0]} = {x}: {e}") from None
                    except (KeyError, IndexError, TypeError, ValueError) as e:
                        raise fail(source, f"margins.axis[{a}].key", f"{list(ax.keys)} cannot be scaled: not a number or "
                                   f"list of numbers of the base scenario ({type(e).__name__}: {e})") from None
            sim = spec.controlled(b, c).to_dict()["sim"]
            period = sim.get("control_period", sim["dt"])
            probe = simulate(spec.controlled(b, c).set(sim__horizon=5 * period), trace=False).metrics
            for i, cr in enumerate(crit):
                if math.isnan(cr.value(probe, probe)):
                    raise fail(source, f"margins.criteria[{i}].metric", f"{cr.metric!r} is not a metric of the runs "
                               f"(they report {', '.join(sorted(k for k in probe if k != 'controller'))})")
    return spec


# --- the runs (on workers) ---------------------------------------------------


def evaluate(spec: MarginsSpec, points: list[tuple[tuple[int, str, int], Any]]) -> list[dict]:
    """One task: runs each point (on one thread) and returns its status, the criteria's metrics (per joint, as
    named) and the run's worst-joint |e| at SERIES_POINTS times. Whether the criteria hold is judged by the
    driver (:func:`judge`: a relative criterion needs the run at ``from``)."""
    scenarios = []
    for case, x in points:
        try:
            scenarios.append(spec.scenario(case, x))
        except Exception as e:  # noqa: BLE001 -- a value the schema refuses fails this point, not the margins
            scenarios.append(e)
    outs, wall = run_batch(scenarios, trace=True)
    rows = []
    for (case, x), (status, message, res) in zip(points, outs):
        row = {"id": point_id(case, x), "status": status, "message": message, "wall_s": wall / len(points),
               "metrics": {}, "t": [], "e": []}
        if res is not None:
            names = {c.metric: c._joints(res.metrics) for c in spec.criteria}
            row["metrics"] = {k: v.tolist() for k, v in names.items() if v is not None}
            tr = res.trace
            e = np.max(np.abs(np.column_stack([tr[f"q_ref{i}"] - tr[f"q{i}"] for i in range(1, res.scenario.nq + 1)])), axis=1)
            idx = np.linspace(0, len(e) - 1, min(SERIES_POINTS, len(e))).astype(int)
            row["t"], row["e"] = np.asarray(tr["t"])[idx].tolist(), e[idx].tolist()
        rows.append(row)
    return rows


# --- the search ------------------------------------------------------------------


@dataclass
class Search:
    """One margin's search: the scan, then bisection."""

    axis: Axis
    scan: list
    lo: Any = None  # the farthest value known to hold
    hi: Any = None  # the nearest value known to fail
    monotone: bool = True
    verdict: str = ""  # "" while searching; then "margin", "holds to the end", "fails at from"

    def wanted(self, get: Callable[[Any], dict | None]) -> list:
        """The values this search needs next (none once done), advancing it over the runs ``get`` finds."""
        while not self.verdict:
            if self.lo is None and self.hi is None:
                rows = [get(x) for x in self.scan]
                missing = [x for x, r in zip(self.scan, rows) if r is None]
                if missing:
                    return missing
                ok = [r["ok"] for r in rows]
                if not ok[0]:
                    self.verdict, self.hi, self.monotone = "fails at from", self.scan[0], not any(ok)
                elif all(ok):
                    self.verdict, self.lo = "holds to the end", self.scan[-1]
                else:
                    i = ok.index(False)
                    self.lo, self.hi, self.monotone = self.scan[i - 1], self.scan[i], not any(ok[i:])
                continue
            mid = self.axis.mid(self.lo, self.hi)
            if mid is None:
                self.verdict = "margin"
                continue
            r = get(mid)
            if r is None:
                return [mid]
            if r["ok"]:
                self.lo = mid
            else:
                self.hi = mid
        return []


def judged(spec: MarginsSpec, have: dict[str, dict], case: tuple, x) -> dict | None:
    """The run of ``case`` at ``x`` with ``failed`` (the first criterion it fails) and ``ok`` set; None if not run."""
    row = have.get(point_id(case, x))
    if row is not None:
        ax = spec.axes[case[2]]
        row["failed"] = judge(spec, row, have.get(point_id(case, ax.value(ax.start))))
        row["ok"] = row["failed"] is None
    return row


def search(spec: MarginsSpec, have: dict[str, dict], run: Callable[[list], None]) -> dict[tuple, Search]:
    """Every case's search to its end: ``run(points)`` evaluates the points asked for (into ``have``), round by
    round: all scans at once, then one bisection step of every case at a time."""
    searches = {case: Search(spec.axes[case[2]], spec.axes[case[2]].scan(spec.scan)) for case in spec.cases()}
    while True:
        need = [(case, x) for case, s in searches.items() for x in s.wanted(lambda x, case=case: judged(spec, have, case, x))]
        if not need:
            return searches
        run(need)


# --- the folder ------------------------------------------------------------------


def read_points(points_dir: Path, say: Callable[[str], None]) -> tuple[dict[str, dict], int]:
    """Every point of the parts in ``points_dir`` by id, and the next part's number. A part that does not read
    back whole (a crash of the machine mid-write: atomic writes leave none otherwise) is deleted."""
    have: dict[str, dict] = {}
    last = -1
    if points_dir.is_dir():
        for f in sorted(points_dir.iterdir()):
            m = PART.match(f.name)
            if not (m and f.is_file()):
                continue
            last = max(last, int(m.group(1)))
            try:
                for row in json.loads(f.read_text(encoding="utf-8")):
                    have[row["id"]] = row
            except (OSError, ValueError, KeyError, TypeError):
                f.unlink(missing_ok=True)
                say(f"{f}: does not read back whole (damaged); deleted and its points run again")
    return have, last + 1


def prepare(out: Path, spec: MarginsSpec, *, force: bool) -> None:
    """Refuses a folder of other margins or other files (unless ``force``: then nnadapt's files there go),
    removes a killed run's temporary files, writes ``margins.json``."""
    meta = out / "margins.json"
    existing, foreign = read_meta(out, meta)
    same = isinstance(existing, dict) and existing.get("digest") == spec.digest()
    if existing is not None and not same and not force:
        what = existing.get("margins_file") if isinstance(existing, dict) else "an unreadable margins.json"
        raise StudyRefused(f"--out {out}: holds other margins ({what}); use another folder, or --force to replace them")
    if foreign and not force:
        raise StudyRefused(f"--out {out}: folder is not empty and holds no margins (use --force to write into it)")
    try:
        if force and not same:
            shutil.rmtree(out / "points", ignore_errors=True)
            for name in MARGINS_FILES:
                (out / name).unlink(missing_ok=True)
        remove_leftovers(out)
        for f in (out / "points").glob(".*.part") if (out / "points").is_dir() else []:  # atomic writes' temporaries
            f.unlink(missing_ok=True)
    except OSError as e:
        raise OutputError(f"cannot write {out}: {e.strerror or e}") from None
    write_text(meta, json.dumps({"margins_file": spec.source, "digest": spec.digest(), "nnadapt": __version__,
                                 "identity": spec.identity()}, indent=1) + "\n")
    (out / "points").mkdir(parents=True, exist_ok=True)


def run_margins(spec: MarginsSpec, out: Path, *, scheduler: str | None = None, workers: int | None = None,
                force: bool = False, say: Callable[[str], None] = print) -> int:
    """Finds (or goes on finding) every margin into ``out``; writes ``margins.csv``, ``margins.md``,
    ``margins.html`` and ``summary.json``. Returns 0, or 1 if the cluster lost tasks (rerun to finish)."""
    from nnadapt.studies import margins_report, study

    check_writable(out)
    with folder_lock(out):
        prepare(out, spec, force=force)
        points_dir = out / "points"
        have, seq = read_points(points_dir, say)
        if have:
            say(f"{out}: {len(have)} runs already done; going on from them")
        lost: list[str] = []
        tally = Tally(0, started=time.perf_counter())
        study.STATE["what"] = lambda: f"{len(have)} runs are saved in {points_dir}"
        with contextlib.ExitStack() as stack:
            started: list = []  # the client and the progress bar, once a run is needed (none when all are saved)

            def run(need: list) -> None:
                nonlocal seq
                if not started:
                    started.append(stack.enter_context(cluster(scheduler, workers, out, task_modules=(__name__,))))
                    started.append(stack.enter_context(Progress(tally, "margins")))
                client, bar = started
                tally.total += len(need)
                chunks = [need[i:i + spec.chunk] for i in range(0, len(need), spec.chunk)]
                for job, rows in bounded_map(client, evaluate, spec, chunks, in_flight=2 * nworkers(client)):
                    if isinstance(rows, Exception):
                        lost.append(f"{len(job)} runs: {type(rows).__name__}: {rows}")
                        continue
                    write_text(points_dir / f"part-{seq:06d}.json", json.dumps(rows) + "\n")
                    seq += 1
                    for r in rows:
                        have[r["id"]] = r
                    tally.done += len(rows)
                    tally.failed += sum(r["status"] != "ok" for r in rows)  # runs that stopped
                    bar.update()
                if lost:
                    raise _Lost()

            try:
                searches = search(spec, have, run)
            except _Lost:
                searches = None
        study.STATE.clear()
        if searches is None:
            for line in lost[:5]:
                say(f"nnadapt: task lost: {line}")
            say(f"{len(lost)} task(s) could not be run (the cluster lost them); rerun the same command to go on")
            return 1
        points: dict[tuple, dict] = {}
        for k in have:
            b, c, a, x = json.loads(k)
            points.setdefault((b, c, a), {})[x] = judged(spec, have, (b, c, a), x)
        rows = margins_report.write(out, spec, searches, points)
        say(f"{len(rows)} margins from {len(have)} runs -> {out / 'margins.csv'} ; report {out / 'margins.html'}")
        return 0


class _Lost(Exception):
    """Tasks lost: the search stops where it is (what finished is saved)."""


def load_table(out: str | Path):
    """The margins of a finished ``nnadapt margins`` folder as a pyarrow Table (the columns of ``margins.csv``)."""
    import pyarrow as pa

    from nnadapt.studies.margins_report import COLUMNS

    path = Path(out) / "summary.json"
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))["rows"]
    except FileNotFoundError:
        raise OutputError(f"{path}: no margins here (nnadapt margins FILE --out {out} writes them)") from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise OutputError(f"{path}: not a margins summary ({e})") from None
    types = {"margin": pa.float64(), "first_failing": pa.float64(), "monotone": pa.bool_(), "from": pa.float64(),
             "to": pa.float64(), "tolerance": pa.float64(), "runs": pa.int64()}
    return pa.table({c: pa.array([r[c] for r in rows], type=types.get(c, pa.string())) for c in COLUMNS})
