"""``nnadapt compare``: every experiment under every controller, in one
parallel batch, with a table and a figure per experiment (docs/comparison.md).

Each experiment keeps its plant, uncertainty, events, reference, x(0) and
timing; only its ``[controller]`` table changes. A controller of the
experiment's own kind keeps the experiment's table (so ``nn_adaptive`` runs
the paper's settings on the paper's files); any other kind gets that kind's
defaults, which are our choices, not tuned.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from nnadapt.report import plots
from nnadapt.result import Result
from nnadapt.api import simulate_many
from nnadapt.exceptions import SimulationDiverged
from nnadapt.report.document import Best, Block, Figure, Heading, Para, Table, to_html, to_markdown
from nnadapt.output import ensure_space, estimated_bytes, run_folder, write_bytes, write_run, write_text
from nnadapt.scenario import CONTROLLER_KINDS, PAPER_DIR, Scenario, toml_literal

#: The paper's controller with the tuned preset's table (scenarios/tuned/, docs/studies.md), a
#: controller of ``nnadapt compare --controllers`` beside the kinds.
TUNED = "nn_adaptive_tuned"
TUNED_DIR = PAPER_DIR.parent / "tuned"
CONTROLLERS = (*CONTROLLER_KINDS, TUNED)

#: Metrics every controller reports; the first five have one value per joint.
PER_JOINT_METRICS = ("rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u")
COMMON_METRICS = PER_JOINT_METRICS + ("settle_time", "recovery_time", "bounds_held", "nsamples")

Progress = Callable[[int, int, str], None]


@dataclass
class Run:
    """One experiment under one controller."""

    experiment: str
    controller: str
    scenario: Scenario
    result: Result | SimulationDiverged | None = None

    @property
    def ok(self) -> bool:
        return isinstance(self.result, Result)

    @property
    def label(self) -> str:
        return f"{self.experiment}/{self.controller}"


def tuned_table() -> dict:
    """The tuned preset's ``[controller]`` table (the same in all six files of scenarios/tuned/)."""
    import tomllib

    return tomllib.loads((TUNED_DIR / "3a.toml").read_text(encoding="utf-8"))["controller"]


def for_controller(sc: Scenario, kind: str) -> Scenario:
    """``sc`` run by ``kind``: its own table if it already is of that kind, else that kind's defaults;
    :data:`TUNED`: the tuned preset's table."""
    if kind == TUNED:
        return sc.with_overrides([f"controller={toml_literal(tuned_table())}"])
    return sc if sc.controller_kind == kind else sc.with_controller(kind)


def plan(scenarios: Sequence[Scenario], controllers: Sequence[str] = CONTROLLER_KINDS) -> list[Run]:
    """Every experiment × controller, experiment-major, each scenario checked.

    Raises:
        ScenarioError, ConfigError: before anything runs.
    """
    runs = [Run(sc.name, kind, for_controller(sc, kind)) for sc in scenarios for kind in controllers]
    for r in runs:
        r.scenario.check()
    return runs


def _joints_phrase(runs: Sequence[Run]) -> str:
    """"both joints", "all 7 joints", or "the joints (2 to 7)" when the experiments differ."""
    counts = sorted({r.scenario.nq for r in runs})
    if len(counts) > 1:
        return f"the joints ({counts[0]} to {counts[-1]})"
    n = counts[0]
    return "the joint" if n == 1 else "both joints" if n == 2 else f"all {n} joints"


def _column_names_phrase(runs: Sequence[Run]) -> str:
    """"j1, j2: joint 1, joint 2" or "j1 … j7: joints 1 to 7" (the most joints of the experiments)."""
    n = max(r.scenario.nq for r in runs)
    return "j1: joint 1" if n == 1 else "j1, j2: joint 1, joint 2" if n == 2 else f"j1 … j{n}: joints 1 to {n}"


def run_comparison(runs: Sequence[Run], out: Path, *, threads: int | None = None, progress: Progress | None = None,
                   say: Callable[[str], None] | None = None, traces: bool = True, animate: bool = False) -> int:
    """Runs ``runs`` (from :func:`plan`) in one parallel batch and writes
    ``out/<experiment>/<controller>/`` (as ``nnadapt run``; ``FAILED.txt`` for a
    failed run), ``out/<experiment>/comparison.png``, ``out/comparison.csv``,
    ``out/comparison.md`` and ``out/comparison.html``. Each run's trace is Parquet
    (CSV without pyarrow), or none with ``traces=False`` (the figures still use it).
    ``say`` gets one line per run written, and the expected disk use first when it
    is large. Returns 0, or 1 if any run failed (the others are all written)."""
    progress = progress or (lambda k, n, label: None)
    experiments = list(dict.fromkeys(r.experiment for r in runs))
    steps = len(runs) + len(experiments) + 1
    done = 0
    figures: dict[str, bytes] = {}
    task_figures: dict[str, bytes] = {}
    animations: dict[str, bytes] = {}
    # One experiment at a time (its controllers in one parallel batch): only its traces are in
    # memory at once; each is dropped once its files and the experiment's figure are written.
    for e in experiments:
        mine = [r for r in runs if r.experiment == e]
        progress(done, steps, f"running {e}: {len(mine)} simulations in parallel")
        results = simulate_many([r.scenario for r in mine], trace=True, threads=threads, raise_on_failure=False)
        need = estimated_bytes(results, csv=False, trace=traces) * len(experiments)
        ensure_space(out, need / len(experiments))
        if say and e == experiments[0] and need > 100e6:
            say(f"writing up to {need / 1e6:.0f} MB into {out} (compressed traces take less)")
        for r, res in zip(mine, results):
            r.result = res
            done += 1
            progress(done, steps, f"writing {r.label}")
            with run_folder(out / r.experiment / r.controller) as folder:
                if r.ok:
                    write_run(folder, res, csv=False, trace=traces)
                else:
                    write_text(folder / "FAILED.txt", f"{res}\n")
            if say:
                say(f"{r.label}: {_line(r)} -> {folder}")
        progress(done, steps, f"figure {e}")
        figures[e] = plots.comparison_figure([(r.controller, r.result) for r in mine], _title(mine))
        write_bytes(out / e / "comparison.png", figures[e])
        if any(plots.has_task_space(r.result) for r in mine):
            task_figures[e] = plots.task_space_figure([(r.controller, r.result) for r in mine], _title(mine))
            write_bytes(out / e / "task_space.png", task_figures[e])
        if animate and any(r.ok for r in mine):
            from nnadapt.plant import plant_of
            from nnadapt.report.animation import animation_gif

            progress(done, steps, f"animation {e}")
            gif = animation_gif([(r.controller, r.result) for r in mine if r.ok], plant_of(mine[0].scenario), e)
            write_bytes(out / e / "animation.gif", gif)
            animations[e] = gif
        for r in mine:
            if r.ok:
                r.result.trace = None
        done += 1
    write_text(out / "comparison.csv", comparison_csv(runs))
    blocks = report_blocks(runs, figures, task_figures, animations)
    write_text(out / "comparison.md", to_markdown(blocks))
    write_text(out / "comparison.html", to_html(blocks, "nnadapt: controller comparison"))
    progress(steps, steps, "done")
    return 0 if all(r.ok for r in runs) else 1


def _line(r: Run) -> str:
    if not r.ok:
        return f"FAILED: {r.result}"
    rms = ", ".join(f"{x:.4g}" for x in r.result.metrics["rms_e_last5"])
    return f"RMS e last {_window(r):g} s = [{rms}] rad"


def _window(r: Run) -> float:
    return r.scenario.to_dict()["sim"]["metrics_window"]


def _title(runs: Sequence[Run]) -> str:
    """The experiment's description, with its name in front unless the description starts with it."""
    e, desc = runs[0].experiment, runs[0].scenario.to_dict()["description"]
    return desc if desc.startswith(e) else f"{e}: {desc}" if desc else e


def _message(r: Run) -> str:
    return "" if r.ok else str(r.result)


# -- comparison.csv ---------------------------------------------------------

def csv_columns(nq: int, task: bool = False) -> list[str]:
    """experiment, controller, status, message, then every common metric; per-joint ones as ``<metric>_<joint>``;
    then, where a run follows a frame, the end-effector metrics (m, rad)."""
    cols = ["experiment", "controller", "status", "message"]
    for m in COMMON_METRICS:
        cols += [f"{m}_{i}" for i in range(1, nq + 1)] if m in PER_JOINT_METRICS else [m]
    return cols + (list(TASK_METRICS) if task else [])


def _csv_value(v) -> str:
    if v is None:
        return ""  # settle_time / recovery_time: never settled, or no event
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    return repr(float(v)) if isinstance(v, (float, np.floating)) else str(v)


def comparison_csv(runs: Sequence[Run]) -> str:
    """One row per experiment × controller; floats written exactly (repr), empty cells for None and failed runs."""
    nq = max(r.scenario.nq for r in runs)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    task = any(r.ok and "ee_frame" in r.result.metrics for r in runs)
    w.writerow(csv_columns(nq, task))
    for r in runs:
        row = [r.experiment, r.controller, "ok" if r.ok else "failed", _message(r)]
        for m in COMMON_METRICS:
            width = nq if m in PER_JOINT_METRICS else 1
            if not r.ok:
                row += [""] * width
            elif m in PER_JOINT_METRICS:
                v = list(r.result.metrics[m])
                row += [_csv_value(x) for x in v] + [""] * (nq - len(v))
            else:
                row.append(_csv_value(r.result.metrics[m]))
        if task:
            row += [_csv_value(r.result.metrics.get(m)) if r.ok else "" for m in TASK_METRICS]
        w.writerow(row)
    return buf.getvalue()


# -- comparison.md / comparison.html ------------------------------------------

def _fmt(v) -> str:
    return f"{v:.3g}"


def _error_norm(r: Run) -> float:
    """The last-window RMS of |e| over all joints: sqrt(Σ_i rms_e_last5_i²)."""
    return float(np.sqrt(np.sum(np.square(r.result.metrics["rms_e_last5"]))))


def _marked(values: Sequence[float | None], fmt: Callable[[float], str], none: str) -> list[str]:
    """Formatted cells, the lowest value(s) as :class:`Best`; None (never / failed) is never best."""
    finite = [v for v in values if v is not None]
    best = min(finite) if finite else None
    return [none if v is None else (Best(fmt(v)) if v == best else fmt(v)) for v in values]


def best_by_error(runs: Sequence[Run]) -> dict[str, Run]:
    """Per experiment, the controller with the lowest last-window RMS |e| (failed runs excluded)."""
    best: dict[str, Run] = {}
    for r in runs:
        if r.ok and (r.experiment not in best or _error_norm(r) < _error_norm(best[r.experiment])):
            best[r.experiment] = r
    return best


def summary_sentence(runs: Sequence[Run]) -> str:
    """'2a: computed_torque; 2b: lewis_nn; ...' by last-window RMS |e|."""
    best = best_by_error(runs)
    experiments = dict.fromkeys(r.experiment for r in runs)
    return "; ".join(f"{e}: {best[e].controller if e in best else 'every run failed'}" for e in experiments)


def report_blocks(runs: Sequence[Run], figures: dict[str, bytes], task_figures: dict[str, bytes] | None = None,
                  animations: dict[str, bytes] | None = None) -> list[Block]:
    """The report: the summary, then per experiment its table and figure (``figures[experiment]``, PNG),
    and the end effector's figure where the experiment follows a frame (``task_figures``)."""
    experiments = list(dict.fromkeys(r.experiment for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    window = _window(runs[0])
    by = {(r.experiment, r.controller): r for r in runs}
    b: list[Block] = [
        Heading("Controller comparison", 1),
        Para(f"{len(experiments)} experiment(s) × {len(controllers)} controllers ({', '.join(controllers)}): the same plant, "
             "uncertainty, payload events, reference, x(0) and timing for every controller; only the `[controller]` table "
             "differs. A controller of the experiment's own kind keeps the experiment's table (so `nn_adaptive` runs the "
             "paper's settings on the paper's files); every other controller runs with its kind's defaults "
             "(docs/comparison.md), which are our choices, not tuned for these experiments"
             + (f"; `{TUNED}` is the paper's controller with the tuned preset's table (scenarios/tuned/, found by "
                "`nnadapt tune studies/tune_paper.toml`, docs/studies.md)." if TUNED in controllers else ".")),
        Heading("Summary"),
        Para(f"Lowest RMS error over the last {window:g} s, |e| over {_joints_phrase(runs)} (sqrt(Σ_i RMS e_i²)): "
             f"{summary_sentence(runs)}."),
    ]
    rows = []
    for e in experiments:
        mine = [by.get((e, c)) for c in controllers]
        rows.append([e] + _marked([_error_norm(r) if r and r.ok else None for r in mine], _fmt, "failed"))
    b.append(Table(["experiment"] + controllers, rows))
    b.append(Para("In every table the best value of each column is in bold: the lowest, for errors, settle and recovery "
                  "times and max |u| alike (ties all in bold). Errors in rad, torques in N·m, times in s; "
                  f"{_column_names_phrase(runs)}. A settle time is the time from which every |e_i| stays below "
                  f"`metrics.threshold` ({runs[0].scenario.to_dict()['metrics']['threshold']:g} rad here) to the end; "
                  "\"never\" if it does not settle; the recovery time is the same counted from the last event."))
    for e in experiments:
        mine = [by[(e, c)] for c in controllers if (e, c) in by]
        b += _experiment_blocks(e, mine, figures[e], (task_figures or {}).get(e))
        if animations and e in animations:
            b.append(Figure(f"{e}/animation.gif", animations[e], f"{e}: every controller's arm in motion (colours as in the "
                                                                  "figures), the reference pose in grey"))
    b.append(Para("Files: `comparison.csv` (one row per experiment × controller, every common metric), "
                  "`<experiment>/<controller>/` (`trace.csv`, `metrics.json`, `scenario.toml`, `trace.parquet` with pyarrow, "
                  "as `nnadapt run` writes them; `FAILED.txt` for a failed run), `<experiment>/comparison.png`, and where the "
                  "experiment follows a frame `<experiment>/task_space.png` (with `--animate`, `<experiment>/animation.gif`)."))
    return b


#: End-effector metrics (m and rad), in the tables in mm and mrad.
TASK_METRICS = ("ee_rms_position_error", "ee_max_position_error", "ee_rms_orientation_error",
                "ee_rms_position_error_last5", "ee_max_position_error_last5", "ee_rms_orientation_error_last5")


def _experiment_blocks(e: str, runs: Sequence[Run], png: bytes, task_png: bytes | None = None) -> list[Block]:
    nq = runs[0].scenario.nq
    has_events = bool(runs[0].scenario.to_dict().get("events"))
    window = _window(runs[0])
    cols: list[tuple[str, Callable[[Result], float | None]]] = []
    for key, label in (("rms_e", "RMS e"), ("max_abs_e", "max |e|"), ("rms_e_last5", f"RMS e last {window:g} s"),
                       ("max_abs_e_last5", f"max |e| last {window:g} s"), ("max_abs_u", "max |u|")):
        for i in range(nq):
            cols.append((f"{label} j{i + 1}", lambda res, key=key, i=i: float(res.metrics[key][i])))
    if any(r.ok and "ee_frame" in r.result.metrics for r in runs):
        for key, label in (("ee_rms_position_error", "EE RMS pos [mm]"), ("ee_max_position_error", "EE max pos [mm]"),
                           ("ee_rms_position_error_last5", f"EE RMS pos last {window:g} s [mm]"),
                           ("ee_rms_orientation_error", "EE RMS orient [mrad]")):
            cols.append((label, lambda res, key=key: 1e3 * float(res.metrics[key]) if key in res.metrics else None))
    cols.append(("settle time", lambda res: res.metrics["settle_time"]))
    if has_events:
        cols.append(("recovery time", lambda res: res.metrics["recovery_time"]))
    table = [[r.controller, "ok" if r.ok else "failed"] for r in runs]
    for _, value in cols:
        cells = _marked([value(r.result) if r.ok else None for r in runs], _fmt, "never")
        for row, r, c in zip(table, runs, cells):
            row.append(c if r.ok else "")
    blocks: list[Block] = [Heading(_title(runs)),
                           Table(["controller", "status"] + [c for c, _ in cols], table)]
    blocks += [Para(f"{r.controller} failed: {r.result}") for r in runs if not r.ok]
    blocks.append(Figure(f"{e}/comparison.png", png, f"{e}: position errors e_i = q_ri − q_i (top) and torques u_i "
                                                      "(bottom) of every controller" + ("; dashed line: payload change" if has_events else "")))
    if task_png is not None:
        frame = next(r.result.metrics["ee_frame"] for r in runs if r.ok and "ee_frame" in r.result.metrics)
        blocks.append(Figure(f"{e}/task_space.png", task_png, f"{e}: the end effector ({frame}) of every controller: its path "
                                                                "from above and from the side against the reference (dashed), "
                                                                "and its position error (EE: end effector)"))
    return blocks
