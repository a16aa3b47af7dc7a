"""A tuning's summary (``summary.json``), its trials (``trials.csv``), the
Pareto front of the first objective against max |u| (``pareto.png``), the
chosen setting as scenario files (``best/``) and ``tune.html``."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from nnadapt.report import plots
from nnadapt.report.document import Bullets, Figure, Heading, Para, Table, to_html, to_markdown
from nnadapt.output import write_bytes, write_text


def _rows(spec, st) -> list[dict]:
    import optuna

    rows = []
    for t in st.get_trials(states=(optuna.trial.TrialState.COMPLETE,)):
        cons = {k.split(":", 1)[1]: v for k, v in t.system_attrs.items() if k.startswith("constraints:")}
        rows.append({"number": t.number, "values": t.user_attrs.get("values", {}), "objectives": list(t.values),
                     "measures": t.user_attrs.get("measures", {}), "violations": cons,
                     "feasible": all(v <= 0 for v in cons.values()),
                     "failed": [n for n, r in t.user_attrs.get("runs", {}).items() if r["status"] != "ok"]})
    return rows


def pareto_axes(spec) -> tuple[str, str | None]:
    """The front's two measures: the two objectives, or the objective and the max |u| constraint."""
    if len(spec.objectives) == 2:
        return spec.objectives[0].name, spec.objectives[1].name
    u = next((m.name for m in spec.constraints if m.metric == "max_abs_u"), None)
    return spec.objectives[0].name, u


def pareto(rows: list[dict], x: str, y: str, skip: str | None) -> list[dict]:
    """Trials feasible on every constraint but ``skip`` that no other such trial beats on both x and y."""
    cand = [r for r in rows if not r["failed"] and all(v <= 0 for k, v in r["violations"].items() if k != skip)]
    cand.sort(key=lambda r: (r["measures"][x], r["measures"][y]))
    front, best_y = [], np.inf
    for r in cand:
        if r["measures"][y] < best_y:
            front.append(r)
            best_y = r["measures"][y]
    return front


def write(out: Path, spec, st) -> dict:
    rows = _rows(spec, st)
    feasible = [r for r in rows if r["feasible"] and not r["failed"]]
    spare = [r for r in feasible if all(r["measures"][m.name] <= m.max - spec.margin * abs(m.max)
                                        for m in spec.constraints if m.max is not None)]
    chosen = min(spare or feasible, key=lambda r: tuple(r["objectives"])) if feasible else None
    x, y = pareto_axes(spec)
    front = pareto(rows, x, y, skip=y) if y else []
    summary = {"tune_file": spec.source, "description": spec.description, "trials": len(rows),
               "feasible": len(feasible), "seed": spec.seed, "sampler": spec.sampler,
               "margin": spec.margin, "feasible_with_margin": len(spare),
               "objectives": [m.__dict__ for m in spec.objectives],
               "constraints": [m.__dict__ for m in spec.constraints],
               "chosen": None if chosen is None else {k: chosen[k] for k in ("number", "values", "measures", "violations")},
               "pareto": {"x": x, "y": y, "front": [{"number": r["number"], x: r["measures"][x], y: r["measures"][y]}
                                                    for r in front]} if y else None}
    write_text(out / "summary.json", json.dumps(summary, indent=1, default=list) + "\n")
    write_text(out / "trials.csv", _csv(spec, rows))
    blocks = [Heading(f"Tuning: {spec.source}", 1),
              Para(f"{spec.description} {len(rows)} trials ({spec.sampler}, seed {spec.seed}), {len(feasible)} meeting "
                   "every constraint."),
              Heading("Objectives and constraints"),
              Bullets([f"minimise {m.name}: the worst {m.metric} over joints and {', '.join(m.scenarios)}" for m in spec.objectives]
                      + [f"{m.name}: worst {m.metric} over {', '.join(m.scenarios)} "
                         + (f"≤ {m.max:g}" if m.max is not None else f"≥ {m.min:g}") for m in spec.constraints])]
    if chosen is not None:
        rule = (f"the trial with the lowest objective among the {len(spare)} that meet every constraint with "
                f"{100 * spec.margin:g} % of each upper bound to spare" if spare and spec.margin else
                "the feasible trial with the lowest objective")
        blocks += [Heading(f"Chosen setting ({rule})"),
                   Table(["parameter", "value"], [[k, f"{v:.6g}"] for k, v in chosen["values"].items()]),
                   Table(["measure", "value"], [[k, f"{v:.4g}"] for k, v in chosen["measures"].items()]),
                   Para(f"Written as scenario files in `best/` ({', '.join(b.name for b in spec.bases)}).")]
    else:
        blocks.append(Para("No trial met every constraint; see trials.csv for the closest."))
    if y:
        png = _pareto_png(rows, front, chosen, x, y)
        write_bytes(out / "pareto.png", png)
        blocks += [Heading(f"Pareto front: {x} against {y}"),
                   Figure("pareto.png", png, "grey: every trial without a failed run; blue: feasible on every other "
                          "constraint; line: the front; star: the chosen setting"),
                   Table(["trial", x, y], [[str(r["number"]), f"{r['measures'][x]:.4g}", f"{r['measures'][y]:.4g}"] for r in front])]
    write_text(out / "tune.md", to_markdown(blocks))
    write_text(out / "tune.html", to_html(blocks, f"nnadapt tune: {spec.source}"))
    return summary


def _csv(spec, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    names = [p.name for p in spec.params]
    measures = [m.name for m in [*spec.objectives, *spec.constraints]]
    w.writerow(["trial", *names, *measures, "feasible", "failed"])
    for r in rows:
        w.writerow([r["number"], *(f"{r['values'].get(n, float('nan')):.9g}" for n in names),
                    *(f"{r['measures'].get(m, float('nan')):.6g}" for m in measures), r["feasible"], " ".join(r["failed"])])
    return buf.getvalue()


def _pareto_png(rows, front, chosen, x, y) -> bytes:
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ok = [r for r in rows if not r["failed"]]
    ax.scatter([r["measures"][x] for r in ok], [r["measures"][y] for r in ok], s=6, c="0.75", label="trials")
    good = [r for r in ok if all(v <= 0 for k, v in r["violations"].items() if k != y)]
    ax.scatter([r["measures"][x] for r in good], [r["measures"][y] for r in good], s=8, c="tab:blue",
               label="feasible on the other constraints")
    ax.plot([r["measures"][x] for r in front], [r["measures"][y] for r in front], "-o", c="tab:red", ms=3, label="Pareto front")
    if chosen is not None:
        ax.plot(chosen["measures"][x], chosen["measures"][y], "*", c="k", ms=14, label="chosen")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return plots._png(fig)
