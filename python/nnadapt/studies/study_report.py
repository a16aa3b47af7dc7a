"""A study's summary (``summary.json``), its figures and ``study.html``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from nnadapt.report import plots
from nnadapt.report.document import Figure, Heading, Para, Table, to_html, to_markdown
from nnadapt.output import write_bytes, write_text
from nnadapt.studies.spec import StudySpec

#: Metrics drawn against every varied key (worst joint), and shown as histograms.
FIGURE_METRICS = ("rms_e_last5", "max_abs_e_last5", "max_abs_u", "recovery_time")
QUANTILES = (0.05, 0.5, 0.95)


def column(table, name: str) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in table[name].to_pylist()])


def metric_columns(table, spec: StudySpec) -> list[str]:
    fixed = {"run_id", "base", "status", "message", "wall_s", *spec.varied_columns}
    return [c for c in table.column_names if c not in fixed]


def summarize(spec: StudySpec, table) -> dict:
    """Counts by status and, per metric column, the mean and quantiles over the runs that finished."""
    status = table["status"].to_pylist()
    ok = np.array([s == "ok" for s in status])
    stats = {}
    for c in metric_columns(table, spec):
        v = column(table, c)[ok]
        v = v[np.isfinite(v)]
        stats[c] = ({"n": int(v.size), "mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()),
                     **{f"q{int(q * 100):02d}": float(np.quantile(v, q)) for q in QUANTILES}} if v.size else {"n": 0})
    counts = {s: status.count(s) for s in sorted(set(status))}
    first_failures = [{"run_id": r, "status": s, "message": m} for r, s, m in
                      zip(table["run_id"].to_pylist(), status, table["message"].to_pylist()) if s != "ok"][:20]
    return {"study_file": spec.source, "description": spec.description, "runs": spec.runs, "seed": spec.seed,
            "sampling": spec.sampling, "bases": [b.name for b in spec.bases], "varied": spec.varied_columns,
            "status": counts, "failed": int((~ok).sum()), "first_failures": first_failures,
            "wall_s_total": float(column(table, "wall_s").sum()), "metrics": stats}


def _worst(table, metric: str) -> np.ndarray:
    """A metric's worst (largest) value over joints, per row (``metric`` itself when it is not per joint)."""
    cols = [c for c in table.column_names if c == metric or (c.startswith(metric + "_") and c[len(metric) + 1:].isdigit())]
    if not cols:
        return np.full(table.num_rows, np.nan)
    return np.fmax.reduce(np.stack([column(table, c) for c in cols]), axis=0)  # NaN only where every joint's is


def _figures(spec: StudySpec, table) -> list[tuple[str, bytes, str]]:
    """One figure of every metric of FIGURE_METRICS (worst joint) against every varied value, one row per
    varied value; histograms for drawn studies. One figure each keeps the report's cost small (≈ 1 s)."""
    plt = plots.pyplot()
    ok = np.array([s == "ok" for s in table["status"].to_pylist()])
    ys = {m: _worst(table, m) for m in FIGURE_METRICS}
    # No empty column: a metric no finished run has (the recovery time where no run settles again), named
    # in the captions instead.
    empty = [m for m, y in ys.items() if not np.isfinite(y[ok]).any()]
    ys = {m: y for m, y in ys.items() if m not in empty} or ys
    left_out = f"; left out, as no finished run has a value: {', '.join(empty)}" if empty and len(empty) < len(FIGURE_METRICS) else ""
    keys = spec.varied_columns
    out = []
    if keys:
        # x shared along a row (one varied value), y down a column (one metric): x labelled on the row's
        # first panel, y on the top and bottom rows. Ticks and their labels are most of the figure's cost,
        # so few of them, and no grid.
        fig, axes = plt.subplots(len(keys), len(ys), figsize=(2.4 * len(ys), 1.9 * len(keys)), squeeze=False,
                                 sharex="row", sharey="col")
        for r, (row, key) in enumerate(zip(axes, keys)):
            x = column(table, key)
            for c, (ax, (m, y)) in enumerate(zip(row, ys.items())):
                ax.plot(x[ok], y[ok], ".", ms=2, alpha=0.5, rasterized=True)
                if (~ok).any() and np.isfinite(y[ok]).any():
                    ax.plot(x[~ok], np.full((~ok).sum(), np.nanmax(y[ok])), "x", color="red", ms=4)
                ax.locator_params(nbins=3)
                ax.tick_params(labelsize=6, labelbottom=c == 0, labelleft=r in (0, len(keys) - 1))
                if r == 0:
                    ax.set_title(m, fontsize=8)
            if ok.any() and np.all(x[ok] > 0) and x[ok].max() > 20 * x[ok].min():
                row[0].set_xscale("log")  # the row's panels share it
                for ax in row:
                    ax.minorticks_off()
            row[0].set_xlabel(key, fontsize=7)
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.3 / len(keys), top=1 - 0.1 / len(keys), wspace=0.3, hspace=0.5)
        out.append(("figures/metrics_vs_varied.png", _png(fig),
                    "each metric (worst joint) against each varied value, one row per value, its scale on the "
                    f"row's first panel; each metric's scale on the top and bottom rows (red x: failed runs){left_out}"))
    grid = [v.key for v in spec.vary if v.dist is None]
    if len(grid) >= 2:
        out.append(_grid_figure(plt, table, grid[0], grid[1], ys, ok))
    if any(v.dist is not None for v in spec.vary):
        fig, axes = plt.subplots(1, len(ys), figsize=(2.4 * len(ys), 2.2), squeeze=False)
        for ax, (m, y) in zip(axes[0], ys.items()):
            y = y[ok & np.isfinite(y)]
            if y.size:
                ax.hist(y, bins=40)
                ax.axvline(np.quantile(y, 0.95), color="k", ls="--", lw=1)
            ax.set_title(m, fontsize=8)
            ax.locator_params(nbins=4)
            ax.tick_params(labelsize=7)
        fig.subplots_adjust(left=0.05, right=0.98, bottom=0.12, top=0.88, wspace=0.3)  # tight_layout: 0.2 s more
        out.append(("figures/histograms.png", _png(fig), "histograms (worst joint) over the runs that finished "
                    f"(dashed: 95th percentile){left_out}"))
    return out


def _grid_figure(plt, table, kx: str, ky: str, ys: dict, ok: np.ndarray) -> tuple[str, bytes, str]:
    """A heatmap of each metric (worst joint; the median over the runs of a cell) over the first two
    grid keys; a cell none of whose runs finished is blank."""
    x, y = column(table, kx), column(table, ky)
    xs, yy = np.unique(x[np.isfinite(x)]), np.unique(y[np.isfinite(y)])
    fig, axes = plt.subplots(1, len(ys), figsize=(2.9 * len(ys), 2.6), squeeze=False)
    for ax, (m, v) in zip(axes[0], ys.items()):
        z = np.full((yy.size, xs.size), np.nan)
        for i, b in enumerate(yy):
            for j, a in enumerate(xs):
                cell = v[ok & (x == a) & (y == b)]
                cell = cell[np.isfinite(cell)]
                if cell.size:
                    z[i, j] = np.median(cell)
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(xs.size), [f"{a:.3g}" for a in xs], fontsize=6, rotation=45)
        ax.set_yticks(range(yy.size), [f"{b:.3g}" for b in yy], fontsize=6)
        ax.set_xlabel(kx, fontsize=7)
        ax.set_ylabel(ky, fontsize=7)
        ax.set_title(m, fontsize=8)
        fig.colorbar(im, ax=ax, shrink=0.8).ax.tick_params(labelsize=6)
    fig.tight_layout()
    return ("figures/grid.png", _png(fig), f"each metric (worst joint, median of a cell's runs) over the grid of {kx} × {ky}; "
            "blank: no run of the cell finished")


def _png(fig) -> bytes:
    """A figure as PNG at 80 dpi (a study's figures are many small panels)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plots.pyplot().close(fig)
    return buf.getvalue()


def write(out: Path, spec: StudySpec, table) -> dict:
    """Writes ``summary.json``, ``figures/*.png``, ``study.md`` and ``study.html``; returns the summary."""
    s = summarize(spec, table)
    write_text(out / "summary.json", json.dumps(s, indent=1) + "\n")
    figs = _figures(spec, table)
    for path, png, _ in figs:
        write_bytes(out / path, png)
    rows = [[c, str(v["n"]), *(f"{v[k]:.4g}" for k in ("mean", "q05", "q50", "q95", "max"))]
            for c, v in s["metrics"].items() if v["n"]]
    blocks = [Heading(f"Study: {spec.source}", 1),
              Para(f"{spec.description} {spec.runs} runs of {', '.join(s['bases'])} (seed {spec.seed}, "
                   f"{spec.sampling} sampling); status: " + ", ".join(f"{k} {v}" for k, v in s["status"].items()) + "."),
              Para("Dataset: `runs/part-*.parquet` (one row per run: run_id, base, every varied value, every metric per "
                   "joint, status, message, wall_s); `summary.json`."),
              Heading("Metrics over the runs that finished"),
              Table(["metric", "n", "mean", "5 %", "median", "95 %", "max"], rows)]
    if s["first_failures"]:
        blocks += [Heading("Failed runs (first 20)"),
                   Table(["run_id", "status", "message"], [[str(f["run_id"]), f["status"], f["message"]] for f in s["first_failures"]])]
    blocks.append(Heading("Figures"))
    blocks += [Figure(p, png, cap) for p, png, cap in figs]
    write_text(out / "study.md", to_markdown(blocks))
    write_text(out / "study.html", to_html(blocks, f"nnadapt study: {spec.source}"))
    return s
