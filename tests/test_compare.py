"""Every controller through one harness: Scenario.with_controller and `nnadapt compare`."""

import csv
import json
import re
import sys

import numpy as np
import pytest

import nnadapt
from nnadapt import CONTROLLER_KINDS, ScenarioError, cli
from nnadapt.report import plots
from nnadapt.compare import _marked, csv_columns
from nnadapt.report.document import Best
from nnadapt.scenario import PAPER_DIR

from test_cli import nnadapt_cmd

SHORT = ["--set", "sim.horizon=3.0"]
COMMON = ["t", "q1", "q2", "qd1", "qd2", "q_ref1", "q_ref2", "qd_ref1", "qd_ref2", "u1", "u2"]
OWN_COLUMNS = {
    "pd": [], "computed_torque": [], "slotine_li": [f"p_hat{k}" for k in range(1, 6)], "lewis_nn": ["w_norm", "v_norm"],
    "operational_space": [],
    "nn_adaptive": [f"{g}{i}" for g in ("f_hat", "g_hat", "theta_f_norm", "theta_g_norm", "theta_g_min") for i in (1, 2)],
}
CSV_COLUMNS = (["experiment", "controller", "status", "message"]
               + [f"{m}_{i}" for m in ("rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u") for i in (1, 2)]
               + ["settle_time", "recovery_time", "bounds_held", "nsamples"])


def trace_table(folder):
    import pyarrow.parquet as pq

    return pq.read_table(folder / "trace.parquet")


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_controller_kinds_and_with_controller():
    assert CONTROLLER_KINDS == ("nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn", "operational_space")  # the registry's order
    sc = nnadapt.load_scenario("2a")
    assert sc.controller_kind == "nn_adaptive"
    sl = sc.with_controller("slotine_li", lambda_=np.array([3.0, 4.0]), gamma=2, model={"m2": 1.5})
    c = sl.to_dict()["controller"]
    assert sl.controller_kind == "slotine_li" and c["kind"] == "slotine_li"
    assert c["lambda"] == [3.0, 4.0] and c["gamma"] == 2.0 and c["kd"] == [20.0, 20.0]  # kd: the kind's default
    assert c["model"] == {"l1": 1.0, "l2": 1.0, "m1": 1.0, "m2": 1.5, "gravity": 9.81}  # others from the plant
    assert c["p_hat0"] == pytest.approx([2.5, 1.5, 1.5, 2.5 * 9.81, 1.5 * 9.81])  # the nominal model's parameters
    # The whole table is replaced: none of the paper controller's keys survive, and back again gives the defaults.
    assert "gamma_f" not in c
    back = sl.with_controller("nn_adaptive")
    assert back.to_dict()["controller"] == nnadapt.Scenario.from_dict({}).to_dict()["controller"]
    with pytest.raises(ScenarioError, match=r"2a: controller\.kind: unknown controller 'mpc'; expected one of "
                                            r"nn_adaptive, pd, computed_torque, slotine_li, lewis_nn, operational_space"):
        sc.with_controller("mpc")
    with pytest.raises(ScenarioError, match=r"controller\.kd: unknown key `kd`.*kind = \"pd\""):
        sc.with_controller("pd", kd=[1.0, 2.0])


def test_computed_torque_exact_model_gives_the_closed_form_error():
    """On 2a's nominal plant with the exact model, ë + 8ė + 16e = 0 per joint: a double root at −4,
    e(t) = (e0 + (ė0 + 4 e0) t) e^{−4t} with e0 = q_r − q(0) = −q(0), ė0 = −q̇(0) (q_r ≡ 0)."""
    sc = nnadapt.load_scenario("2a").set(sim__horizon=10.0).with_controller("computed_torque")
    assert sc.to_dict()["controller"]["gains"] == [[16.0, 8.0], [16.0, 8.0]]
    tr = nnadapt.simulate(sc).trace
    t = tr["t"]
    for i, (q0, qd0) in enumerate(((0.5, 2.0), (-0.5, 1.0)), start=1):
        e0, ed0 = -q0, -qd0
        expected = (e0 + (ed0 + 4 * e0) * t) * np.exp(-4 * t)
        assert np.max(np.abs((tr[f"q_ref{i}"] - tr[f"q{i}"]) - expected)) < 1e-6
    # A wrong model breaks the cancellation: the error no longer follows the closed form.
    off = nnadapt.simulate(sc.with_controller("computed_torque", model={"m2": 2.0})).trace
    assert np.max(np.abs(-off["q2"] - (0.5 + (-1.0 + 2.0) * t) * np.exp(-4 * t))) > 1e-3


def test_compare_end_to_end(tmp_path):
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", "2a", PAPER_DIR / "3c.toml", "--out", out, *SHORT)
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no progress display when not on a terminal; plain lines on stdout instead
    assert p.stdout.count(" -> ") == 2 * len(CONTROLLER_KINDS) and "2a/lewis_nn: RMS e last 5 s = [" in p.stdout
    rows = read_csv(out / "comparison.csv")
    assert list(rows[0]) == CSV_COLUMNS == csv_columns(2)
    assert [(r["experiment"], r["controller"]) for r in rows] == [(e, c) for e in ("2a", "3c") for c in CONTROLLER_KINDS]
    assert all(r["status"] == "ok" and r["message"] == "" and r["nsamples"] == "3001" for r in rows)
    for e in ("2a", "3c"):
        assert (out / e / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        for c in CONTROLLER_KINDS:
            d = out / e / c
            m = json.loads((d / "metrics.json").read_text())
            assert {"rms_e", "settle_time", "recovery_time", "max_abs_u"} <= set(m)
            assert trace_table(d).column_names == COMMON + OWN_COLUMNS[c]  # compare writes Parquet traces
            assert not (d / "FAILED.txt").exists()
    # Each baseline ran with its defaults, not the experiment's table.
    sl = json.loads((out / "3c/slotine_li/metrics.json").read_text())
    assert len(sl["final_p_hat"]) == 5 and "final_theta_f_norm" not in sl
    html = (out / "comparison.html").read_text()
    assert not re.search(r"""src=['"](?!data:)""", html)  # self-contained: every image embedded
    assert html.count("src='data:image/png;base64,") == 2
    assert "class=\"best\"" in html
    md = (out / "comparison.md").read_text()
    assert "](2a/comparison.png)" in md and "**" in md and "lowest, for errors" in md
    for c in CONTROLLER_KINDS:
        assert c in md and c in html
    # The summary names, per experiment, the controller with the lowest last-window RMS |e| in the CSV.
    for e in ("2a", "3c"):
        mine = [r for r in rows if r["experiment"] == e]
        best = min(mine, key=lambda r: float(r["rms_e_last5_1"]) ** 2 + float(r["rms_e_last5_2"]) ** 2)
        assert f"{e}: {best['controller']}" in md.split("## Summary")[1].split("\n\n")[1]


def test_nn_adaptive_row_is_the_paper_run(tmp_path):
    """The experiment's own controller keeps its own table: the nn_adaptive run of 2a is 2a itself."""
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", "2a", "--controllers", "nn_adaptive,pd", "--out", out, "--set", "sim.horizon=5.0")
    assert p.returncode == 0, p.stderr
    ref = nnadapt.simulate(nnadapt.load_scenario("2a").set(sim__horizon=5.0))
    assert json.loads((out / "2a/nn_adaptive/metrics.json").read_text()) == ref.metrics_json()
    # 2a's table equals the kind's defaults, so a setting shows that the table (with the --set on it) is kept.
    fast = nnadapt_cmd("compare", "2a", "--controllers", "nn_adaptive", "--out", tmp_path / "fast", "--set",
                       "sim.horizon=5.0", "--set", "controller.gamma_f=0.5")
    assert fast.returncode == 0, fast.stderr
    ref_fast = nnadapt.simulate(nnadapt.load_scenario("2a").set(sim__horizon=5.0, controller__gamma_f=0.5))
    m = json.loads((tmp_path / "fast/2a/nn_adaptive/metrics.json").read_text())
    assert m == ref_fast.metrics_json() and m["final_theta_f_norm"] != ref.metrics_json()["final_theta_f_norm"]
    rows = read_csv(out / "comparison.csv")
    assert [r["controller"] for r in rows] == ["nn_adaptive", "pd"]  # the order asked for
    row = rows[0]
    for i in (1, 2):
        for m in ("rms_e", "max_abs_e", "rms_e_last5", "max_abs_e_last5", "max_abs_u"):
            assert float(row[f"{m}_{i}"]) == ref.metrics[m][i - 1]  # exact: the CSV writes every digit
    assert float(row["settle_time"]) == ref.metrics["settle_time"] == 3.325 and row["recovery_time"] == ""
    assert rows[1]["settle_time"] == ""  # PD without gravity compensation never settles on the upright target
    assert trace_table(out / "2a/nn_adaptive").column("q1").to_numpy()[-1] == ref.trace["q1"][-1]


def test_failed_run_is_a_row_and_exit_1(tmp_path):
    """An experiment whose own controller is slotine_li with a huge Γ: that run diverges (its table is
    kept), the other controllers run with their defaults, and 2b is untouched."""
    text = (PAPER_DIR / "2a.toml").read_text()
    own = text[:text.index("[controller]")] + '[controller]\nkind = "slotine_li"\ngamma = 1e12\n\n' + text[text.index("[sim]"):]
    f = tmp_path / "wild.toml"
    f.write_text(own)
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", f, "2b", "--out", out, *SHORT)
    assert p.returncode == 1
    assert "nnadapt: run failed: wild/slotine_li: " in p.stderr and "simulation stopped at t = " in p.stderr
    assert "Traceback" not in p.stderr
    rows = {(r["experiment"], r["controller"]): r for r in read_csv(out / "comparison.csv")}
    assert len(rows) == 2 * len(CONTROLLER_KINDS)
    bad = rows[("wild", "slotine_li")]
    assert bad["status"] == "failed" and "simulation stopped" in bad["message"] and bad["rms_e_1"] == ""
    assert all(r["status"] == "ok" for k, r in rows.items() if k != ("wild", "slotine_li"))
    assert "simulation stopped" in (out / "wild/slotine_li/FAILED.txt").read_text()
    assert not (out / "wild/slotine_li/metrics.json").exists()
    assert (out / "wild/pd/metrics.json").exists() and (out / "2b/slotine_li/trace.parquet").exists()
    md = (out / "comparison.md").read_text()
    assert "| slotine_li | failed |" in md and "slotine_li failed: " in md
    assert (out / "comparison.html").exists()


def test_bad_input_refused_before_running(tmp_path, monkeypatch, capsys):
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", "2a", "--controllers", "pd,mpc", "--out", out)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert ("--controllers: unknown 'mpc'; expected a comma-separated subset of "
            "nn_adaptive, pd, computed_torque, slotine_li, lewis_nn, operational_space, nn_adaptive_tuned") in p.stderr
    p = nnadapt_cmd("compare", "--only", "2a,9z", "--out", out)
    assert p.returncode == 2 and "--only: unknown '9z'" in p.stderr
    # A --set that is invalid for the experiment's own controller is caught with its key path.
    p = nnadapt_cmd("compare", "2a", "--set", "controller.lambda=[1.0, 1.0]", "--out", out)
    assert p.returncode == 2 and "controller.lambda: unknown key" in p.stderr
    assert not out.exists()
    out.mkdir()
    (out / "keep.txt").write_text("x")
    p = nnadapt_cmd("compare", "2a", "--out", out, *SHORT)
    assert p.returncode == 2 and "folder is not empty (use --force" in p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["keep.txt"]
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import fails as if not installed
    assert cli.main(["compare", "2a", "--out", str(tmp_path / "m")]) == 2
    assert "figures need matplotlib" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_default_files_only_and_set_before_the_switch(tmp_path):
    """No FILE: the paper's experiments; --only picks some; --set reaches every controller's run."""
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", "--only", "2b", "--controllers", "pd,lewis_nn", "--out", out,
                    "--set", "sim.horizon=1.0", "--set", "sim.trace_every=10")
    assert p.returncode == 0, p.stderr
    rows = read_csv(out / "comparison.csv")
    assert [(r["experiment"], r["controller"]) for r in rows] == [("2b", "pd"), ("2b", "lewis_nn")]
    assert all(r["nsamples"] == "1001" for r in rows)
    assert trace_table(out / "2b/lewis_nn").num_rows == 101 and not (out / "2b/lewis_nn/trace.csv").exists()


def test_best_marking_and_figures_of_every_controller():
    cells = _marked([0.3, None, 0.1, 0.1, 2.0], lambda v: f"{v:g}", "never")
    assert cells == ["0.3", "never", "0.1", "0.1", "2"]
    assert [isinstance(c, Best) for c in cells] == [False, False, True, True, False]  # ties all best; None never
    assert _marked([None, None], str, "never") == ["never", "never"]
    sc = nnadapt.load_scenario("3c").set(sim__horizon=1.0)
    runs = [(k, nnadapt.simulate(sc if k == "nn_adaptive" else sc.with_controller(k))) for k in CONTROLLER_KINDS]
    for _, r in runs:
        assert plots.experiment_figure(r)[:4] == b"\x89PNG"  # each controller's own panels, or none
    assert plots.comparison_figure(runs + [("broken", RuntimeError("x"))], "3c")[:4] == b"\x89PNG"


def test_reproduce_refuses_another_controller(tmp_path):
    """reproduce's claims read the paper controller's signals: another kind is bad input, before anything is written."""
    from nnadapt.reproduce import reproduce

    with pytest.raises(nnadapt.ConfigError, match=r"2a\.toml: controller\.kind: expected \"nn_adaptive\".*got \"pd\""):
        reproduce(tmp_path / "r", ids=["2a"], overrides=['controller={kind = "pd"}'])
    assert not (tmp_path / "r").exists()
