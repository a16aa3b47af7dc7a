"""nnadapt: neural-network adaptive control of robot manipulators.

The partitioned RBF adaptive controller of Debbache, Bennia and Goléa (2007)
and classic baselines (``CONTROLLER_KINDS``), simulated exactly and fast by a
Rust core::

    import nnadapt
    sc = nnadapt.load_scenario("scenarios/paper/3b.toml")
    res = nnadapt.simulate(sc)
    res.metrics["rms_e_last5"]        # one value per joint
    res.trace["q1"], res.trace["u2"]  # numpy arrays
    pd = nnadapt.simulate(sc.with_controller("pd"))
"""

from ._core import __version__
from .api import Result, Trace, simulate, simulate_many
from .controller import Controller
from .protocol import ControllerProtocol
from .plant import Plant, load_plant
from .exceptions import ConfigError, InternalError, NnadaptError, OutputError, ScenarioError, SimulationDiverged, StepError
from .state import load_state, save_state
from .scenario import CONTROLLER_KINDS, PAPER_IDS, Scenario, load_scenario, paper_scenarios



def load_study(path, *, frame: str = "pandas"):
    """A study's runs (``DIR/runs/part-*.parquet``) as one DataFrame, one row
    per run sorted by run_id: ``frame`` = ``"pandas"``, ``"polars"`` or ``"arrow"``."""
    from .study import load_runs

    table = load_runs(path)
    if frame == "arrow":
        return table
    if frame == "polars":
        import polars as pl

        return pl.from_arrow(table)
    if frame == "pandas":
        return table.to_pandas()
    raise ConfigError(f"frame: expected \"pandas\", \"polars\" or \"arrow\", got {frame!r}", "frame",
                      "expected pandas, polars or arrow")


__all__ = [
    "__version__",
    "CONTROLLER_KINDS",
    "ControllerProtocol",
    "ConfigError",
    "Controller",
    "InternalError",
    "NnadaptError",
    "OutputError",
    "PAPER_IDS",
    "Plant",
    "Result",
    "Scenario",
    "ScenarioError",
    "SimulationDiverged",
    "StepError",
    "Trace",
    "load_plant",
    "load_study",
    "load_scenario",
    "load_state",
    "paper_scenarios",
    "save_state",
    "simulate",
    "simulate_many",
]
