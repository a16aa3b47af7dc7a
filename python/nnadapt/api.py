"""Running scenarios: :func:`simulate` for one, :func:`simulate_many` for a batch."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from . import _core
from .exceptions import ConfigError, SimulationDiverged
from .scenario import Scenario, _with_source


class Trace(dict):
    """The recorded time series, as a dict of columns: ``trace["q1"]`` is one
    column (a view), one value per recorded control sample; ``trace.array`` is
    the whole (nrow × ncol) table and ``trace.columns`` its column names.

    It is a DataFrame's input as it stands: ``pd.DataFrame(trace)``,
    ``pl.DataFrame(trace)``, ``pa.table(trace)`` (the Arrow PyCapsule
    interface, ``__arrow_c_stream__``), or ``trace.to_pandas()``,
    ``.to_polars()``, ``.to_arrow()``: one float64 column per signal, in order."""

    def __init__(self, array: np.ndarray, columns: Sequence[str]) -> None:
        self.array = array
        self.columns = list(columns)
        super().__init__((c, array[:, j]) for j, c in enumerate(self.columns))

    def __missing__(self, name: str) -> np.ndarray:
        raise KeyError(f"no trace column {name!r}; columns are {', '.join(self.columns)}")

    def __reduce__(self):
        return (Trace, (self.array, self.columns))

    def __repr__(self) -> str:
        return f"Trace({self.nrow} rows × {len(self.columns)} columns: {', '.join(self.columns[:8])}{', …' if len(self.columns) > 8 else ''})"

    def to_arrow(self):
        """A ``pyarrow.Table`` (needs pyarrow: ``pip install nnadapt[parquet]``)."""
        import pyarrow as pa

        return pa.table({c: np.ascontiguousarray(self.array[:, j]) for j, c in enumerate(self.columns)})

    def __arrow_c_stream__(self, requested_schema=None):
        return self.to_arrow().__arrow_c_stream__(requested_schema)

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one column per signal."""
        import pandas as pd

        return pd.DataFrame(self.array.copy(), columns=self.columns)

    def to_polars(self):
        """A ``polars.DataFrame`` with one column per signal."""
        import polars as pl

        return pl.DataFrame({c: self.array[:, j] for j, c in enumerate(self.columns)})

    @property
    def nrow(self) -> int:
        return self.array.shape[0]


@dataclass
class Result:
    """One run: ``metrics`` (one numpy value per joint for per-joint metrics),
    unless it was switched off ``trace``, and ``final_state``: the
    controller's adaptive state at the end, shape (state_len,) (what it
    learned; start a run or a :class:`nnadapt.Controller` from it)."""

    scenario: Scenario
    metrics: dict[str, object]
    trace: Trace | None = field(default=None, repr=False)
    final_state: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def _repr_html_(self) -> str:
        """Jupyter: the verdict and the per-joint metrics as a table."""
        from html import escape

        m = self.metrics
        per_joint = [k for k, v in m.items() if isinstance(v, np.ndarray) and v.shape == (self.scenario.nq,)]
        head = "".join(f"<th>{escape(k)}</th>" for k in per_joint)
        rows = "".join(f"<tr><th>joint {i + 1}</th>" + "".join(f"<td>{m[k][i]:.4g}</td>" for k in per_joint) + "</tr>"
                       for i in range(self.scenario.nq))
        verdict = m.get("verdict", "")
        held = "yes" if m.get("bounds_held") else "NO"
        return (f"<div><b>{escape(self.scenario.name)}</b>: {escape(str(verdict))} (bounds held: {held})"
                f"<div style='overflow-x:auto'><table><tr><th></th>{head}</tr>{rows}</table></div></div>")

    def metrics_json(self) -> dict[str, object]:
        """The metrics as plain JSON values (the content of metrics.json)."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.metrics.items()}


def _metrics(text: str) -> dict[str, object]:
    raw = json.loads(text)
    return {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in raw.items()}


def _result(sc: Scenario, out: tuple) -> Result:
    metrics, array, columns, state = out
    return Result(sc, _metrics(metrics), None if array is None else Trace(array, columns), state)


def _engine(sc: Scenario) -> str:
    return json.loads(sc._inner.to_json()).get("sim", {}).get("engine", "native")


def simulate(scenario: Scenario, *, trace: bool = True, initial_state=None, controller=None) -> Result:
    """Runs one scenario in the Rust core (the GIL is released meanwhile).

    Args:
        controller: your own controller, any object of the
            :class:`nnadapt.ControllerProtocol` (``nq``, ``state_len``,
            ``initial_state()``, ``compute(...)``), in place of the scenario's
            ``[controller]``; same loop, trace and metrics.
        initial_state: start the controller from this adaptive state, shape
            (state_len,) (e.g. an earlier ``Result.final_state``), projected onto
            its constraint set; its own initial state by default.

    Raises:
        ConfigError: an invalid setting (the message names the key path), or an
            ``initial_state`` of the wrong length or with a non-finite value.
        SimulationDiverged: the run stopped; ``.time`` and ``.signal`` say when and where.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"simulate expects a nnadapt.Scenario, got {type(scenario).__name__}")
    if _engine(scenario) == "mujoco":
        from .mujoco_engine import run

        if controller is not None:
            raise ConfigError("controller: a Python controller object runs on the native engine; use [controller] "
                              "kind = \"python\" with sim.engine = \"mujoco\"", "controller", "native engine only")
        try:
            return run(scenario, trace=trace, initial_state=initial_state)
        except ConfigError as e:
            raise _with_source(e, scenario.source) from None
    try:
        init = None if initial_state is None else [float(x) for x in np.asarray(initial_state, dtype=float).ravel()]
        out = _core.simulate(scenario._inner, trace, init, controller)
    except (ConfigError, SimulationDiverged) as e:
        if isinstance(e, ConfigError):
            raise _with_source(e, scenario.source) from None
        raise type(e)(f"{scenario.name}: {e}", e.time, e.signal, e.reason) from None
    return _result(scenario, out)


def simulate_many(scenarios: Sequence[Scenario], *, trace: bool = False, threads: int | None = None,
                  raise_on_failure: bool = True) -> list[Result | SimulationDiverged]:
    """Runs many scenarios in parallel inside the core (rayon, GIL released).
    Results are in input order and do not depend on ``threads``.

    Args:
        trace: also return each run's trace (memory: about 200 bytes per sample).
        threads: worker threads; all cores by default.
        raise_on_failure: raise the first failure's :class:`SimulationDiverged`
            (with ``batch_index``) once all runs are done; if False, failed runs
            appear in the list as exception objects.
    """
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ConfigError(f"threads: expected an integer >= 1 or None, got {threads!r}", "threads",
                          f"expected an integer >= 1 or None, got {threads!r}")
    scs = list(scenarios)
    for i, s in enumerate(scs):
        if not isinstance(s, Scenario):
            raise TypeError(f"simulate_many expects nnadapt.Scenario objects; item {i} is {type(s).__name__}")
    mj = {i for i, s in enumerate(scs) if _engine(s) == "mujoco"}
    outs = _core.simulate_many([s._inner for i, s in enumerate(scs) if i not in mj], trace, threads)
    native = iter(outs)
    results: list[Result | SimulationDiverged] = []
    for i, s in enumerate(scs):
        if i in mj:  # MuJoCo runs from Python, one after another
            try:
                results.append(simulate(s, trace=trace))
            except SimulationDiverged as e:
                e.batch_index = i
                results.append(e)
            continue
        o = next(native)
        if isinstance(o, SimulationDiverged) and o.batch_index is not None:
            o.batch_index = i
        results.append(o if isinstance(o, SimulationDiverged) else _result(s, o))
    if raise_on_failure:
        for r in results:
            if isinstance(r, SimulationDiverged):
                raise SimulationDiverged(f"run {r.batch_index} ({scs[r.batch_index].name}): {r}", r.time,
                                         r.signal, r.reason, r.batch_index)
    return results
