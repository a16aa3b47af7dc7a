"""nnadapt margins: the bisection finds a threshold known in advance to the stated tolerance, a
non-monotone axis is reported as such, a kill -9 of the driver and a rerun give the uninterrupted
margins, the folder rules of a study, bad files are exit 2, and load_margins gives the table."""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import nnadapt
from nnadapt.studies import margins, margins_report

from test_cli import nnadapt_cmd

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["sim.loop=\"sampled\"", "sim.control_period=0.002", "sim.horizon=0.5", "events=[]", "sim.metrics_window=0.2"]

MODULE = textwrap.dedent('''
    import numpy as np

    class Bump:
        """u = (level, 0) when 1 < a < 2, else 0: a criterion max_abs_u <= level/2 holds on [0, 1] and [2, 3]."""
        def __init__(self, nq=2, a=0.0, level=60.0):
            self.nq, self.state_len = nq, 0
            self.u = np.array([level if 1.0 < a < 2.0 else 0.0] + [0.0] * (nq - 1))
        def initial_state(self):
            return np.zeros(0)
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref, state):
            return self.u, np.zeros(0)
''')


@pytest.fixture(scope="module")
def bump(importable):
    return importable("margin_controllers", MODULE)


def margins_file(path: Path, body: str, sets=SHORT, controllers='["own"]') -> Path:
    path.write_text(textwrap.dedent(f'''
        [margins]
        scenarios = ["{ROOT / 'scenarios/paper/3c.toml'}"]
        set = {list(sets)!r}
        controllers = {controllers}
    ''') + textwrap.dedent(body))
    return path


def search_here(spec):
    """The search with its runs evaluated in this process (the bisection under test, not Dask)."""
    have = {}

    def run(points):
        for r in margins.evaluate(spec, points):
            have[r["id"]] = r

    return margins.search(spec, have, run), have


def first_torque() -> float:
    """max_i |u_i(0)|: the sample-0 command, which no torque limit changes (the state is x(0))."""
    sc = nnadapt.load_scenario("3c", overrides=SHORT)
    res = nnadapt.simulate(sc)
    return float(max(abs(res.trace["u1"][0]), abs(res.trace["u2"][0])))


@pytest.mark.parametrize("integer", [False, True])
def test_bisection_finds_a_known_threshold_to_the_tolerance(tmp_path, integer):
    # With u clipped at ±ℓ, max_abs_u <= c holds for every ℓ <= c and fails for every c < ℓ < |u(0)|:
    # sample 0 is clipped to ℓ itself. The margin along ℓ is c exactly.
    u0 = first_torque()
    c = 0.37 * u0
    tol = 0.05
    p = margins_file(tmp_path / "m.toml", f'''
        criteria = [{{ metric = "max_abs_u", max = {c!r} }}]
        [[margins.axis]]
        key = "actuators.torque_limit"
        from = 1
        to = {math.floor(0.95 * u0)}
        integer = {str(integer).lower()}
        tolerance = {tol}
    ''')
    spec = margins.load_margins_spec(p)
    searches, have = search_here(spec)
    (s,) = searches.values()
    assert s.verdict == "margin" and s.monotone
    if integer:
        assert (s.lo, s.hi) == (math.floor(c), math.floor(c) + 1)
    else:
        assert s.lo <= c < s.hi and s.hi - s.lo <= tol
    assert len(have) <= spec.scan + math.ceil(math.log2(u0 / tol)) + 1  # a bisection, not a sweep


def test_a_non_monotone_axis_is_reported_with_its_first_failing_value(tmp_path, bump):
    p = margins_file(tmp_path / "m.toml", '''
        criteria = [{ metric = "max_abs_u", max = 30.0 }]
        [[margins.axis]]
        key = "controller.options.a"
        from = 0.0
        to = 3.0
        tolerance = 0.01
    ''', sets=SHORT + ['controller={ kind = "python", object = "margin_controllers:Bump", options = { a = 0.0 } }'])
    spec = margins.load_margins_spec(p)
    searches, have = search_here(spec)
    (s,) = searches.values()
    assert not s.monotone  # the scan's 1.5 fails, its 2.25 holds again
    assert s.lo <= 1.0 < s.hi and s.hi - s.lo <= 0.01
    (row,) = margins_report.rows(spec, searches, _points(spec, have))
    assert row["verdict"] == "margin (not monotone)" and row["monotone"] is False
    assert row["criterion"] == "max_abs_u <= 30"


def _points(spec, have):
    out = {}
    for k in have:
        b, c, a, x = json.loads(k)
        out.setdefault((b, c, a), {})[x] = margins.judged(spec, have, (b, c, a), x)
    return out


def test_relative_criteria_and_the_two_ends(tmp_path):
    # A relative bound reads "x times its own value at from": at from it holds by definition (1 <= 2).
    p = margins_file(tmp_path / "m.toml", '''
        criteria = [{ metric = "rms_e", max = 2.0, relative = true }, { metric = "max_abs_u", max = 1e-6 }]
        [[margins.axis]]
        key = "sensors.position_noise"
        from = 0.0
        to = 0.001
    ''')
    spec = margins.load_margins_spec(p)
    (s,) = search_here(spec)[0].values()
    assert s.verdict == "fails at from" and s.lo is None and s.hi == 0.0  # max_abs_u <= 1e-6 fails everywhere
    p2 = margins_file(tmp_path / "m2.toml", '''
        criteria = [{ metric = "rms_e", max = 1e9, relative = true }]
        [[margins.axis]]
        key = "sensors.position_noise"
        from = 0.0
        to = 0.001
    ''')
    (s,) = search_here(margins.load_margins_spec(p2))[0].values()
    assert s.verdict == "holds to the end" and s.lo == 0.001 and s.hi is None


FILE = '''
    description = "for the kill test"
    scan = 7
    chunk = 1
    criteria = [{ metric = "rms_e_last5", max = 1.5, relative = true }]
    [[margins.axis]]
    key = "actuators.delay"
    from = 0
    to = 60
    integer = true
    [[margins.axis]]
    key = "sensors.position_noise"
    from = 0.0
    to = 0.05
    tolerance = 0.0005
    [[margins.axis]]
    key = ["uncertainty.0.coeff", "uncertainty.2.coeff"]
    op = "scale"
    from = 1.0
    to = 40.0
    tolerance = 0.2
'''
LONGER = ["sim.loop=\"sampled\"", "sim.control_period=0.002", "sim.horizon=4.0", "events.0.t=2.0", "sim.metrics_window=1.0",
          "seed=4"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mref")
    p = margins_file(tmp / "m.toml", FILE, sets=LONGER, controllers='["nn_adaptive_tuned", "pd", "slotine_li"]')
    r = nnadapt_cmd("margins", p, "--out", tmp / "ref", "--workers", "2")
    assert r.returncode == 0, r.stderr
    return p, tmp / "ref"


def test_the_folder_holds_the_table_the_report_and_the_points(uninterrupted):
    p, out = uninterrupted
    csv = (out / "margins.csv").read_text().splitlines()
    assert csv[0] == ",".join(margins_report.COLUMNS)
    assert len(csv) == 1 + 3 * 3
    html = (out / "margins.html").read_text()
    assert html.count("data:image/png;base64,") == 2 * 3 and " src='http" not in html
    assert "| 3c | pd | actuators.delay |" in (out / "margins.md").read_text()
    for frame, n in (("pandas", 9), ("polars", 9), ("arrow", 9)):
        assert len(nnadapt.load_margins(out, frame=frame)) == n
    df = nnadapt.load_margins(out)
    assert list(df.columns) == list(margins_report.COLUMNS)
    assert str(df["margin"].dtype) == "float64" and str(df["monotone"].dtype) == "bool" and str(df["runs"].dtype) == "int64"
    assert set(df["controller"]) == {"nn_adaptive_tuned", "pd", "slotine_li"}
    # A rerun on the finished folder runs nothing and writes the same table.
    r = nnadapt_cmd("margins", p, "--out", out, "--workers", "1")
    assert r.returncode == 0 and "runs already done" in r.stdout
    assert (out / "margins.csv").read_text().splitlines() == csv


def test_resume_after_kill_9_of_the_driver_gives_the_uninterrupted_margins(tmp_path, uninterrupted):
    p, ref = uninterrupted
    exe = Path(sys.executable).with_name("nnadapt")
    out = tmp_path / "killed"
    proc = subprocess.Popen([str(exe), "margins", str(p), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.monotonic()
    while not list((out / "points").glob("part-*.json")):
        assert proc.poll() is None, "the margins ended before the kill"
        assert time.monotonic() - t0 < 120
        time.sleep(0.01)
    time.sleep(random.uniform(0.0, 0.3))
    os.kill(proc.pid, signal.SIGKILL)
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # its orphaned local cluster
    except ProcessLookupError:
        pass
    proc.wait()
    nref = len(list((ref / "points").glob("part-*.json")))
    done = len(list((out / "points").glob("part-*.json")))
    assert 0 < done < nref, "the kill came too late to test anything"
    assert not (out / "margins.csv").exists()
    r = nnadapt_cmd("margins", p, "--out", out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert "runs already done" in r.stdout
    assert (out / "margins.csv").read_text() == (ref / "margins.csv").read_text()
    assert not list((out / "points").glob(".*"))


def test_other_margins_in_the_folder_are_refused_unless_force(tmp_path, uninterrupted):
    p, _ = uninterrupted
    out = tmp_path / "o"
    q = tmp_path / "q.toml"
    q.write_text(p.read_text().replace("scan = 7", "scan = 3").replace('"pd", "slotine_li"', '"pd"'))
    assert nnadapt_cmd("margins", q, "--out", out, "--workers", "1").returncode == 0
    r = nnadapt_cmd("margins", p.parent / "m.toml", "--out", out, "--workers", "1")
    assert r.returncode == 2 and "holds other margins" in r.stderr
    (out / "mine.txt").write_text("kept")
    r = nnadapt_cmd("margins", p.parent / "m.toml", "--out", out, "--workers", "2", "--force")
    assert r.returncode == 0, r.stderr
    assert (out / "mine.txt").read_text() == "kept"  # --force removes nnadapt's margins files only
    assert (out / "margins.csv").read_text() == (uninterrupted[1] / "margins.csv").read_text()
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "mine.txt").write_text("not margins")
    r = nnadapt_cmd("margins", q, "--out", tmp_path / "x", "--workers", "1")
    assert r.returncode == 2 and "holds no margins" in r.stderr
    r = nnadapt_cmd("margins", q.with_name("nothing.toml"), "--out", out)
    assert r.returncode == 2


@pytest.mark.parametrize("edit, key", [
    (lambda s: s.replace('controllers = ["own"]', 'controllers = ["nn_adaptve"]'), "margins.controllers[0]"),
    (lambda s: s.replace('metric = "max_abs_u"', 'metric = "max_abs_q"'), "margins.criteria[0].metric"),
    (lambda s: s.replace("max = 5.0", "max = 5.0, min = 1.0"), "margins.criteria[0]"),
    (lambda s: s.replace("to = 0.01", "to = 0.0"), "margins.axis[0].to"),
    (lambda s: s.replace("from = 0.0", "from = 0.5").replace("integer = false", "integer = true"), "margins.axis[0].from"),
    (lambda s: s.replace("[[margins.axis]]", "[[margins.axes]]"), "margins.axes"),
    (lambda s: s.replace('key = "sensors.position_noise"', 'key = "sensors.position_nois"'), "sensors.position_nois"),
])
def test_bad_margins_files_are_exit_2_naming_the_file_and_key(tmp_path, edit, key):
    p = margins_file(tmp_path / "m.toml", '''
        criteria = [{ metric = "max_abs_u", max = 5.0 }]
        [[margins.axis]]
        key = "sensors.position_noise"
        from = 0.0
        to = 0.01
        integer = false
    ''')
    p.write_text(edit(p.read_text()))
    r = nnadapt_cmd("margins", p, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert str(p) in r.stderr and key in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_load_margins_of_a_folder_without_margins_says_so(tmp_path):
    with pytest.raises(nnadapt.OutputError, match="no margins here"):
        nnadapt.load_margins(tmp_path)
