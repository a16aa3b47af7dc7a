"""``nnadapt run``: scenarios into run folders (trace, metrics, figure), each
summarised in one line that says whether the run did its job (the verdict)."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

from nnadapt.exceptions import SimulationDiverged
from nnadapt.scenario import Scenario

EXIT_OK, EXIT_FAILED = 0, 1


def summary_line(sc: Scenario, m: dict, folder: Path) -> str:
    """``name: verdict; bounds held: yes; RMS e last 5 s = [...] rad -> folder``."""
    rms = ", ".join(f"{x:.4g}" for x in m["rms_e_last5"])
    window = sc.to_dict()["sim"]["metrics_window"]
    held = "yes" if m["bounds_held"] else "NO"
    ee = (f"; {m['ee_frame']} RMS error last {window:g} s = {1e3 * m['ee_rms_position_error_last5']:.3g} mm"
          if "ee_frame" in m else "")
    return f"{sc.name}: {m['verdict']}; bounds held: {held}; RMS e last {window:g} s = [{rms}] rad{ee} -> {folder}"


def run_scenarios(scs: Sequence[Scenario], out: Path, *, threads: int | None = None, plot: bool = False,
                  save_state: str | None = None, initial_state=None, say: Callable[[str], None] = print,
                  warn: Callable[[str], None] = print, trace: bool = True, animate: bool = False) -> int:
    """Runs every scenario (in parallel in the core), writes ``out/<name>/`` for each and says one
    line per run; a failed run is ``FAILED.txt`` in its folder and exit 1, the others go on."""
    from nnadapt.api import simulate, simulate_many
    from nnadapt.output import ensure_space, estimated_bytes, run_folder, write_bytes, write_run, write_text
    from nnadapt.report import animation, plots
    from nnadapt.plant import plant_of

    if initial_state is not None or save_state:
        try:
            results = [simulate(scs[0], initial_state=initial_state)]
        except SimulationDiverged as e:
            results = [e]
    else:
        results = simulate_many(scs, trace=True, threads=threads, raise_on_failure=False)
    status = EXIT_OK
    need = estimated_bytes(results, trace=trace)
    ensure_space(out, need)
    if need > 100e6:
        say(f"writing up to {need / 1e6:.0f} MB into {out} (--no-trace writes only the metrics)")
    for s, res in zip(scs, results):
        if isinstance(res, SimulationDiverged):
            warn(f"nnadapt: run failed: {s.source}: {res}")
            with run_folder(out / s.name) as d:
                write_text(d / "FAILED.txt", f"{res}\n")
            status = EXIT_FAILED
            continue
        with run_folder(out / s.name) as d:
            write_run(d, res, trace=trace)
            if plot:
                write_bytes(d / "figure.png", plots.experiment_figure(res))
                if plots.has_task_space(res):
                    write_bytes(d / "task_space.png", plots.task_space_figure([(s.name, res)], s.name))
            if animate:
                write_bytes(d / "animation.gif", animation.animation_gif([(s.controller_kind, res)], plant_of(s), s.name))
        if save_state:
            from nnadapt.state import save_state as save

            save(save_state, res.final_state, controller=s.controller_kind, nq=s.nq, scenario=s.name)
            say(f"{s.name}: final adaptive state ({res.final_state.size} values) -> {save_state}")
        say(summary_line(s, res.metrics, out / s.name))
    return status
