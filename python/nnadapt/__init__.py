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

# The names below load on first use (PEP 562), so that `import nnadapt.cli` is quick and the
# command can honour Ctrl-C from its first instruction; `import nnadapt` then costs nothing.
_EXPORTS = {
    "__version__": "nnadapt._core",
    "Result": "nnadapt.result", "Trace": "nnadapt.result",
    "simulate": "nnadapt.api", "simulate_many": "nnadapt.api",
    "Controller": "nnadapt.controller",
    "ControllerProtocol": "nnadapt.protocol",
    "Plant": "nnadapt.plant", "load_plant": "nnadapt.plant",
    "ConfigError": "nnadapt.exceptions", "InternalError": "nnadapt.exceptions", "NnadaptError": "nnadapt.exceptions",
    "OutputError": "nnadapt.exceptions", "ScenarioError": "nnadapt.exceptions",
    "SimulationDiverged": "nnadapt.exceptions", "StepError": "nnadapt.exceptions",
    "load_state": "nnadapt.state", "save_state": "nnadapt.state",
    "CONTROLLER_KINDS": "nnadapt.scenario", "PAPER_IDS": "nnadapt.scenario", "Scenario": "nnadapt.scenario",
    "load_scenario": "nnadapt.scenario", "paper_scenarios": "nnadapt.scenario",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'nnadapt' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


def load_study(path, *, frame: str = "pandas"):
    """A study's runs (``DIR/runs/part-*.parquet``) as one DataFrame, one row
    per run sorted by run_id: ``frame`` = ``"pandas"``, ``"polars"`` or ``"arrow"``."""
    from nnadapt.studies.study import load_runs

    return _frame(load_runs(path), frame)


def load_margins(path, *, frame: str = "pandas"):
    """A margins folder's table (``DIR/summary.json``, as ``DIR/margins.csv``) as a DataFrame, one row per
    scenario × controller × axis: ``frame`` = ``"pandas"``, ``"polars"`` or ``"arrow"``. ``margin`` and
    ``first_failing`` are null where there is none."""
    from nnadapt.studies.margins import load_table

    return _frame(load_table(path), frame)


def _frame(table, frame: str):
    if frame == "arrow":
        return table
    if frame == "polars":
        import polars as pl

        return pl.from_arrow(table)
    if frame == "pandas":
        return table.to_pandas()
    from nnadapt.exceptions import ConfigError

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
    "load_margins",
    "load_plant",
    "load_study",
    "load_scenario",
    "load_state",
    "paper_scenarios",
    "save_state",
    "simulate",
    "simulate_many",
]
