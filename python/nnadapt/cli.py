"""The ``nnadapt`` command.

    nnadapt run FILE... --out DIR [--set key.path=value]... [--only a,b] [--force] [--plot]
    nnadapt compare [FILE...] --out DIR [--controllers pd,lewis_nn,...] [--set ...] [--only a,b] [--threads N] [--force]
    nnadapt reproduce --out DIR [--set ...] [--only 3b,3c] [--force]
    nnadapt show FILE [--set ...]
    nnadapt check FILE... [--set ...]
    nnadapt study FILE --out DIR [--runs N] [--scheduler ADDRESS] [--workers N] [--force]
    nnadapt tune FILE --out DIR [--trials N] [--scheduler ADDRESS] [--workers N] [--force]
    nnadapt margins FILE --out DIR [--scheduler ADDRESS] [--workers N] [--force]

Exit codes: 0 success, 1 a run failed, 2 bad input (the message names the
file, the key path and what was expected).
"""

from __future__ import annotations

import os
import signal
import sys


def _stopped_early(signum, frame):
    """Ctrl-C or SIGTERM before the command has started (while Python imports it): one line, nothing written."""
    name = "Ctrl-C (SIGINT)" if signum == signal.SIGINT else "SIGTERM"
    print(f"nnadapt: interrupted by {name} before the command started; nothing was written", file=sys.stderr)
    os._exit(130 if signum == signal.SIGINT else 143)


# First of all: the imports below take a moment, and a signal meanwhile must not end in a traceback.
# (A signal this process inherited as ignored stays ignored.)
for _sig in (signal.SIGINT, signal.SIGTERM):
    if signal.getsignal(_sig) is not signal.SIG_IGN:
        signal.signal(_sig, _stopped_early)

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Sequence  # noqa: E402

from nnadapt.exceptions import InternalError, NnadaptError, OutputError, SimulationDiverged  # noqa: E402
from nnadapt.scenario import CONTROLLER_KINDS  # noqa: E402

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _version() -> str:
    from nnadapt._core import __version__

    return __version__


class BadInput(Exception):
    """A command-line mistake caught by the CLI itself (exit 2)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="nnadapt", description="Neural-network adaptive control of robot manipulators.")
    p.add_argument("--version", action="version", version=f"nnadapt {_version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(sp, files: str | None):
        if files == "+":
            sp.add_argument("files", nargs="+", metavar="FILE", help="scenario TOML files")
        elif files == "1":
            sp.add_argument("file", metavar="FILE", help="a scenario TOML file")
        sp.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY.PATH=VALUE",
                        help="override a scenario setting (repeatable), e.g. --set controller.gamma_f=0.05")

    def outputs(sp):
        sp.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
        sp.add_argument("--force", action="store_true", help="replace what is in the output folder (run: the folders it writes)")
        sp.add_argument("--only", metavar="IDS", help="comma-separated subset, e.g. --only 3b,3c")

    sp = sub.add_parser("run", help="run scenarios; write DIR/<name>/trace.csv and metrics.json")
    common(sp, "+")
    outputs(sp)
    sp.add_argument("--plot", action="store_true", help="also write DIR/<name>/figure.png")
    sp.add_argument("--threads", type=int, default=None, help="run the scenarios in parallel on this many threads (default: all cores)")
    sp.add_argument("--save-state", type=Path, metavar="FILE",
                    help="write the controller's final adaptive state (what it learned) to FILE (one scenario only)")
    sp.add_argument("--initial-state", type=Path, metavar="FILE",
                    help="start the controller from a state saved by --save-state (one scenario only)")
    sp.add_argument("--no-trace", action="store_true", help="write only metrics.json (and the figure), no trace")
    sp.add_argument("--animate", action="store_true", help="also write DIR/<name>/animation.gif: the arm in motion")

    sp = sub.add_parser("compare", help="run every experiment under every controller; write a comparison table, figures and report")
    sp.add_argument("files", nargs="*", metavar="FILE", help="scenario TOML files (default: the paper's six experiments)")
    sp.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY.PATH=VALUE",
                    help="override a setting of every scenario before its controller is switched (repeatable), e.g. --set sim.horizon=10")
    outputs(sp)
    sp.add_argument("--controllers", default=",".join(CONTROLLER_KINDS), metavar="KINDS",
                    help=f"comma-separated controllers (default: {','.join(CONTROLLER_KINDS)}; "
                    "nn_adaptive_tuned: the paper's controller with the tuned preset's table)")
    sp.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    sp.add_argument("--no-trace", action="store_true", help="write no trace per run (the figures and tables still use them)")
    sp.add_argument("--animate", action="store_true",
                    help="also write DIR/<experiment>/animation.gif (every controller's arm) and show it in the report")

    sp = sub.add_parser("animate", help="the arm of a run folder in motion, as an animated GIF")
    sp.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder written by nnadapt run or compare (DIR/<name>)")
    sp.add_argument("--out", type=Path, metavar="FILE", help="the GIF to write (default: RUN_DIR/animation.gif)")

    sp = sub.add_parser("reproduce", help="reproduce the paper's six experiments with figures and a report")
    common(sp, None)
    outputs(sp)

    sp = sub.add_parser("show", help="print the fully resolved scenario (defaults filled in) as TOML")
    common(sp, "1")

    sp = sub.add_parser("check", help="validate scenario files without running them")
    common(sp, "+")

    def dask(sp):
        sp.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help="output folder; the same command on the same folder continues where it stopped")
        sp.add_argument("--force", action="store_true", help="replace the results of a different study (or tuning, margins) in DIR")
        sp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: a local cluster on this machine)")
        sp.add_argument("--workers", type=int, default=None, help="local cluster size (default: one per core)")

    sp = sub.add_parser("study", help="a sweep or Monte Carlo on Dask (docs/studies.md); resumes after a crash")
    sp.add_argument("file", metavar="FILE", help="a study TOML file, e.g. studies/montecarlo_3c.toml")
    sp.add_argument("--runs", type=int, default=None, help="number of runs (default: the file's study.runs)")
    sp.add_argument("--no-trace", action="store_true", help="write no traces even where the file has study.trace = true "
                    "(a study writes none by default)")
    dask(sp)

    sp = sub.add_parser("tune", help="tune a controller with Optuna on Dask (docs/studies.md); resumes after a crash")
    sp.add_argument("file", metavar="FILE", help="a tune TOML file, e.g. studies/tune_paper.toml")
    sp.add_argument("--trials", type=int, default=None, help="number of finished trials to reach (default: the file's tune.trials)")
    dask(sp)

    sp = sub.add_parser("margins", help="robustness margins along axes such as delay or noise, on Dask (docs/robustness.md); resumes after a crash")
    sp.add_argument("file", metavar="FILE", help="a margins TOML file, e.g. studies/margins_3c.toml")
    dask(sp)
    return p


def _only(arg: str | None, available: Sequence[str]) -> list[str]:
    if arg is None:
        return list(available)
    want = [x.strip() for x in arg.split(",") if x.strip()]
    unknown = [w for w in want if w not in available]
    if not want or unknown:
        raise BadInput(f"--only: unknown {', '.join(repr(u) for u in unknown) or 'empty list'}; "
                       f"expected a comma-separated subset of {', '.join(available)}")
    return [a for a in available if a in want]


def _controllers(arg: str) -> list[str]:
    from nnadapt.compare import CONTROLLERS

    want = list(dict.fromkeys(x.strip() for x in arg.split(",") if x.strip()))
    unknown = [w for w in want if w not in CONTROLLERS]
    if not want or unknown:
        raise BadInput(f"--controllers: unknown {', '.join(repr(u) for u in unknown) or 'empty list'}; "
                       f"expected a comma-separated subset of {', '.join(CONTROLLERS)}")
    return want


#: Threads or local workers at most: more than any machine has cores (a larger number is a typo).
MAX_PARALLEL = 4096


def _check_count(flag: str, n: int | None) -> None:
    if n is not None and not 1 <= n <= MAX_PARALLEL:
        rng = ">= 1" if n < 1 else f"in 1 ... {MAX_PARALLEL}"
        raise BadInput(f"{flag}: expected an integer {rng}, got {f'{n:.3g}' if abs(n) > 10**15 else n}")


def _check_threads(threads: int | None) -> None:
    _check_count("--threads", threads)


def _check_out(out: Path, force: bool, writes: Sequence[str] | None = None) -> None:
    """Refuses a non-empty ``out`` (unless ``force``; with ``writes``, only when one of those
    entries exists already), then holds its lock for the rest of the command."""
    from nnadapt.locks import LOCK_NAME, hold
    from nnadapt.output import check_writable

    try:
        if out.exists() and not out.is_dir():
            raise BadInput(f"--out {out}: exists and is not a folder")
    except OSError as e:
        raise OutputError(f"cannot write {out}: {e.strerror or e}") from None
    check_writable(out)  # an OutputError (exit 1) before any simulation
    hold(out)  # one writer per folder; checked for files only once held, so no other writer adds any
    try:
        if writes is not None:
            taken = sorted(n for n in writes if (out / n).exists())
            if taken and not force:
                raise BadInput(f"--out {out}: {', '.join(taken)} exist already (use --force to replace them)")
        elif any(f.name != LOCK_NAME for f in out.iterdir()) and not force:
            raise BadInput(f"--out {out}: folder is not empty (use --force to write into it)")
    except OSError as e:
        raise OutputError(f"cannot write {out}: {e.strerror or e}") from None


def _say(msg: str) -> None:
    print(msg, flush=True)


def _load(files: Sequence[str], sets: Sequence[str], only: str | None):
    """The scenarios of ``files`` with ``sets`` applied, ``--only`` kept; names must be unique (they name folders)."""
    from nnadapt.scenario import load_scenario

    scs = [load_scenario(f, overrides=sets) for f in files]
    names = [s.name for s in scs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BadInput(f"two scenarios share the name {dup[0]!r}; outputs would collide (rename a file or set `name`)")
    keep = set(_only(only, names))
    return [s for s in scs if s.name in keep]


def cmd_run(a) -> int:
    from nnadapt.report import plots
    from nnadapt.run import run_scenarios

    _check_threads(a.threads)
    scs = _load(a.files, a.sets, a.only)
    for s in scs:
        s.check()
    if (a.save_state or a.initial_state) and len(scs) != 1:
        raise BadInput(f"--save-state/--initial-state: expected one scenario, got {len(scs)}")
    initial = None
    if a.initial_state:
        from nnadapt.controller import Controller
        from nnadapt.state import load_state

        ctl = Controller.from_scenario(scs[0])
        initial = load_state(a.initial_state, controller=ctl.kind, state_len=ctl.state_len)
    # Another run's folders may share --out; only a folder this run would write needs --force.
    _check_out(a.out, a.force, writes=[s.name for s in scs])
    if a.plot:
        plots.pyplot()  # fail before running anything if matplotlib is missing
    return run_scenarios(scs, a.out, threads=a.threads, plot=a.plot, save_state=a.save_state, initial_state=initial,
                         say=_say, warn=lambda m: print(m, file=sys.stderr), trace=not a.no_trace, animate=a.animate)


def cmd_animate(a) -> int:
    from nnadapt.output import load_run, write_bytes
    from nnadapt.plant import plant_of
    from nnadapt.report.animation import animation_gif

    res = load_run(a.run_dir)
    if res.trace is None:
        raise BadInput(f"{a.run_dir}: the run was written without a trace (--no-trace); rerun it with one to animate it")
    out = a.out or a.run_dir / "animation.gif"
    write_bytes(out, animation_gif([(res.scenario.controller_kind, res)], plant_of(res.scenario), res.scenario.name))
    _say(f"animation: {out}")
    return 0


def cmd_compare(a) -> int:
    from nnadapt import compare
    from nnadapt.report import plots
    from nnadapt.reproduce import progress_printer
    from nnadapt.scenario import PAPER_IDS

    controllers = _controllers(a.controllers)
    _check_threads(a.threads)
    # --set acts on each experiment as written; compare.plan then switches its controller.
    runs = compare.plan(_load(a.files or list(PAPER_IDS), a.sets, a.only), controllers)
    _check_out(a.out, a.force)
    plots.pyplot()  # fail before running anything if matplotlib is missing
    tty = sys.stderr.isatty()
    code = compare.run_comparison(runs, a.out, threads=a.threads, progress=progress_printer(),
                                  say=None if tty else _say, traces=not a.no_trace, animate=a.animate)
    for r in runs:
        if not r.ok:
            print(f"nnadapt: run failed: {r.label}: {r.result}", file=sys.stderr)
    _say(f"lowest RMS e last window: {compare.summary_sentence(runs)}")
    _say(f"comparison: {a.out / 'comparison.html'} (and comparison.md, comparison.csv)")
    return code


def cmd_reproduce(a) -> int:
    from nnadapt.report import plots
    from nnadapt.reproduce import progress_printer, reproduce
    from nnadapt.scenario import PAPER_IDS

    ids = _only(a.only, PAPER_IDS)
    _check_out(a.out, a.force)
    plots.pyplot()  # fail before running anything if matplotlib is missing
    code = reproduce(a.out, ids=ids, overrides=a.sets, progress=progress_printer())
    _say(f"report: {a.out / 'report.html'} (and report.md); controllers compared: {a.out / 'comparison' / 'comparison.html'}")
    if code != EXIT_OK:
        print("nnadapt: some experiments failed; the report marks them", file=sys.stderr)
    return code


def cmd_show(a) -> int:
    from nnadapt.scenario import load_scenario

    sc = load_scenario(a.file, overrides=a.sets)
    sc.check()  # show what would run: an invalid scenario is exit 2, as check says
    sys.stdout.write(sc.to_toml())
    return EXIT_OK


def cmd_check(a) -> int:
    from nnadapt.scenario import load_scenario

    for f in a.files:
        sc = load_scenario(f, overrides=a.sets)
        sc.check()
        _say(f"{f}: ok ({sc.name}, {sc.nq} joints)")
    return EXIT_OK


def _check_dask(a, extra_modules: Sequence[str]) -> None:
    """The arguments of study and tune, and their extra installed, before anything is read or written."""
    import importlib.util

    from nnadapt.studies.dask_runner import check_scheduler

    missing = [m for m in extra_modules if importlib.util.find_spec(m) is None]
    if missing:
        raise BadInput(f"nnadapt {a.command} needs the study extra ({', '.join(missing)} is not installed): "
                       "pip install 'nnadapt[study]', or bash scripts/setup.sh study")
    _check_count("--workers", a.workers)
    if a.scheduler is not None and a.workers is not None:
        raise BadInput("--workers: sizes a local cluster; an existing --scheduler has its own workers")
    if a.scheduler is not None:
        why = check_scheduler(a.scheduler)
        if why:
            raise BadInput(f"--scheduler: {why}")


def cmd_study(a) -> int:
    from nnadapt.studies import study
    from nnadapt.studies.spec import load_study

    _check_dask(a, ("distributed", "pyarrow", "rich", "matplotlib"))
    spec = load_study(a.file, runs=a.runs)
    if a.no_trace:
        spec.trace = False
    try:
        return study.run_study(spec, a.out, scheduler=a.scheduler, workers=a.workers, force=a.force, say=_say)
    except study.StudyRefused as e:
        raise BadInput(str(e)) from None


def cmd_tune(a) -> int:
    from nnadapt.studies import study
    from nnadapt.studies import tune

    _check_dask(a, ("distributed", "optuna", "rich", "matplotlib"))
    spec = tune.load_tune(a.file, trials=a.trials)
    try:
        return tune.run_tune(spec, a.out, scheduler=a.scheduler, workers=a.workers, force=a.force, say=_say)
    except study.StudyRefused as e:
        raise BadInput(str(e)) from None


def cmd_margins(a) -> int:
    from nnadapt.studies import margins, study

    _check_dask(a, ("distributed", "rich", "matplotlib"))
    spec = margins.load_margins_spec(a.file)
    try:
        return margins.run_margins(spec, a.out, scheduler=a.scheduler, workers=a.workers, force=a.force, say=_say)
    except study.StudyRefused as e:
        raise BadInput(str(e)) from None


COMMANDS = {"run": cmd_run, "compare": cmd_compare, "animate": cmd_animate, "reproduce": cmd_reproduce, "show": cmd_show, "check": cmd_check,
            "study": cmd_study, "tune": cmd_tune, "margins": cmd_margins}


def _interrupted(what: str, code: int) -> int:
    from nnadapt.output import COMPLETED

    done = f"{len(COMPLETED)} run folder(s) were complete, the last {COMPLETED[-1]}" if COMPLETED else "no run folder was complete"
    saved = sys.modules.get("nnadapt.studies.study") and sys.modules["nnadapt.studies.study"].STATE
    if saved:  # a study or a tune: what is saved, and how to go on
        done = f"{saved['what']()}; rerun the same command to continue"
    print(f"nnadapt: interrupted by {what}: {done}; no file is half-written", file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    from nnadapt.interrupts import Terminated, on_signal, quiet_unraisable, reset

    reset()  # a signal of an earlier call in this process (tests, notebooks) is not this one's

    if signal.getsignal(signal.SIGINT) is _stopped_early:  # from here on, Ctrl-C is KeyboardInterrupt (and recorded)
        signal.signal(signal.SIGINT, on_signal)
    quiet_unraisable()
    if signal.getsignal(signal.SIGTERM) is _stopped_early:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    args = _parser().parse_args(argv)
    # SIGTERM stops the core's runs (its own handler) and then ends the command cleanly here.
    previous = signal.signal(signal.SIGTERM, on_signal)
    try:
        return COMMANDS[args.command](args)
    except (NnadaptError, BadInput) as e:
        if isinstance(e, SimulationDiverged):
            print(f"nnadapt: run failed: {e}", file=sys.stderr)
            return EXIT_FAILED
        if isinstance(e, (OutputError, InternalError)):
            print(f"nnadapt: error: {e}", file=sys.stderr)
            return EXIT_FAILED
        print(f"nnadapt: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:  # any other OS error on output: one line, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"nnadapt: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        return _interrupted("Ctrl-C (SIGINT)", 130)
    except Terminated:
        return _interrupted("SIGTERM", 143)
    finally:
        from nnadapt.locks import release_held

        release_held()
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
