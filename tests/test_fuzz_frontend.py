"""Property tests of the Python front end (issue "Reliability", item 9):
whatever it is given, ``Scenario.from_dict``, ``Scenario.set`` and
``Scenario.from_toml`` return a scenario or raise the documented
``nnadapt.ConfigError`` (``ScenarioError`` is one), never ``TypeError``,
``KeyError`` or a panic; a scenario they return round-trips through
``to_toml`` (and pickles), and checks and runs with only the documented errors.
Deterministic (``derandomize``), so that CI sees the same examples every time."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import nnadapt  # noqa: E402

FUZZ = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

KEYS = ["name", "description", "plant", "initial", "reference", "controller", "sim", "metrics", "uncertainty",
        "events", "model", "m2", "l1", "gravity", "q", "qd", "kind", "value", "amplitude", "frequency", "gamma_f",
        "g_min", "gains", "projection", "rbf", "position", "centres", "width", "inputs", "qd1", "horizon", "dt",
        "loop", "trace_every", "threshold", "coeff", "t", "param", "hidden", "lambda", "gamma"]
WORDS = ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn", "two_link", "constant", "sines",
         "viscous", "coulomb", "per_joint", "box", "continuous", "sampled", "m2", "q1", "qd2", "pid"]

# Leaves: JSON-like values, numpy scalars and small numpy arrays.
numpy_scalars = st.one_of(
    st.floats().map(np.float64),
    st.floats(width=32).map(np.float32),
    st.integers(-(2**63), 2**63 - 1).map(np.int64),
    st.booleans().map(np.bool_),
)
numpy_arrays = hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.bool_]),
                          hnp.array_shapes(min_dims=0, max_dims=2, max_side=3))
leaves = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=10),
                   st.sampled_from(WORDS), numpy_scalars, numpy_arrays)
keys = st.sampled_from(KEYS) | st.text(max_size=8)
values = st.recursive(leaves, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
                      max_leaves=12)

# Scenario-shaped dicts, so that a good share is valid and reaches to_toml and the run.
num = st.floats(-10, 10) | st.integers(-3, 10) | st.floats(-10, 10).map(np.float64)
per_joint = st.lists(num, min_size=2, max_size=2) | hnp.arrays(np.float64, 2, elements=st.floats(-5, 5))


def section(required=None, **optional):
    return st.fixed_dictionaries(required or {}, optional=optional)


scenario_dicts = section(
    {"name": st.just("fuzz") | st.text(max_size=12)},
    sim=section(horizon=st.sampled_from([0.01, 0.05, 1.0]) | values, dt=st.sampled_from([1e-3, 1e-4]) | values,
                loop=st.sampled_from(["continuous", "sampled"]) | values, trace_every=st.integers(-1, 3) | values),
    initial=section(q=per_joint | values, qd=per_joint | values),
    plant=section(model=st.just("two_link") | values, m2=num | values, l1=num | values),
    reference=st.fixed_dictionaries({"kind": st.just("constant")}, optional={"value": per_joint | values}) | values,
    controller=st.fixed_dictionaries(
        {"kind": st.sampled_from(nnadapt.CONTROLLER_KINDS)},
        optional={"gains": st.lists(per_joint, min_size=2, max_size=2) | values, "gamma_f": num | values}) | values,
    uncertainty=st.lists(st.fixed_dictionaries({"kind": st.sampled_from(["viscous", "coulomb"]), "coeff": per_joint}),
                         max_size=2) | values,
)
dicts = scenario_dicts | st.dictionaries(keys, values, max_size=5)

PAPER_TEXTS = [p.read_text() for p in sorted(Path(nnadapt.scenario.PAPER_DIR).glob("*.toml"))]
PAPER_LINES = sorted({line for text in PAPER_TEXTS for line in text.splitlines()})


def edited(text: str, edits: list[tuple[int, str | None]]) -> str:
    """`text` with line i deleted (None) or replaced, for each (i, line)."""
    lines = text.splitlines()
    for i, line in edits:
        if lines:
            lines[i % len(lines):i % len(lines) + 1] = [] if line is None else [line]
    return "\n".join(lines)


line_edits = st.lists(st.tuples(st.integers(0, 99), st.none() | st.sampled_from(PAPER_LINES) | st.text(max_size=20)), max_size=3)
toml_texts = (st.text(max_size=200)
              | st.lists(st.sampled_from(PAPER_LINES) | st.text(max_size=20), max_size=14).map("\n".join)
              | st.builds(edited, st.sampled_from(PAPER_TEXTS), line_edits))
overrides = st.lists(st.text(max_size=20) | st.builds("{}={}".format, st.sampled_from(["sim.horizon", "controller", "controller.gamma_f", "initial.q.0", "x"]),
                                                      st.text(max_size=10) | st.sampled_from(["0.1", "[1, 2]", '{kind = "pd"}', "nan"])),
                     max_size=3)
# `set` key paths: segments joined by "__" (any text is a valid keyword name for **kwargs).
SET_PATHS = ["sim__horizon", "sim__dt", "sim__loop", "controller__gamma_f", "controller__g_min", "controller__gains",
             "controller__gains__1__0", "controller__projection", "controller__rbf__position__centres", "controller",
             "initial__q", "initial__qd__0", "plant__m2", "reference__value", "uncertainty__0__coeff", "events__0__t"]
set_keys = st.sampled_from(SET_PATHS) | st.lists(st.sampled_from(KEYS) | st.text(max_size=5) | st.integers(0, 3).map(str),
                                                 min_size=1, max_size=4).map("__".join)
set_values = num | per_joint | st.sampled_from(WORDS) | values


def documented(f, *args, **kwargs):
    """f(...), or None where it raised a documented ConfigError (with a message); anything else escapes and fails."""
    try:
        return f(*args, **kwargs)
    except nnadapt.ConfigError as e:
        assert str(e), "a ConfigError without a message"
        return None


def assert_close(a, b, path="") -> None:
    """a == b, floats to 1 ULP (see test_from_dict_keeps_every_float)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == b or abs(a - b) <= 2 * math.ulp(max(abs(a), abs(b))), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def holds_up(sc: nnadapt.Scenario) -> None:
    """A scenario reads back from its TOML (and its pickle), checks, and runs briefly, with documented errors only."""
    text = sc.to_toml()
    assert nnadapt.Scenario.from_toml(text, name=sc.name).to_toml() == text
    if "nan" not in text and "inf" not in text:  # see test_a_scenario_with_nan_pickles
        assert_close(pickle.loads(pickle.dumps(sc)).to_dict(), sc.to_dict())
    try:
        sc.check()
    except nnadapt.ConfigError as e:
        assert str(e)
        event("parsed, check refused it")
        return
    short = documented(sc.set, sim__horizon=0.01)
    if short is not None:
        try:
            event("ran" if documented(nnadapt.simulate, short, trace=False) else "checked, the run refused it")
        except nnadapt.SimulationDiverged as e:
            assert e.signal and e.reason
            event("ran, diverged")


@FUZZ
@given(dicts)
def test_from_dict_takes_any_dict(d):
    sc = documented(nnadapt.Scenario.from_dict, d)
    if sc is not None:
        holds_up(sc)


@FUZZ
@given(st.sampled_from(nnadapt.PAPER_IDS),
       st.dictionaries(set_keys, set_values, max_size=3) | st.dictionaries(st.sampled_from(SET_PATHS), num, max_size=2))
def test_set_takes_any_key_path_and_value(paper_id, changes):
    sc = documented(nnadapt.load_scenario(paper_id).set, **changes)
    if sc is not None:
        holds_up(sc)


@FUZZ
@given(toml_texts, overrides)
def test_from_toml_takes_any_text(text, sets):
    sc = documented(nnadapt.Scenario.from_toml, text, overrides=sets)
    if sc is not None:
        holds_up(sc)


# Found by these tests (and fixed): regression tests.

def test_a_scenario_with_nan_pickles():
    sc = nnadapt.Scenario.from_toml("[controller]\ngamma_f = nan\n")
    assert pickle.loads(pickle.dumps(sc)).to_toml() == sc.to_toml()


@pytest.mark.parametrize("call", ["text", "override", "name"])
def test_a_lone_surrogate_is_a_scenario_error(call):
    args = {"text": ("x = '\ud800'", (), "s"), "override": ("", ["sim.dt=\ud800"], "s"), "name": ("", (), "\ud800")}[call]
    with pytest.raises(nnadapt.ScenarioError):
        nnadapt.Scenario.from_toml(args[0] or "[sim]", overrides=args[1], name=args[2])


def test_a_dict_without_a_name_runs():
    nnadapt.Scenario.from_dict({"sim": {"horizon": 0.1}}).check()


def test_from_dict_keeps_every_float():
    x = 1.3079175442809081
    assert nnadapt.Scenario.from_dict({"name": "a", "sim": {"horizon": x}}).to_dict()["sim"]["horizon"] == x


# --- issue 19: study and tune files, MJCF text -------------------------------------------------
#
# A study or tune file (edited lines of the shipped ones, random lines, deep nesting, huge integers)
# is loaded or refused with a ConfigError (SpecError, ScenarioError) naming the file, never another
# exception; an MJCF text is read by MuJoCo or refused with a ScenarioError (nesting, includes,
# entities are nnadapt's own checks, before MuJoCo sees the file).

ROOT = Path(__file__).resolve().parents[1]
STUDY_DIR = ROOT / "studies"
SPEC_TEXTS = [p.read_text() for p in sorted(STUDY_DIR.glob("*.toml"))]  # base scenarios as paper ids mostly
SPEC_LINES = sorted({line for text in SPEC_TEXTS for line in text.splitlines()}) + [
    "runs = 18446744073709551616", "seed = -1", "seed = 4294967296", "chunk = 0", 'sampling = "lhs"', "trials = 0",
    "[[vary]]", 'key = "controller.gains[9][9]"', "grid = []", 'dist = "normal"', "std = -1", "[study]", "[tune]",
    "x = " + "[" * 600 + "]" * 600, "y = " + "{a = " * 300 + "1" + "}" * 300, 'scenarios = ["/dev/zero"]']
spec_texts = (st.builds(edited, st.sampled_from(SPEC_TEXTS), st.lists(st.tuples(
    st.integers(0, 99), st.none() | st.sampled_from(SPEC_LINES) | st.text(max_size=20)), max_size=3))
    | st.lists(st.sampled_from(SPEC_LINES), max_size=12).map("\n".join))


@pytest.fixture(scope="module")
def spec_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("specs")


@FUZZ
@given(spec_texts, st.sampled_from(["study", "tune"]), st.none() | st.integers(-3, 2**70))
def test_study_and_tune_files_load_or_are_refused_naming_the_file(spec_dir, text, kind, count):
    from nnadapt.studies.spec import load_study
    from nnadapt.studies.tune import load_tune

    f = spec_dir / "f.toml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        spec = load_study(f, runs=count) if kind == "study" else load_tune(f, trials=count)
    except nnadapt.ConfigError as e:  # naming the study file, or the base scenario at fault
        assert str(e) and "\n" not in str(e).strip(), str(e)
        event(f"{kind}: refused")
        return
    assert spec.digest()
    event(f"{kind}: loaded")


MJCF_SEEDS = [(ROOT / "crates/nnadapt-sim/models/two_link.xml").read_text()]
MJCF_BITS = ["<include file='../x.xml'/>", "<include file='/etc/hostname'/>", "<include file='nope.xml'/>",
             "<!DOCTYPE m [<!ENTITY a 'b'>]>", "<x>" * 300 + "</x>" * 300, "<body name='🤖'>", "</body>", "<mujoco>",
             "<mesh file='/dev/zero'/>", "<compiler meshdir='..'/>", "&a;", "<joint type='ball'/>", "\ud800"]


@FUZZ
@given(st.sampled_from(MJCF_SEEDS), st.lists(st.tuples(st.integers(0, 5000), st.sampled_from(MJCF_BITS) | st.text(max_size=8)),
                                             max_size=3))
def test_mjcf_text_is_read_or_refused_with_a_scenario_error(spec_dir, seed, inserts):
    pytest.importorskip("mujoco")
    from nnadapt.engines.mjcf import chain_table

    text = seed
    for at, bit in inserts:
        at = at % (len(text) + 1)
        text = text[:at] + bit + text[at:]
    f = spec_dir / "arm.xml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        chain_table(str(f))
        event("mjcf: read")
    except nnadapt.ScenarioError as e:
        assert str(e).count("plant.file") == 1 and str(f) in str(e), str(e)
        event("mjcf: refused")
