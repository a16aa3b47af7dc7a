"""Figures like the paper's Figures 2 and 3 (matplotlib, headless PNG)."""

from __future__ import annotations

import io
import os
from typing import Mapping, Sequence

import numpy as np

from .api import Result


def _plt():
    try:
        import matplotlib
    except ImportError:
        from .exceptions import NnadaptError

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
    _plt().close(fig)
    return buf.getvalue()


def experiment_figure(res: Result, title: str | None = None) -> bytes:
    """One experiment: q and q_r per joint, errors, torques, weight norms
    and ĝ_i against time; the payload change marked by a dashed line. PNG bytes."""
    plt = _plt()
    tr = res.trace
    n = res.scenario.nq
    t = tr["t"]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True)
    for i in range(1, n + 1):
        ax = axes.flat[i - 1] if i <= 2 else axes.flat[0]
        ax.plot(t, tr[f"q_ref{i}"], "k--", lw=1, label=f"$q_{{r{i}}}$")
        ax.plot(t, tr[f"q{i}"], lw=1.3, label=f"$q_{i}$")
        ax.set_ylabel(f"joint {i} [rad]")
        ax.legend(loc="upper right", fontsize=8)
    panels = [
        (axes[1, 0], "e", lambda i: tr[f"q_ref{i}"] - tr[f"q{i}"], "error $e_i = q_{ri} - q_i$ [rad]"),
        (axes[1, 1], "u", lambda i: tr[f"u{i}"], "torque $u_i$ [N·m]"),
        (axes[2, 0], "|θ_f|", lambda i: tr[f"theta_f_norm{i}"], r"$|\theta_{fi}|$, $|\theta_{gi}|$"),
        (axes[2, 1], "ĝ", lambda i: tr[f"g_hat{i}"], r"$\hat g_i = \theta_{gi}^T\psi_i$"),
    ]
    for ax, sym, f, label in panels:
        for i in range(1, n + 1):
            ax.plot(t, f(i), lw=1.1, label=f"{sym}{i}")
        if sym == "|θ_f|":
            for i in range(1, n + 1):
                ax.plot(t, tr[f"theta_g_norm{i}"], lw=1.1, ls=":", label=f"|θ_g|{i}")
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    for ax in axes.flat:
        _mark(ax, res)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title or res.scenario.name)
    fig.tight_layout()
    return _png(fig)


def summary_figure(results: Sequence[tuple[str, Result | Exception]], title: str) -> bytes:
    """Experiments side by side (one column each): q vs q_r per joint, and u."""
    plt = _plt()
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
