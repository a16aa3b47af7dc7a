"""The arm in motion: an animated GIF of one or more runs of the same scenario (matplotlib 3-D
frames, assembled in memory by Pillow). The links are drawn as segments between the origins of the frames the model's
tree joins (docs/method.md §9.1). The reference pose q_r(t) is a grey ghost, and each run's arm
has its own colour. Time, speed-up and the events so far are in the title."""

from __future__ import annotations

import io
from typing import Sequence

import numpy as np

from nnadapt.result import Result

#: Frames per second of the GIF, and the most frames one animation has (longer runs play faster).
FPS = 15
MAX_FRAMES = 150


def _skeleton(plant, q: np.ndarray) -> np.ndarray:
    """(segments, 2, 3): parent-to-child link segments at q (the same segments at every q)."""
    origins = np.array([plant.frame_pose(q, f)[:3, 3] for f in plant.frame_names])
    segs = [(origins[p], origins[k]) for k, p in enumerate(plant.frame_parents) if p is not None]
    return np.array(segs) if segs else np.zeros((0, 2, 3))


def _columns(res: Result, prefix: str, nq: int) -> np.ndarray:
    return np.column_stack([np.asarray(res.trace[f"{prefix}{i}"]) for i in range(1, nq + 1)])


def animation_gif(runs: Sequence[tuple[str, Result]], plant, title: str) -> bytes:
    """An animated GIF of `runs` (label, result with a trace) on `plant` (nnadapt.Plant): every run's
    arm and the reference ghost of the first, at up to ``MAX_FRAMES`` evenly spaced trace samples."""
    from PIL import Image

    from nnadapt.report.plots import pyplot

    plt = pyplot()
    runs = [(label, r) for label, r in runs if isinstance(r, Result) and r.trace is not None]
    if not runs:
        raise ValueError("animation: no run with a trace")
    nq = plant.nq
    t = np.asarray(runs[0][1].trace["t"])
    idx = np.unique(np.linspace(0, len(t) - 1, min(MAX_FRAMES, len(t))).round().astype(int))
    ghost = [_skeleton(plant, q) for q in _columns(runs[0][1], "q_ref", nq)[idx]]
    arms = [[_skeleton(plant, q) for q in _columns(r, "q", nq)[idx]] for _, r in runs]
    pts = np.concatenate([s.reshape(-1, 3) for s in ghost + [a for arm in arms for a in arm]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3) * 1.1
    events = sorted(float(e["t"]) for e in runs[0][1].scenario.to_dict().get("events", []))

    fig = plt.figure(figsize=(5.6, 5.0), dpi=80)
    ax = fig.add_subplot(projection="3d")
    for k in range(3):
        getattr(ax, "set_" + "xyz"[k] + "lim")(centre[k] - half, centre[k] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ghost_lines = [ax.plot([], [], [], color="0.6", lw=4, alpha=0.5, label="reference" if j == 0 else None)[0] for j in range(len(ghost[0]))]
    arm_lines = [[ax.plot([], [], [], color=f"C{c % 10}", lw=2, marker="o", ms=2.5, label=label if j == 0 else None)[0]
                  for j in range(len(arms[c][0]))] for c, (label, _) in enumerate(runs)]
    ax.legend(loc="upper left", fontsize=7)
    speed = (t[-1] - t[0]) / max(len(idx) / FPS, 1e-9)

    frames = []
    for i in range(len(idx)):
        for line, seg in zip(ghost_lines, ghost[i]):
            line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        for lines, arm in zip(arm_lines, arms):
            for line, seg in zip(lines, arm[i]):
                line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        now = t[idx[i]]
        done = [e for e in events if e <= now + 1e-9]
        ev = f"; event at {', '.join(f'{e:g}' for e in done)} s" if done else ""
        ax.set_title(f"{title}\nt = {now:5.2f} s (×{speed:.2g} speed){ev}", fontsize=8)
        fig.canvas.draw()
        frames.append(Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba()).convert("RGB")
                      .quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    plt.close(fig)
    # In memory: nothing is written outside the output folder.
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000 / FPS), loop=0, optimize=True)
    return buf.getvalue()
