"""Figures like the paper's Figures 2 and 3, and controller comparisons (matplotlib, headless PNG)."""

from __future__ import annotations

import io
import os
from typing import Mapping, Sequence

import numpy as np

from nnadapt.result import Result


def pyplot():
    try:
        import matplotlib
    except ImportError:
        from nnadapt.exceptions import NnadaptError

        raise NnadaptError("figures need matplotlib: pip install 'nnadapt[plot]' (or matplotlib)") from None

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _events(res: Result) -> list[float]:
    return [float(e["t"]) for e in res.scenario.to_dict().get("events", [])]


def _mark(ax, res: Result) -> None:
    for te in _events(res):
        ax.axvline(te, color="0.4", ls="--", lw=0.8)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    pyplot().close(fig)
    return buf.getvalue()


def _controller_panels(tr, n: int) -> list[tuple[str, list[tuple[str, str, str]]]]:
    """The controller's own signals, by the trace columns it records: (y label,
    [(column, legend label, line style)]) per panel; none for PD and computed torque."""
    j = range(1, n + 1)
    if "theta_f_norm1" in tr:  # nn_adaptive
        return [(r"$|\theta_{fi}|$, $|\theta_{gi}|$", [(f"theta_f_norm{i}", f"|θ_f|{i}", "-") for i in j]
                 + [(f"theta_g_norm{i}", f"|θ_g|{i}", ":") for i in j]),
                (r"$\hat g_i = \theta_{gi}^T\psi_i$", [(f"g_hat{i}", f"ĝ{i}", "-") for i in j])]
    if "p_hat1" in tr:  # slotine_li
        k = sum(c.startswith("p_hat") for c in tr)
        return [(r"$\hat p$", [(f"p_hat{i}", f"p̂{i}", "-") for i in range(1, k + 1)])]
    if "w_norm" in tr:  # lewis_nn
        return [(r"$\|\hat W\|_F$, $\|\hat V\|_F$", [("w_norm", "|Ŵ|", "-"), ("v_norm", "|V̂|", ":")])]
    return []


def joint_names(res: Result) -> list[str]:
    """The joints' names (a chain's from its model; q1, q2 for the two-link arm)."""
    names = res.scenario.to_dict().get("plant", {}).get("joints")
    return list(names) if names else [f"q{i}" for i in range(1, res.scenario.nq + 1)]


def experiment_figure(res: Result, title: str | None = None) -> bytes:
    """One experiment: q and q_r in one panel per joint (small multiples, two columns, shared
    time axis, labelled with the joint's name), then the errors, the torques and the
    controller's own signals (weight norms and ĝ_i, p̂, or |Ŵ|, |V̂|); the payload change
    marked by a dashed line. Readable for 1 to 12 joints. PNG bytes."""
    plt = pyplot()
    tr = res.trace
    n = res.scenario.nq
    names = joint_names(res)
    t = tr["t"]
    extra = _controller_panels(tr, n)
    j = range(1, n + 1)
    panels = [("error $e_i = q_{ri} - q_i$ [rad]", [(tr[f"q_ref{i}"] - tr[f"q{i}"], f"e{i}", "-") for i in j]),
              ("torque $u_i$ [N·m]", [(tr[f"u{i}"], f"u{i}", "-") for i in j])]
    panels += [(label, [(tr[c], name, ls) for c, name, ls in lines]) for label, lines in extra]
    joint_rows = (n + 1) // 2
    rows = joint_rows + (len(panels) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.3 * rows), sharex=True, squeeze=False)
    for i in j:
        ax = axes.flat[i - 1]
        ax.plot(t, tr[f"q_ref{i}"], "k--", lw=1, label=f"$q_{{r{i}}}$")
        ax.plot(t, tr[f"q{i}"], lw=1.3, label=f"$q_{{{i}}}$")
        ax.set_title(f"joint {i}: {names[i - 1]}" if names[i - 1] != f"q{i}" else f"joint {i}", fontsize=9)
        ax.set_ylabel("[rad]")
        ax.legend(loc="upper right", fontsize=7)
    if n % 2:
        axes.flat[n].set_visible(False)
    first = 2 * joint_rows
    for ax, (label, lines) in zip(axes.flat[first:], panels):
        for y, name, ls in lines:
            ax.plot(t, y, lw=1.1, ls=ls, label=name)
        ax.set_ylabel(label, fontsize=8)
        ax.legend(loc="upper right", fontsize=7, ncol=2 if n <= 6 else 3)
    for k in range(first + len(panels), axes.size):
        axes.flat[k].set_visible(False)
    for ax in axes.flat:
        _mark(ax, res)
        ax.grid(alpha=0.3)
    for ax in axes.flat:  # the time axis under every bottom-most visible panel
        ax.tick_params(labelbottom=True)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title or res.scenario.name)
    fig.tight_layout()
    return _png(fig)


def comparison_figure(runs: Sequence[tuple[str, Result | Exception]], title: str) -> bytes:
    """Controllers on one experiment, one row per joint (small multiples, labelled with the
    joint's name): e_i(t) = q_ri − q_i (left) and u_i(t) (right), one colour per controller,
    named in the legend; a failed run is named "(failed)" and drawn nowhere. 1 to 12 joints."""
    plt = pyplot()
    ok = [r for _, r in runs if isinstance(r, Result)]
    n = ok[0].scenario.nq if ok else 2
    names = joint_names(ok[0]) if ok else [f"q{i}" for i in range(1, n + 1)]
    fig, axes = plt.subplots(n, 2, figsize=(11, 1.2 + 2.0 * n), sharex=True, squeeze=False)
    for k, (label, r) in enumerate(runs):
        colour = f"C{k % 10}"
        if not isinstance(r, Result):
            axes[0, 0].plot([], [], color=colour, label=f"{label} (failed)")
            continue
        tr = r.trace
        for i in range(1, n + 1):
            axes[i - 1, 0].plot(tr["t"], tr[f"q_ref{i}"] - tr[f"q{i}"], color=colour, lw=1, label=label if i == 1 else None)
            axes[i - 1, 1].plot(tr["t"], tr[f"u{i}"], color=colour, lw=1)
    for i in range(1, n + 1):
        name = f"joint {i}" + (f": {names[i - 1]}" if names[i - 1] != f"q{i}" else "")
        axes[i - 1, 0].set_ylabel(f"$e_{{{i}}}$ [rad]")
        axes[i - 1, 1].set_ylabel(f"$u_{{{i}}}$ [N·m]")
        axes[i - 1, 0].set_title(name, fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    for ax in axes.flat:
        if ok:
            _mark(ax, ok[0])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def has_task_space(res) -> bool:
    """Whether a run followed an end-effector frame (its trace has ``ee_x``...)."""
    return isinstance(res, Result) and res.trace is not None and "ee_x" in res.trace


def task_space_figure(runs: Sequence[tuple[str, Result | Exception]], title: str) -> bytes:
    """The end effector of every controller on one experiment: the path seen from above (x–y) and
    from the side (x–z) against its reference (black, dashed), and the position error |p_r − p| over
    time in millimetres (log scale). Runs without a frame or that failed are left out."""
    plt = pyplot()
    ok = [(label, r) for label, r in runs if has_task_space(r)]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), squeeze=False)
    top, side, err = axes[0]
    if ok:
        tr = ok[0][1].trace
        top.plot(tr["ee_ref_x"], tr["ee_ref_y"], "k--", lw=1.2, label="reference", zorder=10)
        side.plot(tr["ee_ref_x"], tr["ee_ref_z"], "k--", lw=1.2, zorder=10)
        frame = ok[0][1].metrics.get("ee_frame", "frame")
    else:
        frame = "frame"
    for k, (label, r) in enumerate(runs):
        colour = f"C{k % 10}"
        if not has_task_space(r):
            top.plot([], [], color=colour, label=f"{label} ({'failed' if not isinstance(r, Result) else 'no frame'})")
            continue
        tr = r.trace
        top.plot(tr["ee_x"], tr["ee_y"], color=colour, lw=1, label=label)
        side.plot(tr["ee_x"], tr["ee_z"], color=colour, lw=1)
        e = np.sqrt((tr["ee_ref_x"] - tr["ee_x"]) ** 2 + (tr["ee_ref_y"] - tr["ee_y"]) ** 2 + (tr["ee_ref_z"] - tr["ee_z"]) ** 2)
        err.semilogy(tr["t"], np.maximum(1e3 * e, 1e-6), color=colour, lw=1)
        _mark(err, r)
    for ax, (xl, yl) in ((top, ("x [m]", "y [m]")), (side, ("x [m]", "z [m]"))):
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    top.set_title(f"{frame}: from above", fontsize=9, loc="left")
    side.set_title(f"{frame}: from the side", fontsize=9, loc="left")
    err.set_title(f"{frame}: position error", fontsize=9, loc="left")
    err.set_xlabel("t [s]")
    err.set_ylabel("|p_r − p| [mm]")
    err.grid(alpha=0.3, which="both")
    top.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def summary_figure(results: Sequence[tuple[str, Result | Exception]], title: str) -> bytes:
    """Experiments side by side (one column each): q vs q_r per joint, and u."""
    plt = pyplot()
    cols = len(results)
    fig, axes = plt.subplots(3, cols, figsize=(4.2 * cols, 8), sharex="col", squeeze=False)
    for c, (eid, res) in enumerate(results):
        axes[0, c].set_title(eid)
        if not isinstance(res, Result):
            for r in range(3):
                axes[r, c].text(0.5, 0.5, "run failed", ha="center", va="center", transform=axes[r, c].transAxes)
            continue
        tr = res.trace
        t = tr["t"]
        for r, i in enumerate((1, 2)):
            axes[r, c].plot(t, tr[f"q_ref{i}"], "k--", lw=1, label=f"$q_{{r{i}}}$")
            axes[r, c].plot(t, tr[f"q{i}"], lw=1.2, label=f"$q_{i}$")
            axes[r, c].set_ylabel(f"joint {i} [rad]")
            axes[r, c].legend(loc="upper right", fontsize=8)
        for i in (1, 2):
            axes[2, c].plot(t, tr[f"u{i}"], lw=1, label=f"$u_{i}$")
        axes[2, c].set_ylabel("torque [N·m]")
        axes[2, c].set_xlabel("t [s]")
        axes[2, c].legend(loc="upper right", fontsize=8)
        for ax in axes[:, c]:
            _mark(ax, res)
            ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)
