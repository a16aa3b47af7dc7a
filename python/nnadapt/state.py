"""Saved adaptive states: what a controller learned (weights, estimates), as
a small JSON file, so that a simulation's result can start a real run —
through :class:`nnadapt.Controller`, the C ABI (``nnadapt_controller_set_state``)
or ``nnadapt run --initial-state``.

The file: ``{"format": "nnadapt-state/1", "controller": "nn_adaptive",
"nq": 2, "state": [...], "scenario": "3b"}``."""

from __future__ import annotations

import json
import math
import os
from typing import Sequence

import numpy as np

from nnadapt.exceptions import ConfigError
from nnadapt.inputs import check_path, read_text
from nnadapt.output import write_text

FORMAT = "nnadapt-state/1"


def save_state(path: str | os.PathLike[str], state: Sequence[float], *, controller: str, nq: int,
               scenario: str = "") -> None:
    """Writes ``state`` (written whole or not at all)."""
    values = [float(x) for x in np.asarray(state, dtype=float).ravel()]
    doc = {"format": FORMAT, "controller": controller, "nq": int(nq), "state": values, "scenario": scenario}
    write_text(path, json.dumps(doc, indent=1) + "\n")


def load_state(path: str | os.PathLike[str], *, controller: str | None = None, state_len: int | None = None) -> np.ndarray:
    """Reads a saved state and checks it against the controller that will use it.

    Raises:
        ConfigError: unreadable file, not a state file, another controller kind,
            a wrong number of values or a non-finite one (the message names the file and the key).
    """
    src = check_path(path, ConfigError, key="state file")

    def bad(key: str, msg: str) -> ConfigError:
        return ConfigError(f"{src}: {key}: {msg}" if key else f"{src}: {msg}", key, msg)

    text = read_text(src, ConfigError)  # a FIFO, a device or a loop is refused before anything is read
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as e:
        raise bad("", f"cannot read a state file: {'nested too deeply' if isinstance(e, RecursionError) else e}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise bad("format", f"expected \"{FORMAT}\" (a file written by --save-state or nnadapt.save_state)")
    if controller is not None and doc.get("controller") != controller:
        raise bad("controller", f"the state is of a {doc.get('controller')!r} controller, this run's is {controller!r}")
    values = doc.get("state")
    if not isinstance(values, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values):
        raise bad("state", "expected a list of numbers")
    if state_len is not None and len(values) != state_len:
        raise bad("state", f"expected {state_len} values, got {len(values)}")
    if not all(math.isfinite(x) for x in values):
        raise bad("state", "expected finite values")
    return np.asarray(values, dtype=float)
