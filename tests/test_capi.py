"""The controller outside the simulator: the C ABI (built with cargo,
examples and tests compiled with the system C compiler against the
committed header), the Python stepping object, and saved states."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nnadapt

ROOT = Path(__file__).resolve().parent.parent
CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")
SAMPLED = ['sim.loop="sampled"', "sim.control_period=0.005"]


@pytest.fixture(scope="module")
def libnnadapt(capi_dir) -> Path:
    """The static library (conftest.py's `capi_dir`)."""
    lib = capi_dir / "libnnadapt.a"
    assert lib.exists()
    return lib


def compile_c(src: Path, lib: Path, out: Path) -> Path:
    subprocess.run([CC, "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(ROOT / "include"), str(src), str(lib),
                    "-lm", "-lpthread", "-ldl", "-o", str(out)], check=True)
    return out


def kind_files(tmp_path: Path) -> list[Path]:
    """3b under every controller kind, as scenario files."""
    base = nnadapt.load_scenario("3b")
    out = []
    for kind in nnadapt.CONTROLLER_KINDS:
        p = tmp_path / f"{kind}.toml"
        p.write_text((base if kind == "nn_adaptive" else base.with_controller(kind)).to_toml())
        out.append(p)
    return out


def test_c_abi_statuses_allocations_and_state(libnnadapt, tmp_path):
    """tests/c/test_capi.c: zero allocations in 10,000 steps of every kind (interposed
    malloc), every error status, err NUL-terminated and never overrun, state round trips."""
    exe = compile_c(ROOT / "tests" / "c" / "test_capi.c", libnnadapt, tmp_path / "test_capi")
    p = subprocess.run([str(exe), *map(str, kind_files(tmp_path))], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    last = p.stdout.strip().splitlines()[-1]
    passed = int(last.split()[0])
    assert last.endswith(" 0 failed") and passed > 100, p.stdout


@pytest.mark.parametrize("kind", ["nn_adaptive", "slotine_li", "lewis_nn"])
def test_three_front_ends_give_one_trajectory(libnnadapt, tmp_path, kind):
    """examples/c/simulate.c (the arm in C, the controller through the C ABI),
    the simulator's sampled loop and the Python stepping object (with the same
    plant written in numpy) agree within 1e-12 rad over 40 s of 3b."""
    base = nnadapt.load_scenario("3b")
    sc = base if kind == "nn_adaptive" else base.with_controller(kind)
    path = tmp_path / "sc.toml"
    path.write_text(sc.to_toml())
    exe = compile_c(ROOT / "examples" / "c" / "simulate.c", libnnadapt, tmp_path / "simulate")
    p = subprocess.run([str(exe), str(path), "0.005", str(tmp_path / "c.csv")], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "final error" in p.stdout
    c = np.loadtxt(tmp_path / "c.csv", delimiter=",")
    tr = nnadapt.simulate(sc.with_overrides(SAMPLED)).trace
    sim = np.column_stack([tr[k] for k in ("t", "q1", "q2", "qd1", "qd2", "u1", "u2")])
    assert c.shape == sim.shape
    assert np.abs(c[:, 1:5] - sim[:, 1:5]).max() <= 1e-12
    assert np.abs(c[:, 5:] - sim[:, 5:]).max() <= 1e-9 * max(1.0, np.abs(sim[:, 5:]).max())

    # The Python stepping object on the C loop's own states gives the C loop's torques.
    ctl = nnadapt.Controller.from_scenario(sc)
    for row in c[:2000]:
        t, q, qd = row[0], row[1:3], row[3:5]
        qr = [np.sin(t) + np.sin(2 * t), np.cos(t) + np.cos(2 * t)]
        qdr = [np.cos(t) + 2 * np.cos(2 * t), -np.sin(t) - 2 * np.sin(2 * t)]
        qddr = [-np.sin(t) - 4 * np.sin(2 * t), -np.cos(t) - 4 * np.cos(2 * t)]
        u = ctl.step(t, q, qd, qr, qdr, qddr, 0.005)
        assert np.abs(u - row[5:]).max() <= 1e-12 * max(1.0, np.abs(row[5:]).max())


def test_realtime_loop_runs_and_reports(libnnadapt, tmp_path):
    exe = compile_c(ROOT / "examples" / "c" / "realtime_loop.c", libnnadapt, tmp_path / "realtime_loop")
    p = subprocess.run([str(exe), str(ROOT / "scenarios" / "paper" / "3a.toml"), "0.3"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "300 periods of 1000 us" in p.stdout and "0 failed steps" in p.stdout
    for what in ("step latency", "wake-up jitter"):
        line = next(ln for ln in p.stdout.splitlines() if ln.startswith(what))
        assert all(k in line for k in ("p50", "p99", "p99.9", "max"))


def test_python_controller_errors_and_state():
    ctl = nnadapt.Controller.from_scenario(nnadapt.load_scenario("3b"))
    assert (ctl.kind, ctl.nq, ctl.state_len) == ("nn_adaptive", 2, 72)
    z = np.zeros(2)
    with pytest.raises(ValueError, match=r"qd: expected shape \(2,\), got \(3,\)"):
        ctl.step(0.0, z, np.zeros(3), z, z, z, 1e-3)
    s0 = ctl.state
    with pytest.raises(nnadapt.StepError) as e:
        ctl.step(0.0, [np.nan, 0.0], z, z, z, z, 1e-3)
    assert e.value.status == "non_finite_input" and isinstance(e.value, nnadapt.NnadaptError)
    np.testing.assert_array_equal(ctl.state, s0)
    ctl.step(0.0, [0.5, -0.5], [2.0, 1.0], z, z, z, 0.01)
    assert not np.array_equal(ctl.state, s0)
    ctl.reset()
    np.testing.assert_array_equal(ctl.state, s0)
    with pytest.raises(ValueError, match="state: expected 72 values, got 3"):
        ctl.set_state([1.0, 2.0, 3.0])
    with pytest.raises(nnadapt.ConfigError, match=r"controller.g_min"):
        nnadapt.Controller.from_scenario(nnadapt.load_scenario("3b").set(controller__g_min=9.0))


def test_saved_state_starts_the_next_run(tmp_path):
    """`run --save-state` then `run --initial-state`: the second run's first weight norm is
    the first run's last; a state of another controller kind is refused (exit 2, file and key)."""
    nn = [sys.executable, "-m", "nnadapt.cli"]
    sc = str(ROOT / "scenarios" / "paper" / "3b.toml")
    state = tmp_path / "learned.json"
    p = subprocess.run([*nn, "run", sc, "--out", str(tmp_path / "a"), "--set", "sim.horizon=5.0", "--save-state", str(state)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    doc = json.loads(state.read_text())
    assert doc["controller"] == "nn_adaptive" and len(doc["state"]) == 72
    p = subprocess.run([*nn, "run", sc, "--out", str(tmp_path / "b"), "--set", "sim.horizon=5.0", "--initial-state", str(state)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    first = np.genfromtxt(tmp_path / "a" / "3b" / "trace.csv", delimiter=",", names=True)
    second = np.genfromtxt(tmp_path / "b" / "3b" / "trace.csv", delimiter=",", names=True)
    assert second["theta_f_norm1"][0] == pytest.approx(first["theta_f_norm1"][-1], rel=1e-11)
    # The Python object loads it too.
    ctl = nnadapt.Controller.from_scenario(nnadapt.load_scenario("3b"))
    ctl.load_state(state)
    np.testing.assert_allclose(ctl.state, doc["state"], rtol=0, atol=0)
    # Another kind's controller refuses it.
    doc["controller"] = "slotine_li"
    state.write_text(json.dumps(doc))
    p = subprocess.run([*nn, "run", sc, "--out", str(tmp_path / "c"), "--initial-state", str(state)], capture_output=True, text=True)
    assert p.returncode == 2
    assert f"{state}: controller: the state is of a 'slotine_li' controller, this run's is 'nn_adaptive'" in p.stderr
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("kind", ["nn_adaptive", "computed_torque", "slotine_li"])
def test_c_abi_drives_a_chain_plant_as_the_python_controller_does(libnnadapt, kind):
    """A Panda scenario (bundled URDF, compiled into the library) through the shared library, by
    ctypes: the same torques, bit for bit, as nnadapt.Controller over a few steps."""
    import ctypes

    so = libnnadapt.with_suffix(".so")
    lib = ctypes.CDLL(str(so))
    lib.nnadapt_controller_nq.restype = ctypes.c_size_t
    sc = nnadapt.load_scenario(ROOT / "scenarios" / "panda" / "payload.toml")
    if kind != "nn_adaptive":
        sc = sc.with_controller(kind)
    text = sc.to_toml()
    handle, err = ctypes.c_void_p(), ctypes.create_string_buffer(512)
    assert lib.nnadapt_controller_from_toml(text.encode(), ctypes.byref(handle), err, 512) == 0, err.value
    try:
        assert lib.nnadapt_controller_nq(handle) == 7
        py = nnadapt.Controller.from_scenario(sc)
        dbl = ctypes.POINTER(ctypes.c_double)
        rng = np.random.default_rng(5)
        for k in range(5):
            q, qd, r, rd, rdd = (np.ascontiguousarray(rng.uniform(-1, 1, 7)) for _ in range(5))
            tau = np.zeros(7)
            args = [x.ctypes.data_as(dbl) for x in (q, qd, r, rd, rdd)]
            assert lib.nnadapt_controller_step(handle, ctypes.c_double(k * 2.5e-4), *args, ctypes.c_double(2.5e-4),
                                               tau.ctypes.data_as(dbl)) == 0
            assert np.array_equal(tau, py.step(k * 2.5e-4, q, qd, r, rd, rdd, 2.5e-4)), k
    finally:
        lib.nnadapt_controller_free(handle)
