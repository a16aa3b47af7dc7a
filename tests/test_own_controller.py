"""Your own controller in the harness: a Python object (simulate(controller=…)
or kind = "python") and a compiled plugin (kind = "plugin",
examples/plugin/pd_plugin.c), against the built-in pd; the trace as a DataFrame."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import nnadapt
from nnadapt import ConfigError, SimulationDiverged

ROOT = Path(__file__).resolve().parents[1]
PD_MODULE = textwrap.dedent('''
    import numpy as np

    class Pd:
        """u = K_p (q_r - q) + K_d (q̇_r - q̇): the built-in pd without gravity compensation."""
        def __init__(self, nq=2, kp=16.0, kd=8.0):
            self.nq, self.state_len, self.kp, self.kd = nq, 0, kp, kd
        def initial_state(self):
            return np.zeros(0)
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            return self.kp * (q_ref - q) + self.kd * (qd_ref - qd), np.zeros(0)

    class Pi:
        """PI with the integral of e as the adaptive state: rate = e."""
        def __init__(self, nq=2, kp=16.0, ki=4.0, kd=8.0):
            self.nq, self.state_len, self.kp, self.ki, self.kd = nq, nq, kp, ki, kd
        def initial_state(self):
            return np.zeros(self.nq)
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            e = q_ref - q
            return self.kp * e + self.ki * state + self.kd * (qd_ref - qd), e.copy()

    class Broken(Pd):
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            if t > 0.5:
                raise RuntimeError("the user's law failed")
            return super().compute(t, q, qd, q_ref, qd_ref, qdd_ref, state)
''')


@pytest.fixture(scope="module")
def mine(tmp_path_factory):
    d = tmp_path_factory.mktemp("mine")
    (d / "my_controllers.py").write_text(PD_MODULE)
    sys.path.insert(0, str(d))
    import my_controllers

    yield my_controllers
    sys.path.remove(str(d))


def pd_scenario(**kw):
    return nnadapt.load_scenario("3b").set(sim__horizon=5.0, **kw).with_controller("pd", gains=[[16.0, 8.0], [16.0, 8.0]])


def traj(res):
    return np.column_stack([res.trace[c] for c in ("q1", "q2", "qd1", "qd2", "u1", "u2")])


@pytest.mark.parametrize("loop", ["continuous", "sampled"])
def test_a_python_pd_gives_the_built_in_pd_trajectory(mine, loop):
    extra = {"sim__control_period": 0.002} if loop == "sampled" else {}
    sc = pd_scenario(sim__loop=loop, **extra)
    ref = nnadapt.simulate(sc)
    got = nnadapt.simulate(sc, controller=mine.Pd())
    assert got.trace.columns == [c for c in ref.trace.columns]
    assert np.max(np.abs(traj(got) - traj(ref))) <= 1e-9
    assert got.metrics["rms_e_last5"] == pytest.approx(ref.metrics["rms_e_last5"], abs=1e-9)


def test_kind_python_in_a_scenario_with_options(mine):
    sc = pd_scenario()
    obj = sc.set(controller={"kind": "python", "object": "my_controllers:Pd", "options": {"kp": 16.0, "kd": 8.0}})
    assert "kind = \"python\"" in obj.to_toml()
    assert np.max(np.abs(traj(nnadapt.simulate(obj)) - traj(nnadapt.simulate(sc)))) <= 1e-9
    # Another gain through options really reaches the constructor.
    stiff = nnadapt.simulate(sc.set(controller={"kind": "python", "object": "my_controllers:Pd", "options": {"kp": 400.0, "kd": 40.0}}))
    assert stiff.metrics["rms_e_last5"].max() < nnadapt.simulate(sc).metrics["rms_e_last5"].max()


def test_the_adaptive_state_is_integrated_by_the_loop(mine):
    res = nnadapt.simulate(pd_scenario(), controller=mine.Pi())
    t, e = res.trace["t"], np.column_stack([res.trace[f"q_ref{i}"] - res.trace[f"q{i}"] for i in (1, 2)])
    # x(T) = ∫ e dt: RK4 of the loop against the trapezoid rule on the 1-ms trace.
    integral = np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)[:, None], axis=0)
    assert res.final_state == pytest.approx(integral, rel=1e-4, abs=1e-6)


def test_a_failing_python_controller_stops_the_run_with_its_message(mine):
    with pytest.raises(SimulationDiverged, match="the user's law failed") as ei:
        nnadapt.simulate(pd_scenario(), controller=mine.Broken())
    assert 0.5 <= ei.value.time <= 0.51


def test_protocol_violations_are_config_errors(mine):
    class NoCompute:
        nq, state_len = 2, 0

        def initial_state(self):
            return np.zeros(0)

    with pytest.raises(ConfigError, match="controller.compute: the controller object has no method `compute`"):
        nnadapt.simulate(pd_scenario(), controller=NoCompute())
    with pytest.raises(ConfigError, match="controller.nq: the controller object has nq = 7, the plant 2 joints"):
        nnadapt.simulate(pd_scenario(), controller=mine.Pd(nq=7))
    with pytest.raises(ConfigError, match="controller.object: could not import \"no_such_module\""):
        nnadapt.simulate(pd_scenario().set(controller={"kind": "python", "object": "no_such_module:X"}))
    assert isinstance(mine.Pd(), nnadapt.ControllerProtocol)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("needs a C compiler")
    lib = tmp_path_factory.mktemp("plugin") / "libpd_plugin.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-I", str(ROOT / "include"), str(ROOT / "examples/plugin/pd_plugin.c"), "-o", str(lib)], check=True)
    return lib


@pytest.mark.parametrize("loop", ["continuous", "sampled"])
def test_the_c_plugin_pd_gives_the_built_in_pd_trajectory(plugin, loop):
    extra = {"sim__control_period": 0.002} if loop == "sampled" else {}
    sc = pd_scenario(sim__loop=loop, **extra)
    got = nnadapt.simulate(sc.set(controller={"kind": "plugin", "library": str(plugin), "options": "kp=16 kd=8"}))
    assert np.max(np.abs(traj(got) - traj(nnadapt.simulate(sc)))) <= 1e-12


def test_plugins_run_in_parallel_batches_bit_identically(plugin):
    scs = [pd_scenario(name=f"r{i}", initial__q=[0.1 * i, -0.2]).set(controller={"kind": "plugin", "library": str(plugin), "options": "kp=16 kd=8"}) for i in range(4)]
    one = nnadapt.simulate_many(scs, trace=True, threads=1)
    two = nnadapt.simulate_many(scs, trace=True, threads=2)
    for a, b in zip(one, two):
        assert np.array_equal(a.trace.array, b.trace.array)


def test_plugin_errors_name_the_key(plugin, tmp_path):
    with pytest.raises(ConfigError, match=r"controller.options: .*refused them: unknown option at \"ki=1\""):
        nnadapt.simulate(pd_scenario().set(controller={"kind": "plugin", "library": str(plugin), "options": "ki=1"}))
    with pytest.raises(ConfigError, match="controller.library: .*could not be loaded"):
        nnadapt.simulate(pd_scenario().set(controller={"kind": "plugin", "library": str(tmp_path / "none.so")}))
    # A plugin library relative to the scenario file.
    (tmp_path / "p.toml").write_text(f'[controller]\nkind = "plugin"\nlibrary = "lib/{plugin.name}"\noptions = "kp=16 kd=8"\n[sim]\nhorizon = 0.5\n')
    (tmp_path / "lib").mkdir()
    shutil.copy(plugin, tmp_path / "lib" / plugin.name)
    assert nnadapt.simulate(nnadapt.load_scenario(tmp_path / "p.toml")).metrics["max_abs_u"].shape == (2,)


def test_the_trace_is_a_dataframe():
    pd = pytest.importorskip("pandas")
    pl = pytest.importorskip("polars")
    pa = pytest.importorskip("pyarrow")
    res = nnadapt.simulate(nnadapt.load_scenario("3b").set(sim__horizon=1.0))
    tr = res.trace
    for frame in (pd.DataFrame(tr), tr.to_pandas()):
        assert list(frame.columns) == tr.columns and frame.shape == (tr.nrow, len(tr.columns))
        assert all(str(d) == "float64" for d in frame.dtypes)
        assert np.array_equal(frame["q1"].to_numpy(), tr["q1"])
    for frame in (pl.DataFrame(tr), tr.to_polars()):
        assert frame.columns == tr.columns and frame.shape == (tr.nrow, len(tr.columns))
        assert all(d == pl.Float64 for d in frame.dtypes)
        assert np.array_equal(frame["u2"].to_numpy(), tr["u2"])
    table = pa.table(tr)
    assert table.column_names == tr.columns and table.num_rows == tr.nrow
    assert np.array_equal(table.column("t").to_numpy(), tr["t"])
    assert tr.to_arrow().equals(table)


def test_jupyter_shows_the_scenario_and_the_result():
    sc = nnadapt.load_scenario("3b").set(sim__horizon=1.0)
    html = sc._repr_html_()
    assert "<table>" in html and "3b" in html and "nn_adaptive" in html and "sines" in html
    res = nnadapt.simulate(sc, trace=False)
    html = res._repr_html_()
    assert res.metrics["verdict"].replace(">", "&gt;") in html and "bounds held: yes" in html
    assert html.count("<tr><th>joint ") == 2 and "rms_e_last5" in html and "overflow-x:auto" in html
