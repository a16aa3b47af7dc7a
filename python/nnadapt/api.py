"""Running scenarios: :func:`simulate` for one, :func:`simulate_many` for a batch."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from nnadapt import _core
from nnadapt.exceptions import ConfigError, SimulationDiverged
from nnadapt.result import Result, from_core
from nnadapt.scenario import Scenario, with_source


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
        from nnadapt.engines.mujoco import run

        if controller is not None:
            raise ConfigError("controller: a Python controller object runs on the native engine; use [controller] "
                              "kind = \"python\" with sim.engine = \"mujoco\"", "controller", "native engine only")
        try:
            return run(scenario, trace=trace, initial_state=initial_state)
        except ConfigError as e:
            raise with_source(e, scenario.source) from None
    try:
        try:
            init = None if initial_state is None else [float(x) for x in np.asarray(initial_state, dtype=float).ravel()]
        except (OverflowError, TypeError, ValueError) as e:
            raise ConfigError(f"initial_state: expected finite numbers, got {e}", "initial_state", str(e)) from None
        out = _core.simulate(scenario._inner, trace, init, controller)
    except (ConfigError, SimulationDiverged) as e:
        if isinstance(e, ConfigError):
            raise with_source(e, scenario.source) from None
        raise type(e)(f"{scenario.name}: {e}", e.time, e.signal, e.reason) from None
    return from_core(scenario, out)


def simulate_many(scenarios: Sequence[Scenario], *, trace: bool = False, threads: int | None = None,
                  raise_on_failure: bool = True, lanes: int | None = None) -> list[Result | SimulationDiverged]:
    """Runs many scenarios in parallel inside the core (rayon, GIL released).
    Results are in input order and do not depend on ``threads`` or ``lanes``.

    Args:
        trace: also return each run's trace (memory: about 200 bytes per sample).
        threads: worker threads; all cores by default.
        lanes: with 4 or 8, consecutive runs of one structure (one arm: the two-link arm or a
            chain of one model with up to 12 joints; ``nn_adaptive``; either loop without sensor or
            actuator models; no trace) that many at a time in SIMD lanes, with the same
            results bit for bit, a failing run's error included (docs/performance.md,
            "Trajectories in lanes"); 1 runs every run alone. By default the CPU's: 8 where
            the core's 8-lane loop runs (a build with the ``lanes8`` feature, which
            ``scripts/setup.sh`` turns on for a CPU with AVX-512 and Ice Lake's extensions,
            on such a CPU), else 4; ``lanes=8`` elsewhere raises :class:`ConfigError` saying
            which is missing.
        raise_on_failure: raise the first failure's :class:`SimulationDiverged`
            (with ``batch_index``) once all runs are done; if False, failed runs
            appear in the list as exception objects.
    """
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 4096):
        raise ConfigError(f"threads: expected an integer in 1..4096 or None, got {threads!r}", "threads",
                          f"expected an integer in 1..4096 or None, got {threads!r}")
    if lanes is not None and (lanes not in (1, 4, 8) or isinstance(lanes, bool)):
        raise ConfigError(f"lanes: expected 1, 4, 8 or None, got {lanes!r}", "lanes", f"expected 1, 4, 8 or None, got {lanes!r}")
    scs = list(scenarios)
    for i, s in enumerate(scs):
        if not isinstance(s, Scenario):
            raise TypeError(f"simulate_many expects nnadapt.Scenario objects; item {i} is {type(s).__name__}")
    mj = {i for i, s in enumerate(scs) if _engine(s) == "mujoco"}
    outs = _core.simulate_many([s._inner for i, s in enumerate(scs) if i not in mj], trace, threads, lanes)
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
        results.append(o if isinstance(o, SimulationDiverged) else from_core(s, o))
    if raise_on_failure:
        for r in results:
            if isinstance(r, SimulationDiverged):
                raise SimulationDiverged(f"run {r.batch_index} ({scs[r.batch_index].name}): {r}", r.time,
                                         r.signal, r.reason, r.batch_index)
    return results
