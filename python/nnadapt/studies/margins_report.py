"""The margins' table (``margins.csv``, ``summary.json``), ``margins.md`` and a self-contained ``margins.html``:
a bar per controller per axis, and each margin's runs at the margin and just past it."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from nnadapt.output import write_text
from nnadapt.report import plots
from nnadapt.report.document import Figure, Heading, Para, Table, to_html, to_markdown

#: The table's columns (``margins.csv``, ``nnadapt.load_margins``); margin and first_failing are empty where none.
COLUMNS = ("scenario", "controller", "key", "margin", "first_failing", "criterion", "monotone", "verdict",
           "from", "to", "tolerance", "runs")


def rows(spec, searches: dict, points: dict) -> list[dict]:
    """One row per scenario × controller × axis, in the file's order (``points[case][value]``: the runs)."""
    out = []
    for case, s in searches.items():
        b, c, a = case
        ax = spec.axes[a]
        past = points.get(case, {}).get(s.hi)
        out.append({
            "scenario": spec.bases[b].name,
            "controller": _label(spec, b, c),
            "key": ax.name,
            "margin": s.lo,
            "first_failing": s.hi,
            "criterion": (past or {}).get("failed") or "",
            "monotone": s.monotone,
            "verdict": s.verdict if s.monotone else f"{s.verdict} (not monotone)",
            "from": ax.value(ax.start), "to": ax.value(ax.stop), "tolerance": ax.tolerance,
            "runs": len(points.get(case, {})),
        })
    return out


def _label(spec, b: int, c: str) -> str:
    """A controller's name: ``own`` is the scenario's own kind."""
    return spec.controlled(b, c).controller_kind if c == "own" else c


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _bars(spec, table: list[dict], a: int) -> bytes:
    """How far along the axis each controller holds (its margin's share of from → to), one group per scenario."""
    plt = plots.pyplot()
    ax_ = spec.axes[a]
    mine = [r for r in table if r["key"] == ax_.name]
    fig, ax = plt.subplots(figsize=(7.0, 0.5 + 0.32 * len(mine)))
    labels, share, colors = [], [], []
    for r in mine:
        frac = 0.0 if r["margin"] is None else (r["margin"] - ax_.start) / (ax_.stop - ax_.start)
        labels.append(f"{r['scenario']} · {r['controller']}")
        share.append(frac)
        colors.append("#b3261e" if r["margin"] is None else "#0a7d28" if r["verdict"] == "holds to the end" else
                      "#e0a400" if not r["monotone"] else "#1f77b4")
    y = np.arange(len(mine))
    ax.barh(y, share, color=colors)
    for k, r in enumerate(mine):
        ax.text(max(share[k], 0) + 0.01, k, _fmt(r["margin"]) if r["margin"] is not None else "fails at from",
                va="center", fontsize=7)
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.15)
    ax.set_xlabel(f"{ax_.name}: share of {_fmt(ax_.value(ax_.start))} → {_fmt(ax_.value(ax_.stop))} held "
                  "(green: all of it; amber: not monotone; red: fails at from)", fontsize=7)
    ax.tick_params(axis="x", labelsize=7)
    fig.tight_layout()
    return _png(fig)


def _runs(spec, searches: dict, points: dict, a: int) -> bytes:
    """Worst-joint |e(t)| of the run at the margin (solid) and just past it (dashed), one panel per margin."""
    plt = plots.pyplot()
    cases = [c for c in searches if c[2] == a]
    ncol = min(3, len(cases))
    nrow = -(-len(cases) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 1.9 * nrow), squeeze=False, sharex=True)
    for k, case in enumerate(cases):
        ax = axes[k // ncol][k % ncol]
        s = searches[case]
        for x, style, what in ((s.lo, "-", "at"), (s.hi, "--", "past")):
            r = points.get(case, {}).get(x)
            if r and r["t"]:
                ax.semilogy(r["t"], np.maximum(r["e"], 1e-12), style, lw=0.9, label=f"{what} {_fmt(x)}")
            elif r:
                ax.text(0.5, 0.5 if what == "at" else 0.3, f"{what} {_fmt(x)}: {r['status']}", transform=ax.transAxes,
                        fontsize=6, ha="center")
        b, c, _ = case
        ax.set_title(f"{spec.bases[b].name} · {_label(spec, b, c)}", fontsize=7)
        ax.tick_params(which="both", labelsize=6)
        ax.legend(fontsize=5)
    for k in range(len(cases), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    fig.supxlabel("t [s]", fontsize=7)
    fig.supylabel("max_i |e_i| [rad]", fontsize=7)
    fig.tight_layout()
    return _png(fig)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plots.pyplot().close(fig)
    return buf.getvalue()


def to_csv(table: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in table:
        w.writerow(["" if r[c] is None else r[c] for c in COLUMNS])
    return buf.getvalue()


def write(out: Path, spec, searches: dict, points: dict) -> list[dict]:
    """Writes ``margins.csv``, ``summary.json``, ``margins.md`` and ``margins.html``; returns the rows."""
    table = rows(spec, searches, points)
    nruns = sum(len(v) for v in points.values())
    write_text(out / "margins.csv", to_csv(table))
    write_text(out / "summary.json", json.dumps({"margins_file": spec.source, "description": spec.description,
                                                 "criteria": [str(c) for c in spec.criteria], "runs": nruns,
                                                 "rows": table}, indent=1) + "\n")
    blocks = [Heading(f"Robustness margins: {spec.source}", 1),
              Para(f"{spec.description} Criteria (all must hold): " + "; ".join(f"`{c}`" for c in spec.criteria)
                   + f". Each axis scanned at {spec.scan} values from `from` towards `to`, then bisected to its tolerance; "
                   "the margin is the farthest value at which every criterion held, the first failing value the nearest "
                   "at which one did not (a diverged run fails them all). Runs: " + str(nruns) + "."),
              Table(["scenario", "controller", "axis", "margin", "first failing", "failing criterion", "monotone", "verdict"],
                    [[r["scenario"], r["controller"], r["key"], _fmt(r["margin"]), _fmt(r["first_failing"]), r["criterion"],
                      _fmt(r["monotone"]), r["verdict"]] for r in table])]
    for a, ax in enumerate(spec.axes):
        blocks += [Heading(f"Axis {ax.name}"),
                   Figure(f"figures/bars-{a}.png", _bars(spec, table, a), f"{ax.name}: each controller's margin"),
                   Figure(f"figures/runs-{a}.png", _runs(spec, searches, points, a),
                          f"{ax.name}: the runs at the margin (solid) and just past it (dashed)")]
    write_text(out / "margins.md", to_markdown([b for b in blocks if not isinstance(b, Figure)]))
    write_text(out / "margins.html", to_html(blocks, f"nnadapt margins: {spec.source}"))
    return table
