"""Study files: what a study runs (docs/studies.md).

A study file names base scenarios, what to vary over any scenario key path
(grids, or draws from uniform, normal, log-uniform and choice distributions,
independent or Latin-hypercube) and the seed. Every run's settings derive
from ``(seed, run_id)`` alone (plus the number of runs for a Latin
hypercube, whose strata span them all), so a study's rows never depend on
chunking, order, worker count or retries.

Key paths are the scenario's (``controller.gamma_f``, ``events.0.value``);
a trailing ``[i]`` picks one element of a list (``controller.gains[0][0]``).
A key whose value is a list gets one draw per element.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any, Sequence

import numpy as np

from nnadapt.exceptions import ScenarioError
from nnadapt.inputs import read_text
from nnadapt.scenario import PAPER_DIR, PAPER_IDS, Scenario, toml_literal

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
OPS = ("set", "scale", "add")
SAMPLINGS = ("random", "lhs")
_INDEX = re.compile(r"\[(\d+)\]")


#: Integers of study and tune files are at most this (TOML's own limit), unless a key says less.
MAX_INT = 2**63 - 1
#: A study's runs (or its grid's cells) at most: the driver keeps a byte per run, a Latin hypercube
#: a permutation of them per drawn element.
MAX_RUNS = 10**7


def check_int(v: int, where: str, minimum: int, maximum: int) -> None:
    """``v`` within [minimum, maximum], else a SpecError naming ``where`` and the range (one line)."""
    if not minimum <= v <= maximum:
        rng = f">= {minimum}" if v < minimum else f"in {minimum} ... {maximum}"
        big = f"{v:.3g}" if abs(v) > 10**15 else str(v)
        raise SpecError(f"{where}: expected an integer {rng}, got {big}", where, f"an integer {rng}")


class SpecError(ScenarioError):
    """A bad study or tune file: the message names the file, the key path and what was expected."""


def fail(source: str, path: str, expected: str) -> SpecError:
    return SpecError(f"{source}: {path}: {expected}", path, expected)


# --- key paths and values --------------------------------------------------


def split_key(key: str) -> tuple[str, tuple[int, ...]]:
    """``"controller.gains[0][1]"`` → ``("controller.gains", (0, 1))``."""
    m = re.search(r"(\[\d+\])+$", key)
    if not m:
        return key, ()
    return key[: m.start()], tuple(int(i) for i in _INDEX.findall(m.group(0)))


def lookup(d: Any, path: str) -> Any:
    """The value at a dotted key path of a resolved scenario dict (``events.0.value``)."""
    for part in path.split("."):
        d = d[int(part)] if isinstance(d, list) else d[part]
    return d


def element_names(key: str, value: Any) -> list[str]:
    """Column names of the elements one draw sets: ``key`` itself for a number, ``key[i]`` (``[i][j]``) for lists."""
    shape = np.shape(value)
    if not shape:
        return [key]
    return [key + "".join(f"[{i}]" for i in idx) for idx in itertools.product(*(range(n) for n in shape))]


def apply(base: dict, sets: dict[str, Any]) -> list[str]:
    """Overrides (``key=value``) that put each ``sets`` value (element keys allowed) into ``base``."""
    merged: dict[str, Any] = {}
    for key, value in sets.items():
        path, idx = split_key(key)
        if not idx:
            merged[path] = value
            continue
        whole = merged.get(path)
        if whole is None:
            whole = json.loads(json.dumps(lookup(base, path)))
        target = whole
        for i in idx[:-1]:
            target = target[i]
        target[idx[-1]] = value
        merged[path] = whole
    return [f"{k}={toml_literal(v)}" for k, v in merged.items()]


def base_value(base: dict, key: str, source: str, where: str) -> Any:
    path, idx = split_key(key)
    try:
        v = lookup(base, path)
        for i in idx:
            v = v[i]
    except (KeyError, IndexError, ValueError, TypeError):
        raise fail(source, where, f"{key!r} is not a key of the base scenario (docs/scenarios.md lists every key)") from None
    if isinstance(v, bool) or not (isinstance(v, (int, float)) or (isinstance(v, list) and np.asarray(v).dtype.kind in "if")):
        raise fail(source, where, f"{key!r} holds {json.dumps(v)}; expected a number or a list of numbers")
    return v


# --- reading a table -------------------------------------------------------


class Table:
    """One TOML table being read: every key is taken once; what is left over is an error."""

    def __init__(self, data: Any, source: str, path: str) -> None:
        if not isinstance(data, dict):
            raise fail(source, path, f"expected a table, got {json.dumps(data, default=str)}")
        self.data, self.source, self.path = dict(data), source, path

    def at(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def take(self, key: str, kind: type | tuple[type, ...], default: Any = ..., *, what: str = "") -> Any:
        if key not in self.data:
            if default is ...:
                raise fail(self.source, self.at(key), f"required ({what or _kind_name(kind)})")
            return default
        v = self.data.pop(key)
        if isinstance(v, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
            raise fail(self.source, self.at(key), f"expected {what or _kind_name(kind)}, got {json.dumps(v)}")
        if float in (kind if isinstance(kind, tuple) else (kind,)) and isinstance(v, int):
            v = float(v)
        if not isinstance(v, kind):
            raise fail(self.source, self.at(key), f"expected {what or _kind_name(kind)}, got {json.dumps(v, default=str)}")
        return v

    def number(self, key: str, default: Any = ..., *, positive: bool = False) -> float:
        v = self.take(key, (int, float), default, what="a number")
        if v is not None and v is not ... and (not math.isfinite(v) or (positive and v <= 0)):
            raise fail(self.source, self.at(key), f"expected a finite {'positive ' if positive else ''}number, got {v}")
        return float(v) if v is not None else v

    def integer(self, key: str, default: Any = ..., *, minimum: int = 0, maximum: int = MAX_INT) -> int:
        v = self.take(key, int, default, what=f"an integer >= {minimum}")
        if v is not None:
            check_int(v, f"{self.source}: {self.at(key)}", minimum, maximum)
        return v

    def choice(self, key: str, options: Sequence[str], default: Any = ...) -> str:
        v = self.take(key, str, default, what=f"one of {', '.join(map(repr, options))}")
        if v not in options:
            raise fail(self.source, self.at(key), f"expected one of {', '.join(map(repr, options))}, got {v!r}")
        return v

    def done(self) -> None:
        if self.data:
            k = next(iter(self.data))
            raise fail(self.source, self.at(k), "unknown key (docs/studies.md lists the keys)")


def _kind_name(kind) -> str:
    names = {str: "a string", int: "an integer", float: "a number", bool: "true or false", list: "a list", dict: "a table"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


def read_toml(path: str | Path) -> tuple[dict, str]:
    """A study or tune file's content and its text. Raises :class:`SpecError`."""
    src = str(path)
    text = read_text(path, SpecError)
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{src}: TOML syntax error: {e}", "", str(e)) from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise SpecError(f"{src}: nested too deeply (arrays or inline tables inside each other)", "", "less nesting") from None


def read_head(path: str | Path, section: str) -> tuple[str, Table, Table, list[Scenario], list[str]]:
    """A study or tune file's source name, its top table, its ``[section]`` table, the base scenarios
    that section names (``scenarios``, with its ``set`` overrides applied) and those overrides."""
    source = str(path)
    data, _ = read_toml(path)
    top = Table(data, source, "")
    head = Table(top.take(section, dict, what=f"a [{section}] table"), source, section)
    sets = str_list(head, "set")
    bases = load_bases(head.take("scenarios", (str, list), what="a scenario file or a list of them"), sets, source,
                       f"{section}.scenarios", Path(path).resolve().parent)
    return source, top, head, bases, sets


def load_bases(names: Any, sets: list[str], source: str, where: str, folder: Path) -> list[Scenario]:
    """The base scenarios: paths relative to the study file, or a paper id (``"3c"``)."""
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise fail(source, where, "expected a scenario file or a list of them (paths relative to this file, or paper ids such as \"3c\")")
    out = []
    for n in names:
        p = folder / n
        if not p.exists() and n in PAPER_IDS:
            p = PAPER_DIR / f"{n}.toml"
        # As load_scenario, but through the one input opener (a FIFO or a device is refused, not read).
        out.append(Scenario.from_toml(read_text(p, ScenarioError), name=p.stem, overrides=sets, source=str(p)))
    seen = [s.name for s in out]
    dup = sorted({x for x in seen if seen.count(x) > 1})
    if dup:
        raise fail(source, where, f"two base scenarios share the name {dup[0]!r}; rows name their base by it")
    return out


def str_list(t: Table, key: str) -> list[str]:
    v = t.take(key, list, [])
    if not all(isinstance(x, str) for x in v):
        raise fail(t.source, t.at(key), "expected a list of \"key.path=value\" strings")
    return v


# --- what varies -----------------------------------------------------------


@dataclass(frozen=True)
class Vary:
    """One ``[[vary]]`` entry: a grid (``grid``) or a distribution (``dist``) over one key."""

    key: str
    op: str = "set"
    grid: tuple | None = None
    dist: str | None = None
    params: tuple[tuple[str, Any], ...] = ()

    def transform(self, u: np.ndarray) -> np.ndarray:
        """Uniforms in [0, 1) → draws of this distribution (inverse CDF, so Latin hypercubes stratify every kind)."""
        p = dict(self.params)
        if self.dist == "uniform":
            return p["low"] + (p["high"] - p["low"]) * u
        if self.dist == "loguniform":
            lo, hi = math.log(p["low"]), math.log(p["high"])
            return np.exp(lo + (hi - lo) * u)
        if self.dist == "normal":
            nd = NormalDist(p["mean"], p["std"])
            return np.array([nd.inv_cdf(min(max(x, 1e-16), 1 - 1e-16)) for x in u])
        choices = p["choices"]
        return np.array([choices[min(int(x * len(choices)), len(choices) - 1)] for x in u], dtype=float)

    def combine(self, base: Any, draw: np.ndarray | float) -> Any:
        b = np.asarray(base, dtype=float)
        v = {"set": lambda: np.broadcast_to(draw, b.shape), "scale": lambda: b * draw, "add": lambda: b + draw}[self.op]()
        v = np.asarray(v, dtype=float)
        return _like(base, v.tolist() if v.shape else float(v))


def _like(base: Any, v: Any) -> Any:
    """``v`` with the integers of ``base`` kept integers where it is whole (an integer key such as
    ``actuators.delay`` refuses 2.0)."""
    if isinstance(base, list) and isinstance(v, list):
        return [_like(b, x) for b, x in zip(base, v)] if len(base) == len(v) else v
    if isinstance(base, int) and not isinstance(base, bool) and isinstance(v, float) and v.is_integer():
        return int(v)
    return v


def _vary(raw: Any, source: str, where: str) -> Vary:
    t = Table(raw, source, where)
    key = t.take("key", str, what="a scenario key path, e.g. \"controller.gamma_f\"")
    op = t.choice("op", OPS, "set")
    grid = t.take("grid", list, None)
    dist = t.take("dist", str, None)
    if (grid is None) == (dist is None):
        raise fail(source, where, "expected exactly one of `grid` (a list of values) or `dist` (" + ", ".join(DISTRIBUTIONS) + ")")
    if grid is not None:
        if not grid or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in grid):
            raise fail(source, t.at("grid"), "expected a non-empty list of numbers")
        t.done()
        return Vary(key, op, grid=tuple(float(x) for x in grid))
    if dist not in DISTRIBUTIONS:
        raise fail(source, t.at("dist"), f"expected one of {', '.join(map(repr, DISTRIBUTIONS))}, got {dist!r}")
    if dist in ("uniform", "loguniform"):
        lo, hi = t.number("low", positive=dist == "loguniform"), t.number("high", positive=dist == "loguniform")
        if not hi > lo:
            raise fail(source, t.at("high"), f"expected a number > low = {lo:g}, got {hi:g}")
        params: dict[str, Any] = {"low": lo, "high": hi}
    elif dist == "normal":
        params = {"mean": t.number("mean", 0.0), "std": t.number("std", positive=True)}
    else:
        ch = t.take("choices", list, what="a non-empty list of numbers")
        if not ch or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in ch):
            raise fail(source, t.at("choices"), "expected a non-empty list of numbers")
        params = {"choices": tuple(float(x) for x in ch)}
    t.done()
    return Vary(key, op, dist=dist, params=tuple(params.items()))


@dataclass
class StudySpec:
    """A parsed study file (``docs/studies.md``)."""

    source: str
    bases: list[Scenario]
    vary: list[Vary]
    runs: int
    seed: int
    sampling: str = "random"
    chunk: int | None = None  # runs per task; None: chosen from the runs and the workers (study.auto_chunk)
    trace: bool = False
    description: str = ""
    sets: list[str] = field(default_factory=list)
    columns: list[list[str]] = field(default_factory=list)  # per vary entry: its element columns
    _base_dicts: list[dict] = field(default_factory=list, repr=False)

    @property
    def grid_size(self) -> int:
        return len(self.bases) * math.prod(len(v.grid) for v in self.vary if v.grid is not None)

    @property
    def varied_columns(self) -> list[str]:
        return [c for cols in self.columns for c in cols]

    def identity(self) -> dict:
        """What decides the rows (not ``runs``, except for a Latin hypercube, nor ``chunk``): two studies with
        equal identities give equal rows for every run_id. The base scenarios count as written (file text and
        overrides), not resolved, so that a default key added to the schema does not make a study another."""
        return {
            "bases": [[read_text(b.source), list(self.sets)] for b in self.bases],
            "vary": [[v.key, v.op, v.grid, v.dist, [list(p) for p in v.params]] for v in self.vary],
            "seed": self.seed, "sampling": self.sampling, "trace": self.trace,
            "runs": self.runs if self.sampling == "lhs" else None,
        }

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()

    def run(self, run_id: int) -> tuple[int, dict[str, float], list[str]]:
        """Run ``run_id``'s base index, its varied values by column and its overrides."""
        if not 0 <= run_id < self.runs:
            raise IndexError(f"run_id {run_id} outside 0 … {self.runs - 1}")
        sizes = [len(self.bases)] + [len(v.grid) for v in self.vary if v.grid is not None]
        cell, rest = [], run_id % self.grid_size
        for n in reversed(sizes):
            cell.append(rest % n)
            rest //= n
        cell.reverse()
        b, grid_idx = cell[0], iter(cell[1:])
        base = self._base_dicts[b]
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, run_id]))
        values: dict[str, float] = {}
        sets: dict[str, Any] = {}
        dim = 0
        for v, cols in zip(self.vary, self.columns):
            bv = lookup_element(base, v.key)
            if v.grid is not None:
                val = v.combine(bv, v.grid[next(grid_idx)])
            else:
                n = len(cols)
                u = rng.random(n)
                if self.sampling == "lhs":
                    u = np.array([(self._stratum(dim + k, run_id) + u[k]) / self.runs for k in range(n)])
                dim += n
                draws = v.transform(u)
                val = v.combine(bv, draws.reshape(np.shape(bv)) if np.shape(bv) else float(draws[0]))
            sets[v.key] = val
            values.update(zip(cols, np.ravel(val).tolist()))
        # Each run's noise (sensors, actuators) from its own seed: from (study seed, base's seed, run_id) alone,
        # unless the study varies `seed` itself.
        seed = [] if "seed" in sets else [f"seed={run_seed(self.seed, base.get('seed', 0), run_id)}"]
        return b, values, seed + apply(base, sets)

    def _stratum(self, dim: int, run_id: int) -> int:
        # The Latin hypercube's stratum of run_id on one dimension: a permutation of 0 … runs-1 from (seed, dim).
        perms = self.__dict__.setdefault("_perms", {})
        if dim not in perms:
            perms[dim] = np.random.default_rng(np.random.SeedSequence([self.seed, 1 << 31, dim])).permutation(self.runs)
        return int(perms[dim][run_id])

    def scenario(self, run_id: int) -> tuple[Scenario, dict[str, float]]:
        b, values, overrides = self.run(run_id)
        base = self.bases[b]
        return base.with_overrides(overrides).with_name(f"{base.name}-{run_id}"), values


def run_seed(study_seed: int, base_seed: int, run_id: int) -> int:
    """The scenario ``seed`` of a study's run: a 63-bit integer (TOML's) from the study's seed, the base
    scenario's own and the run_id."""
    state = np.random.SeedSequence([study_seed, base_seed, run_id]).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def lookup_element(base: dict, key: str) -> Any:
    path, idx = split_key(key)
    v = lookup(base, path)
    for i in idx:
        v = v[i]
    return v


def load_study(path: str | Path, *, runs: int | None = None) -> StudySpec:
    """Reads and checks a study file; ``runs`` overrides its ``study.runs``.

    Raises:
        SpecError: a bad study file (file, key path, what was expected);
        ScenarioError: a bad base scenario or override.
    """
    source, top, st, bases, sets = read_head(path, "study")
    vary = [_vary(v, source, f"vary.{i}") for i, v in enumerate(top.take("vary", list, []))]
    top.done()
    spec = StudySpec(source=source, bases=bases, vary=vary, runs=0, seed=st.integer("seed", 0),
                     sampling=st.choice("sampling", SAMPLINGS, "random"),
                     chunk=st.integer("chunk", None, minimum=1, maximum=MAX_RUNS),
                     trace=st.take("trace", bool, False), description=st.take("description", str, ""),
                     sets=list(sets))
    has_dist = any(v.dist is not None for v in vary)
    n = st.integer("runs", None, minimum=1, maximum=MAX_RUNS)
    st.done()
    if runs is not None:
        check_int(runs, "--runs", 1, MAX_RUNS)
        n = runs
    if n is None:
        if has_dist:
            raise fail(source, "study.runs", "required when a [[vary]] entry has a `dist` (an integer >= 1)")
        n = spec.grid_size
        if n > MAX_RUNS:
            raise fail(source, "vary", f"the grid has {n:.3g} cells, more than the {MAX_RUNS:.0e} runs a study may have")
    spec.runs = n
    spec._base_dicts = [b.to_dict() for b in bases]
    for i, v in enumerate(vary):
        bvs = [base_value(d, v.key, source, f"vary.{i}.key") for d in spec._base_dicts]
        shapes = {np.shape(x) for x in bvs}
        if len(shapes) > 1:
            raise fail(source, f"vary.{i}.key", f"{v.key!r} has different shapes in the base scenarios ({sorted(shapes)})")
        spec.columns.append(element_names(v.key, bvs[0]))
    flat = spec.varied_columns
    dup = sorted({c for c in flat if flat.count(c) > 1})
    if dup:
        raise fail(source, "vary", f"{dup[0]!r} is varied twice")
    # Every key must exist and the settings must make a scenario: run 0 is built and checked before anything
    # runs (a value that only some draws make invalid is a row with status "invalid", not the end of the study).
    spec.scenario(0)[0].check()
    return spec
