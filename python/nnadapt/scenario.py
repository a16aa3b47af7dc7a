"""Scenarios: load a TOML file (or build one from a dict), apply overrides,
print it resolved. The schema lives in the Rust core (one schema for every
front end); every key is documented in ``docs/scenarios.md``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from nnadapt import _core
from nnadapt.exceptions import ConfigError, ScenarioError

PAPER_DIR = Path(__file__).resolve().parent / "scenarios" / "paper"
PAPER_IDS = ("2a", "2b", "2c", "3a", "3b", "3c")
#: The built-in controllers a scenario's ``[controller]`` table can select by
#: ``kind`` (docs/scenarios.md), from the core's registry: the paper's, then the
#: classic baselines. ``"python"`` and ``"plugin"`` select your own (docs/contributing.md).
CONTROLLER_KINDS: tuple[str, ...] = tuple(_core.CONTROLLER_KINDS)


class Scenario:
    """A parsed scenario. Its schema was checked when it was made; its
    invariants (bounds, gains, lengths) are checked by :meth:`check` and by
    :func:`nnadapt.simulate`."""

    __slots__ = ("_inner", "source")

    def __init__(self, inner: _core.Scenario, source: str | None = None) -> None:
        self._inner = inner
        self.source = source

    @classmethod
    def from_toml(cls, text: str, *, name: str = "scenario", overrides: Iterable[str] = (),
                  source: str | None = None) -> "Scenario":
        """Parses TOML text. ``overrides`` are ``key.path=value`` strings."""
        overrides = list(overrides)
        for what, v in [("the scenario text", text), ("name", name), *(("an override", o) for o in overrides)]:
            _utf8(what, v, source)
        try:
            inner = _core.Scenario.from_toml(text, overrides, name)
            inner = _expand_plant(inner, Path(source).parent if source else Path.cwd())
        except ScenarioError as e:
            raise with_source(e, source) from None
        return cls(inner, source)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, name: str | None = None) -> "Scenario":
        """Builds a scenario from nested dicts with the keys of a scenario file."""
        d = dict(data)
        if name is not None:
            d["name"] = name
        d.setdefault("name", "scenario")  # as from_toml's default: a name is an output folder
        try:
            text = json.dumps(d, allow_nan=False, default=_plain, ensure_ascii=False)
        except (TypeError, ValueError) as e:
            raise ScenarioError(f"scenario dict: {e}", "", str(e)) from None
        except RecursionError:
            raise ScenarioError("scenario dict: nested too deeply (expected the tables of a scenario file)", "",
                                "nested too deeply") from None
        return cls(_expand_plant(_core.Scenario.from_json(text), Path.cwd()))

    def __reduce__(self):
        # Pickling and deep copies (Dask ships scenarios): the scenario as given, as TOML
        # (which, unlike JSON, holds nan and inf), re-read.
        return (_restore, (self._inner.given_toml(), self.source))

    @property
    def name(self) -> str:
        return self._inner.name

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self._inner.nq

    @property
    def controller_kind(self) -> str:
        """The ``kind`` of the ``[controller]`` table, one of :data:`CONTROLLER_KINDS`."""
        return self._inner.controller_kind

    def with_overrides(self, overrides: Iterable[str]) -> "Scenario":
        """A copy with ``key.path=value`` overrides applied."""
        overrides = list(overrides)
        for o in overrides:
            _utf8("an override", o, self.source)
        try:
            inner = self._inner.with_overrides(overrides)
            if any(o.split("=", 1)[0].strip().startswith("plant") for o in overrides):
                inner = _expand_plant(inner, Path.cwd())
            return Scenario(inner, self.source)
        except ScenarioError as e:
            raise with_source(e, self.source) from None

    def set(self, **values: Any) -> "Scenario":
        """A copy with settings changed by key path, ``__`` for the dots:
        ``sc.set(controller__gamma_f=0.0, sim__horizon=5.0)``."""
        try:
            overrides = [f"{k.replace('__', '.')}={toml_literal(v)}" for k, v in values.items()]
        except RecursionError:
            raise ScenarioError("set: a value nested too deeply (expected the values of a scenario file)", "",
                                "nested too deeply") from None
        return self.with_overrides(overrides)

    def with_controller(self, kind: str, **settings: Any) -> "Scenario":
        """A copy whose whole ``[controller]`` table is ``{kind = kind, **settings}``;
        every key left out takes that kind's default (docs/scenarios.md).

        Settings are the table's keys with Python values: per-joint lists of
        length ``nq`` (``kd=[20.0, 20.0]``), ``gains`` as ``nq`` pairs
        ``[[k_p, k_d], ...]``, ``model`` as a dict (``model={"m2": 1.5}``).
        A trailing underscore is dropped, so ``lambda_=[5.0, 5.0]`` sets ``lambda``.

        Raises:
            ScenarioError: an unknown kind (the message names the valid ones),
                or a key the kind does not have.
        """
        if kind not in CONTROLLER_KINDS:
            expected = f"expected one of {', '.join(CONTROLLER_KINDS)}"
            err = ScenarioError(f"controller.kind: unknown controller {kind!r}; {expected}", "controller.kind", expected)
            raise with_source(err, self.source)
        table = {"kind": kind, **{(k[:-1] if k.endswith("_") else k): v for k, v in settings.items()}}
        return self.with_overrides([f"controller={toml_literal(table)}"])

    def with_name(self, name: str) -> "Scenario":
        return Scenario(self._inner.with_name(name), self.source)

    def to_toml(self) -> str:
        """The resolved scenario (every default filled in) as TOML."""
        return self._inner.to_toml()

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as nested dicts."""
        return json.loads(self._inner.resolved_json())

    def check(self) -> None:
        """Checks every invariant without running. Raises :class:`ConfigError`."""
        try:
            self._inner.check()
        except ConfigError as e:
            raise with_source(e, self.source) from None

    def __repr__(self) -> str:
        src = f", source={self.source!r}" if self.source else ""
        return f"Scenario(name={self.name!r}, nq={self.nq}{src})"

    def _repr_html_(self) -> str:
        """Jupyter: the key settings as a table."""
        from html import escape

        d = json.loads(self._inner.to_json())
        plant, ref, ctl, sim = (d.get(k, {}) for k in ("plant", "reference", "controller", "sim"))
        rows = [("name", self.name), ("plant", f"{plant.get('model', 'two_link')} {plant.get('file', '')}".strip()),
                ("joints", self.nq), ("controller", ctl.get("kind", self.controller_kind)),
                ("reference", ref.get("kind", "constant")), ("horizon", f"{sim.get('horizon', 30.0)} s"),
                ("dt", f"{sim.get('dt', 1e-3)} s"), ("loop", sim.get("loop", "continuous")),
                ("events", len(d.get("events", []))), ("uncertainty terms", len(d.get("uncertainty", [])))]
        if self.source:
            rows.append(("source", self.source))
        body = "".join(f"<tr><th style='text-align:left'>{escape(str(k))}</th><td>{escape(str(v))}</td></tr>" for k, v in rows)
        return f"<table><caption>nnadapt.Scenario</caption>{body}</table>"


def _expand_plant(inner: _core.Scenario, base: Path) -> _core.Scenario:
    """A plant file (and a reference file) relative to ``base`` (the scenario file's folder) made
    absolute, and an MJCF file read with ``mujoco`` into ``model = "chain"``."""
    given = json.loads(inner.to_json())
    ctl = given.get("controller", {})
    lib = ctl.get("library")
    if ctl.get("kind") == "plugin" and isinstance(lib, str) and lib and not os.path.isabs(lib) and (base / lib).exists():
        # A plugin library relative to the scenario file (else the system's search path).
        inner = inner.with_overrides([f"controller.library={json.dumps(str((base / lib).resolve()))}"])
    ref = given.get("reference", {})
    if ref.get("kind") == "csv" and isinstance(ref.get("file"), str) and not os.path.isabs(ref["file"]):
        # A reference file relative to the scenario file.
        inner = inner.with_overrides([f"reference.file={json.dumps(str((base / ref['file']).resolve()))}"])
    plant = given.get("plant", {})
    model, file = plant.get("model"), plant.get("file")
    if model not in ("urdf", "mjcf") or not isinstance(file, str):
        return inner
    bundled = _core.bundled_model(file, model) is not None
    if not bundled and not os.path.isabs(file):
        file = str((base / file).resolve())
        inner = inner.with_overrides([f"plant.file={json.dumps(file)}"])
    if model == "mjcf":
        from nnadapt.engines.mjcf import chain_table

        joints = plant.get("joints")
        table = chain_table(file, allow_outside=bool(plant.get("allow_outside", False)),
                            joints=joints if isinstance(joints, list) and all(isinstance(j, str) for j in joints) else None)
        for key in ("joints", "locked_q"):
            if key in plant:
                table[key] = plant[key]
        if plant.get("gravity") is not None:  # given in the scenario (the default included): it wins over the file's
            table["gravity"] = plant["gravity"]
        inner = inner.with_overrides([f"plant={toml_literal(table)}"])
    return inner


def _plain(v: Any) -> Any:
    """numpy scalars and arrays as plain numbers and lists (for JSON)."""
    if hasattr(v, "tolist"):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not a number, string, list or dict")


def _restore(text: str, source: str | None) -> "Scenario":
    return Scenario(_core.Scenario.from_toml(text, [], ""), source)  # "": the name as it was


def _utf8(what: str, v: Any, source: str | None) -> None:
    """A str that cannot be UTF-8 (a lone surrogate) is a ScenarioError, not a UnicodeEncodeError."""
    try:
        str(v).encode("utf-8")
    except UnicodeEncodeError as e:
        msg = f"{what} is not valid text: {e.reason} at position {e.start}"
        raise ScenarioError(f"{source}: {msg}" if source else msg, "", msg) from None


def toml_literal(v: Any) -> str:
    """A Python value as a TOML value: lists (and numpy arrays) as arrays, dicts as inline tables."""
    if hasattr(v, "tolist"):  # numpy arrays and scalars
        v = v.tolist()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # text kept as given (TOML strings are UTF-8)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_literal(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k), ensure_ascii=False)} = {toml_literal(x)}" for k, x in v.items()) + "}"
    return repr(float(v)) if isinstance(v, float) else str(v)


def with_source(e: ConfigError, source: str | None) -> ConfigError:
    """The same error with the file name in front of its message."""
    if not source:
        return e
    return type(e)(f"{source}: {e}", e.path, e.detail)


def load_scenario(path: str | os.PathLike[str], *, overrides: Iterable[str] = ()) -> Scenario:
    """Reads a scenario file. The scenario is named after the file's stem
    unless it sets ``name``. A bare paper id (``"3b"``) loads the shipped file.

    Raises:
        ScenarioError: missing or unreadable file, empty file, TOML syntax
            error (with line and column), unknown key, wrong type.
    """
    p = Path(path)
    if not p.exists() and str(path) in PAPER_IDS:
        p = PAPER_DIR / f"{path}.toml"
    text = read_text_file(p, ScenarioError, shown=str(path))
    return Scenario.from_toml(text, name=p.stem, overrides=overrides, source=str(path))


def read_text_file(path: str | os.PathLike[str], error: type[ConfigError] = ScenarioError, *, shown: str | None = None) -> str:
    """A TOML file's text (scenario, study, tune); a missing, unreadable or non-UTF-8 file raises
    ``error`` with the file's name (``shown``, the path by default) in front."""
    from nnadapt.inputs import read_text  # regular files only, size checked, never blocking

    return read_text(path, error, shown=shown)


def paper_scenarios(ids: Iterable[str] = PAPER_IDS) -> list[Scenario]:
    """The six experiments of the paper (docs/method.md §5), as shipped."""
    return [load_scenario(PAPER_DIR / f"{i}.toml") for i in ids]
