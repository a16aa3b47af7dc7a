"""What a run gives back: :class:`Result` (metrics, trace, final state) and
:class:`Trace` (the time series as a dict of columns, a DataFrame's input)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from nnadapt.scenario import Scenario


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


def metrics_from_json(text: str) -> dict[str, object]:
    raw = json.loads(text)
    return {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in raw.items()}


def from_core(sc: Scenario, out: tuple) -> Result:
    """A Result from what the compiled core returns: (metrics JSON, trace array or None, columns, final state)."""
    metrics, array, columns, state = out
    return Result(sc, metrics_from_json(metrics), None if array is None else Trace(array, columns), state)


