"""``nnadapt tune``: a controller's settings searched by Optuna, trials evaluated on Dask (docs/studies.md).

A tune file names the scenarios every trial runs, the parameters (any
scenario key path, element keys allowed, one value tied to several keys),
one or two objectives and the constraints, each a metric reduced to its
worst value over joints and the named scenarios. The Optuna storage is
``DIR/optuna.sqlite3``: a rerun on the same ``DIR`` resumes the study (a
trial a killed driver left running is marked failed and asked again). The
best feasible trial is written as scenario files, ``DIR/best/<name>.toml``:
each scenario's own file with its ``[controller]`` table replaced.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nnadapt import __version__
from nnadapt.studies.dask_runner import bounded_map, cluster, nworkers, run_batch
from nnadapt.exceptions import ConfigError
from nnadapt.inputs import read_text
from nnadapt.output import write_text
from nnadapt.scenario import Scenario
from nnadapt.studies.spec import Table, apply, base_value, check_int, fail, read_head

SAMPLERS = ("tpe", "cmaes")
#: Finished trials a tuning may ask for: Optuna keeps every trial in its storage and reads them each ask.
MAX_TRIALS = 10**6
#: The value a failed or missing metric takes (an objective far worse than any run, a constraint far violated).
PENALTY = 1e6


@dataclass(frozen=True)
class Param:
    name: str
    keys: tuple[str, ...]
    low: float
    high: float
    log: bool = False
    times: str | None = None  # the value is this draw × the value of another parameter


@dataclass(frozen=True)
class Measure:
    """A metric's worst value (max, or min for ``min`` constraints) over joints and scenarios."""

    name: str
    metric: str
    scenarios: tuple[str, ...]
    max: float | None = None  # constraints: value <= max
    min: float | None = None  # constraints: value >= min
    relative_to: str | None = None  # the metric divided, joint by joint, by its value in this scenario


@dataclass
class TuneSpec:
    source: str
    bases: list[Scenario]
    texts: list[str]
    params: list[Param]
    objectives: list[Measure]
    constraints: list[Measure]
    trials: int
    sets: list[str] = field(default_factory=list)
    seed: int = 0
    sampler: str = "tpe"
    description: str = ""
    margin: float = 0.0  # the chosen trial keeps this fraction of every `max` bound to spare, if any trial does
    _base_dicts: list[dict] = field(default_factory=list, repr=False)

    def identity(self) -> dict:
        return {"bases": [[t, list(self.sets)] for t in self.texts], "params": [p.__dict__ for p in self.params],
                "objectives": [m.__dict__ for m in self.objectives], "constraints": [m.__dict__ for m in self.constraints],
                "seed": self.seed, "sampler": self.sampler}

    def digest(self) -> str:
        import hashlib

        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True, default=list).encode()).hexdigest()

    def values(self, draws: dict[str, float]) -> dict[str, float]:
        """Each parameter's value from the sampler's draws (``times`` applied)."""
        out: dict[str, float] = {}
        for p in self.params:
            out[p.name] = draws[p.name] * (out[p.times] if p.times else 1.0)
        return out

    def scenarios(self, values: dict[str, float]) -> list[Scenario | Exception]:
        out: list[Scenario | Exception] = []
        for b, d in zip(self.bases, self._base_dicts):
            sets = {k: values[p.name] for p in self.params for k in p.keys}
            try:
                out.append(b.with_overrides(apply(d, sets)))
            except Exception as e:  # noqa: BLE001 -- a setting the schema refuses makes this trial infeasible
                out.append(e)
        return out


def _measure(raw, source: str, where: str, names: list[str], constraint: bool) -> Measure:
    t = Table(raw, source, where)
    metric = t.take("metric", str, what="a metric name, e.g. \"rms_e_last5\" (docs/scenarios.md)")
    sc = t.take("scenarios", list, list(names))
    unknown = [s for s in sc if s not in names]
    if unknown or not sc:
        raise fail(source, t.at("scenarios"), f"expected a non-empty subset of {', '.join(names)}, got {unknown or sc}")
    lo = t.number("min", None) if constraint else None
    hi = t.number("max", None) if constraint else None
    if constraint and (lo is None) == (hi is None):
        raise fail(source, where, "expected exactly one of `max` (metric <= max) or `min` (metric >= min)")
    rel = t.take("relative_to", str, None)
    if rel is not None and rel not in names:
        raise fail(source, t.at("relative_to"), f"expected one of {', '.join(names)}, got {rel!r}")
    m = Measure(t.take("name", str, metric), metric, tuple(sc), hi, lo, rel)
    t.done()
    return m


def load_tune(path: str | Path, *, trials: int | None = None) -> TuneSpec:
    """Reads and checks a tune file; ``trials`` overrides ``tune.trials``.

    Raises:
        SpecError: a bad tune file (file, key path, what was expected).
    """
    source, top, tt, bases, sets = read_head(path, "tune")
    names = [b.name for b in bases]
    n = trials if trials is not None else tt.integer("trials", minimum=1, maximum=MAX_TRIALS)
    if trials is not None:
        tt.data.pop("trials", None)
        check_int(trials, "--trials", 1, MAX_TRIALS)
    spec = TuneSpec(source=source, bases=bases, texts=[read_text(b.source) for b in bases],
                    params=[], objectives=[], constraints=[], trials=n, sets=list(sets), seed=tt.integer("seed", 0, maximum=2**32 - 1),
                    sampler=tt.choice("sampler", SAMPLERS, "tpe"), description=tt.take("description", str, ""),
                    margin=tt.number("margin", 0.0))
    if not 0.0 <= spec.margin < 1.0:
        raise fail(source, "tune.margin", f"expected a fraction in [0, 1), got {spec.margin:g}")
    tt.done()
    spec._base_dicts = [b.to_dict() for b in bases]
    for i, raw in enumerate(top.take("param", list, what="a list of [[param]] tables")):
        t = Table(raw, source, f"param.{i}")
        name = t.take("name", str, what="a name for the parameter")
        keys = t.take("keys", list, None)
        key = t.take("key", str, None)
        if (keys is None) == (key is None):
            raise fail(source, f"param.{i}", "expected exactly one of `key` or `keys` (a list: one value set on each)")
        keys = [key] if key else keys
        for k in keys:
            for d in spec._base_dicts:
                if np.shape(base_value(d, k, source, f"param.{i}.keys")):
                    raise fail(source, f"param.{i}.keys", f"{k!r} is a list; name one element, e.g. {k}[0]")
        lo, hi = t.number("low"), t.number("high")
        log = t.take("log", bool, False)
        if not hi > lo or (log and lo <= 0):
            raise fail(source, t.at("high"), f"expected low < high{' and low > 0 (log)' if log else ''}, got {lo:g}, {hi:g}")
        times = t.take("times", str, None)
        if times is not None and times not in [p.name for p in spec.params]:
            raise fail(source, t.at("times"), f"expected the name of a parameter above this one, got {times!r}")
        t.done()
        spec.params.append(Param(name, tuple(keys), lo, hi, log, times))
    if not spec.params:
        raise fail(source, "param", "expected at least one [[param]] table")
    spec.objectives = [_measure(r, source, f"objective.{i}", names, False)
                       for i, r in enumerate(top.take("objective", list, what="one or two [[objective]] tables"))]
    if not 1 <= len(spec.objectives) <= 2:
        raise fail(source, "objective", f"expected one or two [[objective]] tables, got {len(spec.objectives)}")
    if spec.sampler == "cmaes" and len(spec.objectives) > 1:
        raise fail(source, "tune.sampler", "\"cmaes\" optimises one objective; use \"tpe\" for two")
    spec.constraints = [_measure(r, source, f"constraint.{i}", names, True) for i, r in enumerate(top.take("constraint", list, []))]
    top.done()
    # The middle of every range must make valid scenarios (catches bad keys before anything runs).
    mid = spec.values({p.name: math.sqrt(p.low * p.high) if p.log else (p.low + p.high) / 2 for p in spec.params})
    for s in spec.scenarios(mid):
        try:
            if isinstance(s, Exception):
                raise s
            s.check()
        except ConfigError as e:
            raise fail(source, "param", f"the middle of every range must make a valid scenario; it gives: {e}") from None
    return spec


# --- a trial ---------------------------------------------------------------


def evaluate_trial(bases_payload, values: tuple[int, dict[str, float]]) -> dict[str, dict]:
    """One task: the trial's scenarios on one thread; per scenario ``{"status", "message", "metrics"}``."""
    spec = bases_payload
    number, vals = values
    outs, _ = run_batch(spec.scenarios(vals))
    return {b.name: {"status": s, "message": m, "metrics": r.metrics_json() if r is not None else None}
            for b, (s, m, r) in zip(spec.bases, outs)}


def reduce(m: Measure, runs: dict[str, dict]) -> float:
    """The worst value of ``m.metric`` (divided by its value in ``m.relative_to``) over joints and scenarios
    (``PENALTY`` if a run failed or it is missing)."""
    worst = -math.inf if m.min is None else math.inf

    def value(name: str):
        r = runs.get(name)
        if r is None or r["status"] != "ok" or r["metrics"].get(m.metric) is None:
            return None
        return np.asarray(r["metrics"][m.metric], dtype=float).ravel()

    for name in m.scenarios:
        v = value(name)
        ref = value(m.relative_to) if m.relative_to else 1.0
        if v is None or ref is None:
            return PENALTY if m.min is None else -PENALTY
        v = v / ref
        worst = max(worst, float(v.max())) if m.min is None else min(worst, float(v.min()))
    return worst


def violation(m: Measure, value: float) -> float:
    """Optuna's constraint value: <= 0 when held."""
    return value - m.max if m.max is not None else m.min - value


# --- the study -------------------------------------------------------------


def _optuna_study(spec: TuneSpec, out: Path):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if spec.sampler == "cmaes":
        sampler = optuna.samplers.CmaEsSampler(seed=spec.seed)
    else:
        sampler = optuna.samplers.TPESampler(seed=spec.seed, multivariate=True, n_startup_trials=20)
    storage = optuna.storages.RDBStorage(f"sqlite:///{out / 'optuna.sqlite3'}")
    return optuna.create_study(study_name="tune", storage=storage, sampler=sampler, load_if_exists=True,
                               directions=["minimize"] * len(spec.objectives))


def run_tune(spec: TuneSpec, out: Path, *, scheduler: str | None = None, workers: int | None = None,
             force: bool = False, say=print) -> int:
    """Runs (or continues) the tuning into ``out``. Returns 0, or 1 if no trial met every constraint."""
    from nnadapt.studies import study as study_mod
    from nnadapt.locks import folder_lock

    study_mod.check_writable(out)  # before the lock makes the folder
    with folder_lock(out):  # one driver per folder: two would each run the trials still missing
        return _run_locked(spec, out, scheduler=scheduler, workers=workers, force=force, say=say)


def _run_locked(spec: TuneSpec, out: Path, *, scheduler, workers, force, say) -> int:
    import optuna

    from nnadapt.studies import study as study_mod
    from nnadapt.studies import tune_report

    meta = out / "tune.json"
    existing, foreign = study_mod.read_meta(out, meta)
    if existing is not None and not isinstance(existing, dict):
        if not force:
            raise study_mod.StudyRefused(f"{meta}: not a tuning's identity file (expected a JSON object); "
                                         "use another folder, or --force to replace its results")
        existing = {}
    if (existing is not None and existing.get("digest") != spec.digest() or foreign) and not force:
        raise study_mod.StudyRefused(f"--out {out}: holds {'a different tuning' if existing else 'other files'}; "
                                     "use another folder, or --force to replace its results")
    if force and (existing is None or existing.get("digest") != spec.digest()):
        (out / "optuna.sqlite3").unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    study_mod.remove_leftovers(out)
    write_text(meta, json.dumps({"tune_file": spec.source, "digest": spec.digest(), "nnadapt": __version__,
                                 "identity": spec.identity()}, indent=1, default=list) + "\n")
    st = _optuna_study(spec, out)
    for t in st.get_trials(states=(optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)):
        st.tell(t.number, state=optuna.trial.TrialState.FAIL)  # left by a killed driver: asked again
    complete = len(st.get_trials(states=(optuna.trial.TrialState.COMPLETE,)))
    todo = max(0, spec.trials - complete)
    if complete:
        say(f"{out}: {complete} trials already done; running {todo} more")
    tally = study_mod.Tally(spec.trials, done=min(complete, spec.trials))
    tally.started, tally.at_start = __import__("time").perf_counter(), tally.done
    study_mod.STATE["what"] = lambda: f"{tally.done} of {tally.total} trials are saved in {out / 'optuna.sqlite3'}"
    if todo:
        asked: dict[int, object] = {}

        def jobs():
            for _ in range(todo):
                trial = st.ask()
                draws = {p.name: trial.suggest_float(p.name, p.low, p.high, log=p.log) for p in spec.params}
                asked[trial.number] = trial
                yield trial.number, spec.values(draws)

        with cluster(scheduler, workers, out, task_modules=(__name__,)) as client, study_mod.Progress(tally, "tune", "trials") as bar:
            for (number, vals), runs in bounded_map(client, evaluate_trial, spec, jobs(), in_flight=nworkers(client)):
                trial = asked.pop(number)
                if isinstance(runs, Exception):  # the cluster lost the task: the trial failed, not the tuning
                    st.tell(trial, state=optuna.trial.TrialState.FAIL)
                    tally.failed += 1
                    continue
                objs = [reduce(m, runs) for m in spec.objectives]
                cons = {m.name: violation(m, reduce(m, runs)) for m in spec.constraints}
                for k, v in cons.items():
                    trial.set_constraint(k, v)
                trial.set_user_attr("values", vals)
                trial.set_user_attr("runs", {n: {"status": r["status"], "message": r["message"]} for n, r in runs.items()})
                trial.set_user_attr("measures", {m.name: reduce(m, runs) for m in [*spec.objectives, *spec.constraints]})
                st.tell(trial, objs)
                tally.done += 1
                tally.failed += sum(r["status"] != "ok" for r in runs.values()) > 0
                bar.update()
    study_mod.STATE.clear()
    summary = tune_report.write(out, spec, st)
    if summary["chosen"] is not None:
        write_best(out / "best", spec, summary["chosen"]["values"])
    best = summary.get("chosen")
    if best is None:
        say(f"no trial of {tally.done} met every constraint; report {out / 'tune.html'}")
        return 1
    say(f"chosen trial {best['number']}: " + ", ".join(f"{k} = {v:.4g}" for k, v in best["measures"].items())
        + f" -> {out / 'best'} ; report {out / 'tune.html'}")
    return 0


# --- the best setting as scenario files -------------------------------------


def controller_table(spec: TuneSpec, values: dict[str, float], index: int = 0) -> dict:
    """The ``[controller]`` table of base ``index``'s file with the tuned values in place."""
    table = tomllib.loads(spec.texts[index]).get("controller", {})
    full = {"controller": json.loads(json.dumps(table))}
    for p in spec.params:
        for key in p.keys:
            path = key.replace("[", ".").replace("]", "").split(".")
            node = full
            for part in path[:-1]:
                node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
            last = path[-1]
            if isinstance(node, list):
                node[int(last)] = values[p.name]
            else:
                node[last] = values[p.name]
    return full["controller"]


def toml_table(name: str, table: dict) -> str:
    """A (nested) table as TOML text: scalars and arrays first, then sub-tables."""
    from nnadapt.scenario import toml_literal

    lines = [f"[{name}]"]
    subs = []
    for k, v in table.items():
        if isinstance(v, dict):
            subs.append((f"{name}.{k}", v))
        else:
            lines.append(f"{k} = {toml_literal(_short(v))}")
    text = "\n".join(lines) + "\n"
    for n, t in subs:
        text += "\n" + toml_table(n, t)
    return text


def _short(v):
    """Floats rounded to 6 significant digits (a tuned value is not exact to 17)."""
    if isinstance(v, float):
        return float(f"{v:.6g}")
    if isinstance(v, list):
        return [_short(x) for x in v]
    return v


def replace_controller(text: str, table_text: str, comment: str) -> str:
    """``text`` (a scenario file) with its ``[controller]`` table (and sub-tables, and the comment lines
    just above it) replaced by ``table_text``."""
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.strip() == "[controller]"), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + comment + table_text
    top = start
    while top > 0 and lines[top - 1].lstrip().startswith("#"):
        top -= 1
    end = start + 1
    while end < len(lines):
        s = lines[end].strip()
        if s.startswith("[") and not s.startswith("[controller.") and not s.startswith("[[controller."):
            break
        end += 1
    while end > start + 1 and (not lines[end - 1].strip() or lines[end - 1].lstrip().startswith("#")) and end < len(lines):
        end -= 1  # keep the blank line and the next table's comment
    return "".join(lines[:top]) + comment + table_text + "".join(lines[end:])


def write_best(out: Path, spec: TuneSpec, values: dict[str, float]) -> list[Path]:
    """``out/<name>.toml`` for every scenario: its own file, with the tuned ``[controller]`` table."""
    comment = f"# Tuned by `nnadapt tune {spec.source}` (docs/studies.md); the same table in every file.\n"
    paths = []
    for i, b in enumerate(spec.bases):
        table = toml_table("controller", controller_table(spec, values, i))
        p = out / f"{b.name}.toml"
        write_text(p, replace_controller(spec.texts[i], table, comment))
        paths.append(p)
    return paths
