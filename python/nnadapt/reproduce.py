"""``nnadapt reproduce``: the paper's six experiments (docs/method.md §5), their
figures, and a report that says claim by claim, with numbers, what holds."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from nnadapt import claims as claims_mod
from nnadapt import compare
from nnadapt.report import plots
from nnadapt.result import Result
from nnadapt.api import simulate
from nnadapt.exceptions import ConfigError, SimulationDiverged
from nnadapt.report.document import Block, Bullets, Figure, Heading, Para, Table, to_html, to_markdown
from nnadapt.output import ensure_space, estimated_bytes, run_folder, write_bytes, write_run, write_text
from nnadapt.scenario import CONTROLLER_KINDS, PAPER_DIR, PAPER_IDS, Scenario, load_scenario

#: The tuned preset's Monte Carlo of 3c as recorded (in a source checkout; docs/studies.md says how it was made).
RECORDED_MC = Path(__file__).resolve().parents[2] / "studies" / "montecarlo_3c_tuned.summary.json"

#: Readings of docs/method.md §2 and §4 compared on 2b and 3b: label → overrides.
READINGS: dict[str, list[str]] = {
    "default: normalised Gaussians, per-joint norm": [],
    "plain (un-normalised) Gaussians": ["controller.rbf.normalized=false"],
    "stacked Frobenius norm": ['controller.projection="stacked"'],
    "element-wise box [g_m, g_M]": ['controller.projection="box"'],
}
NO_ADAPTATION = ["controller.gamma_f=0.0", "controller.gamma_g=0.0"]

Progress = Callable[[int, int, str], None]


def progress_printer(stream=None) -> Progress:
    """A one-line progress display on a terminal; silent otherwise."""
    stream = stream or sys.stderr
    if not stream.isatty():
        return lambda k, n, label: None

    def show(k: int, n: int, label: str) -> None:
        width = 24
        done = int(width * k / n)
        end = "\n" if k == n else ""
        stream.write(f"\r[{'#' * done}{'.' * (width - done)}] {k}/{n} {label:<48.48}{end}")
        stream.flush()

    return show


def _run(sc: Scenario) -> Result | SimulationDiverged:
    try:
        return simulate(sc)
    except SimulationDiverged as e:
        return e


def _vec(v) -> str:
    return ", ".join(f"{x:.3g}" for x in np.atleast_1d(v))


def reproduce(out: Path, *, ids: Sequence[str] = PAPER_IDS, overrides: Iterable[str] = (),
              progress: Progress | None = None, scenario_dir: Path = PAPER_DIR,
              tuned_dir: Path = compare.TUNED_DIR) -> int:
    """Runs the experiments ``ids`` and writes ``out/<id>/`` (trace.csv,
    metrics.json, trace.parquet when pyarrow is there, figure.png), the same
    experiments with the tuned preset (``tuned_dir``, when it has them) into
    ``out/tuned/<id>/``, summary figures, ``report.md`` and ``report.html``
    (the paper's and the tuned setting side by side, claim by claim), and the
    experiments under every controller of :data:`CONTROLLER_KINDS` and the
    tuned one into ``out/comparison/`` (as ``nnadapt compare``). ``overrides``
    apply to both settings. Returns 0, or 1 if a run failed.

    Raises:
        ScenarioError, ConfigError: before anything runs or is written.
    """
    progress = progress or (lambda k, n, label: None)
    overrides = list(overrides)
    main = {i: load_scenario(scenario_dir / f"{i}.toml", overrides=overrides) for i in ids}
    tuned = {i: load_scenario(tuned_dir / f"{i}.toml", overrides=overrides) for i in ids if (tuned_dir / f"{i}.toml").is_file()}
    for i, sc in [*main.items(), *tuned.items()]:
        if sc.controller_kind != "nn_adaptive":  # the claims and tables read the paper controller's signals
            raise ConfigError(f"{sc.source}: controller.kind: expected \"nn_adaptive\" (the paper's controller) for "
                              f"reproduce, got \"{sc.controller_kind}\"; compare controllers with `nnadapt compare`",
                              "controller.kind", "expected nn_adaptive")
    comparison = compare.plan(list(main.values()), (*CONTROLLER_KINDS, compare.TUNED) if tuned else CONTROLLER_KINDS)
    jobs: list[tuple[str, str, Scenario]] = [("main", i, sc) for i, sc in main.items()]
    jobs += [("tuned", i, sc) for i, sc in tuned.items()]
    jobs += [("no_adaptation", i, sc.with_overrides(NO_ADAPTATION)) for i, sc in main.items()]
    for i in ("2b", "3b"):
        if i in main:
            jobs += [(label, i, main[i].with_overrides(o)) for label, o in READINGS.items() if o]
    for _, _, sc in jobs:
        sc.check()

    runs: dict[tuple[str, str], Result | SimulationDiverged] = {}
    for k, (kind, i, sc) in enumerate(jobs):
        progress(k, len(jobs), f"{i} ({kind.replace('_', ' ')})")
        runs[(kind, i)] = _run(sc)
    progress(len(jobs), len(jobs), "writing figures and report")

    results = {i: runs[("main", i)] for i in ids}
    ensure_space(out, estimated_bytes(results.values()))
    _remove_stale(out, [i for i in PAPER_IDS if i not in ids])
    for i, r in results.items():
        with run_folder(out / i) as d:
            if isinstance(r, Result):
                write_run(d, r)
                write_bytes(d / "figure.png", plots.experiment_figure(r, r.scenario.to_dict()["description"] or i))
            else:
                write_text(d / "FAILED.txt", f"{r}\n")

    tuned_results = {i: runs[("tuned", i)] for i in tuned}
    for i, r in tuned_results.items():
        with run_folder(out / "tuned" / i) as d:
            if isinstance(r, Result):
                write_run(d, r)
            else:
                write_text(d / "FAILED.txt", f"{r}\n")

    compared = compare.run_comparison(comparison, out / "comparison", progress=progress)
    blocks = _report(out, main, runs, results, comparison, tuned_results)
    if overrides:  # the report's numbers are the overridden run's: say which settings differ from the files
        blocks.insert(1, Para("Settings overridden with `--set` (the report's numbers are for these, not the paper's): "
                              + ", ".join(f"`{o}`" for o in overrides) + "."))
    write_text(out / "report.md", to_markdown(blocks))
    write_text(out / "report.html", to_html(blocks, "nnadapt: reproduction of Debbache, Bennia & Goléa (2007)"))
    return 0 if compared == 0 and all(isinstance(r, Result) for r in [*results.values(), *tuned_results.values()]) else 1


def _remove_stale(out: Path, ids: Sequence[str]) -> None:
    """The run folders of experiments this reproduction does not run (an earlier, fuller one's):
    removed where every file in them is one nnadapt writes, so the new report stands alone."""
    import shutil

    from nnadapt.output import RUN_FILES

    def ours(d: Path) -> bool:
        return d.is_dir() and all((f.is_file() and f.name in RUN_FILES) or (f.is_dir() and ours(f)) or f.name == "comparison.png"
                                  for f in d.iterdir())

    for i in ids:
        for d in (out / i, out / "tuned" / i, out / "comparison" / i):
            if d.exists() and ours(d):
                shutil.rmtree(d)


_HELD = {True: "held", False: "not held", None: "not tested"}


def _claims_blocks(cl: list[claims_mod.Claim], tuned_results: dict) -> list[Block]:
    """The claims, the paper's setting and (when run) the tuned preset side by side."""
    if not tuned_results:
        return [Heading("Claims"), Table(["experiment", "paper's claim", "numeric test", "result", "numbers"],
                                         [[c.experiment, c.claim, c.test, _HELD[c.held], c.numbers] for c in cl])]
    ct = {c.experiment: c for c in claims_mod.evaluate(tuned_results)}
    rows = [[c.experiment, c.claim, c.test, _HELD[c.held], c.numbers, _HELD[ct[c.experiment].held], ct[c.experiment].numbers]
            for c in cl]
    return [Heading("Claims: the paper's setting and the tuned preset"),
            Table(["experiment", "paper's claim", "numeric test", "paper's setting", "numbers",
                   "tuned preset", "numbers (tuned)"], rows)]


def _preset_blocks(results: dict, tuned_results: dict, paper: Scenario) -> list[Block]:
    """The tuned preset's bounds (claims.PRESET_BOUNDS), met or not by either setting."""
    import json

    p95 = None
    if RECORDED_MC.is_file():
        p95 = json.loads(RECORDED_MC.read_text(encoding="utf-8"))["worst_joint_rms_e_last5"]["q95"]
    pc = paper.to_dict()["controller"]
    paper_b = claims_mod.preset_bounds(results)
    tuned = claims_mod.preset_bounds(tuned_results, montecarlo_p95=p95)

    def cell(b: claims_mod.Bound) -> str:
        return "not measured" if b.value is None else f"{b.value:.3g} ({_HELD[b.held]})"

    rows = [[t.what, t.test, cell(p), cell(t)] for p, t in zip(paper_b, tuned)]
    mc = ("recorded in `studies/montecarlo_3c_tuned.summary.json` (1,000 runs; `nnadapt study "
          "studies/montecarlo_3c_tuned.toml` remakes it)" if p95 is not None else
          "not recorded here; run `nnadapt study studies/montecarlo_3c_tuned.toml`")
    c = compare.tuned_table()
    return [Heading("The tuned preset's bounds (scenarios/tuned/)"),
            Para("One `[controller]` table for all six experiments, found by `nnadapt tune studies/tune_paper.toml` "
                 "(docs/studies.md) under the paper's structure (normalised RBFs on the same grids, per-joint projection "
                 f"(10), (11), (13)): K_1 = {c['gains'][0]}, K_2 = {c['gains'][1]}, γ1 = {c['gamma_f']:g}, "
                 f"γ2 = {c['gamma_g']:g}, f_M = {c['f_max']:g}, g_m = {c['g_min']:g}, g_M = {c['g_max']:g}, "
                 f"θ_g(0) = {c['theta_g0']:g}. The learning rates are {c['gamma_f'] / pc['gamma_f']:.2g} and "
                 f"{c['gamma_g'] / pc['gamma_g']:.2g} times the ones in use for the paper's setting here: the networks "
                 f"adapt within tens of milliseconds, which the paper's rates do not do in 40 s. Monte Carlo: {mc}."),
            Table(["bound", "test", "paper's setting", "tuned preset"], rows)]


def _report(out: Path, main: dict[str, Scenario], runs, results, comparison: list[compare.Run],
            tuned_results: dict | None = None) -> list[Block]:
    ids = list(main)
    tuned_results = tuned_results or {}
    cl = claims_mod.evaluate(results)
    n_held = sum(c.held is True for c in cl)
    b: list[Block] = [
        Heading("Reproduction: Debbache, Bennia & Goléa (2007), Section 5", 1),
        Para("Neural-network adaptive state feedback of a two-link arm (partitioned RBF networks for f_i and g_ii, "
             "control law (8), projected Lyapunov adaptation (10)–(13)), simulated by nnadapt. "
             f"{n_held} of the {len(cl)} claims hold under the numeric tests below."),
    ]
    b += _claims_blocks(cl, tuned_results)
    b.append(Para("What to expect (docs/method.md §5): with the paper's γ1 = 0.01 and γ2 = 0.001 the weights move little in 40 s and the "
                  "loop behaves much like PD control with gain 1/ĝ; the regulation claims hold, the tracking claims hold only "
                  "qualitatively, and the payload change of 3c is not compensated. The table above measures exactly that."))
    if tuned_results:
        b += _preset_blocks(results, tuned_results, next(iter(main.values())))

    # Summary figures.
    for task, group in (("regulation", ["2a", "2b", "2c"]), ("tracking", ["3a", "3b", "3c"])):
        present = [(i, results[i]) for i in group if i in results]
        if present:
            png = plots.summary_figure(present, f"{task}: " + ", ".join(i for i, _ in present))
            write_bytes(out / f"summary_{task}.png", png)
            b.append(Figure(f"summary_{task}.png", png, f"Summary, {task} ({', '.join(i for i, _ in present)}); dashed line: payload change"))

    # Metrics.
    rows = []
    for i in ids:
        r = results[i]
        if isinstance(r, Result):
            m = r.metrics
            rows.append([i, _vec(m["rms_e"]), _vec(m["max_abs_e"]), _vec(m["rms_e_last5"]), _vec(m["max_abs_e_last5"]),
                         _vec(m["max_abs_u"]), _vec(m["final_theta_f_norm"]), _vec(m["final_theta_g_norm"]),
                         _vec(m["theta_g_min"]), "yes" if m["bounds_held"] else "NO"])
        else:
            rows.append([i, "FAILED", str(r), "", "", "", "", "", "", ""])
    b += [Heading("Metrics (per joint: joint 1, joint 2)"),
          Table(["exp.", "RMS e [rad]", "max |e|", "RMS e last 5 s", "max |e| last 5 s", "max |u| [N·m]",
                 "final |θ_f|", "final |θ_g|", "min θ_g", "Theorem-1 bounds held"], rows)]

    # What adaptation adds.
    rows = []
    for i in ids:
        a, z = runs[("main", i)], runs[("no_adaptation", i)]
        if isinstance(a, Result) and isinstance(z, Result):
            rows.append([i, _vec(a.metrics["rms_e_last5"]), _vec(z.metrics["rms_e_last5"]),
                         _vec(z.metrics["rms_e_last5"] - a.metrics["rms_e_last5"])])
        else:
            rows.append([i, "FAILED" if not isinstance(a, Result) else _vec(a.metrics["rms_e_last5"]),
                         "FAILED" if not isinstance(z, Result) else _vec(z.metrics["rms_e_last5"]), ""])
    b += [Heading("What the adaptation adds (γ1 = γ2 = 0 beside the adaptive run)"),
          Table(["exp.", "RMS e last 5 s, adaptive", "RMS e last 5 s, γ = 0", "difference (γ = 0 minus adaptive)"], rows)]
    pairs = [(i, runs[("main", i)], runs[("no_adaptation", i)]) for i in ids]
    png = _adaptation_figure(pairs)
    write_bytes(out / "adaptation.png", png)
    b.append(Figure("adaptation.png", png, "Position error norm |e|, adaptive (solid) against γ1 = γ2 = 0 (dotted)"))

    # Readings.
    for i in ("2b", "3b"):
        if i not in main:
            continue
        rows = []
        for label, o in READINGS.items():
            r = runs[("main", i)] if not o else runs[(label, i)]
            if isinstance(r, Result):
                m = r.metrics
                rows.append([label, _vec(m["rms_e_last5"]), _vec(m["max_abs_e_last5"]), _vec(m["max_abs_u"]),
                             _vec(m["g_hat_min"]), "yes" if m["bounds_held"] else "NO"])
            else:
                rows.append([label, "FAILED", str(r), "", "", ""])
        b += [Heading(f"Readings of docs/method.md §2 and §4 compared on {i}"),
              Table(["reading", "RMS e last 5 s", "max |e| last 5 s", "max |u|", "min ĝ", "bounds held"], rows)]
        same = [label for label, o in READINGS.items() if "projection" in " ".join(o)
                and isinstance(runs[(label, i)], Result) and isinstance(runs[("main", i)], Result)
                and np.array_equal(runs[(label, i)].trace.array, runs[("main", i)].trace.array)]
        if same:
            b.append(Para(f"On {i}, the readings {' and '.join(repr(x) for x in same)} give a trajectory identical "
                          "to the default's, bit for bit: under these learning rates no weight reaches an upper bound, so "
                          "the readings differ only in sets the weights never touch (the element-wise lower bound g_m, "
                          "common to all three, is the only one active)."))

    b += [Heading("Against classic controllers"),
          Para(f"[comparison/comparison.html](comparison/comparison.html) (also `comparison/comparison.md`, "
               f"`comparison/comparison.csv`) runs these {len(ids)} experiments under PD, computed torque, Slotine–Li "
               "adaptive and Lewis NN control beside the paper's controller"
               + (f" with the paper's and with the tuned setting (`{compare.TUNED}`)" if tuned_results else "")
               + ", each baseline with our untuned defaults, and "
               f"shows per experiment every common metric (best marked) and e(t), u(t) of all {len({r.controller for r in comparison})}; "
               "lowest RMS error over "
               f"the last {next(iter(main.values())).to_dict()['sim']['metrics_window']:g} s: "
               f"{compare.summary_sentence(comparison)}.")]
    b += [Heading("Settings: every ambiguity of the paper and the reading used"), Bullets(_settings(next(iter(main.values()))))]
    b.append(Para("Files: `<id>/trace.csv` (one row per control sample), `<id>/metrics.json`, `<id>/trace.parquet` "
                  "(when pyarrow is installed), `<id>/figure.png`; `comparison/` (see its `comparison.md`). Rerun any experiment with `nnadapt run`; change any "
                  "setting with `--set key.path=value` (see docs/scenarios.md)."))
    return b


def _adaptation_figure(pairs) -> bytes:
    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs), 3.2), squeeze=False)
    for ax, (i, a, z) in zip(axes[0], pairs):
        ax.set_title(i)
        for r, style in ((a, "-"), (z, ":")):
            if isinstance(r, Result):
                tr = r.trace
                e = np.hypot(tr["q_ref1"] - tr["q1"], tr["q_ref2"] - tr["q2"])
                ax.semilogy(tr["t"], np.maximum(e, 1e-9), style, lw=1)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("|e| [rad]")
    fig.tight_layout()
    return plots._png(fig)


def _settings(sc: Scenario) -> list[str]:
    d = sc.to_dict()
    c, s, rbf = d["controller"], d["sim"], d["controller"]["rbf"]
    return [
        "Coriolis sign (scan ambiguous): the physical sign from the arm's Lagrangian, c = [m2 l1 l2 sin δ q̇2², −m2 l1 l2 sin δ q̇1²] "
        "(tested: energy conservation, finite differences of T and V).",
        f"Regulation target (not stated): `reference.value` = {d['reference'].get('value', 'n/a (tracking)')} for 2a–2c.",
        f"Horizon (not stated): `sim.horizon` = 30 s for regulation, 40 s for tracking (this file: {s['horizon']} s).",
        f"RBF centres (not stated): midpoints of {rbf['position']['centres']} sub-domains of "
        f"[{rbf['position']['min']:.4g}, {rbf['position']['max']:.4g}] for q and {rbf['velocity']['centres']} of "
        f"[{rbf['velocity']['min']:.4g}, {rbf['velocity']['max']:.4g}] for q̇ (`controller.rbf.position`, `.velocity`).",
        f"RBF widths (not stated): σ = centre spacing, {rbf['position']['width']:.4g} for q and "
        f"{rbf['velocity']['width']:.4g} for q̇ (`width`).",
        f"Normalisation (decides the outcome): `controller.rbf.normalized` = {str(rbf['normalized']).lower()}; "
        "plain Gaussians are compared above.",
        f"Norm in the projection (10), (11): `controller.projection` = \"{c['projection']}\"; stacked and box compared above.",
        f"Initial weights (scan: \"|θ(0)| = 0.5 and |θ(0)| = 0\"): `theta_g0` = {c['theta_g0']} in every element, "
        f"`theta_f0` = {c['theta_f0']}.",
        f"Network inputs: f_i from {c['f_inputs']}, g_ii from {c['g_inputs']} (`f_inputs`, `g_inputs`).",
        f"Gains and Lyapunov weight: K_i = {c['gains'][0]}, Q_i = {c['q_lyap'][0]}; γ1 = {c['gamma_f']}, γ2 = {c['gamma_g']}; "
        f"f_M = {c['f_max']}, g_m = {c['g_min']}, g_M = {c['g_max']}.",
        f"Integration: `sim.loop` = \"{s['loop']}\", fixed-step RK4 at `sim.dt` = {s['dt']} s with the weights in the state, "
        "u evaluated in every stage, weights put back onto their constraint set after every step.",
        "Payload change: m2 1 → 3 kg at the first step boundary at or after the event time; the controller is not told.",
    ]
