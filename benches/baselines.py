"""Plain numpy/scipy baselines of experiment 3a (docs/method.md §5), written the way a
researcher would write them: the closed loop of the paper as one right-hand
side over the augmented state X = [q1, q2, qd1, qd2, θ_f1, θ_f2, θ_g1, θ_g2],
one exponential per RBF (vectorised over the grid with numpy), projection of
the rates, and put-back after each fixed step. Used by benches/e2e.py."""

from __future__ import annotations

import numpy as np

NF, NG = 27, 9
L1 = L2 = M1 = M2 = 1.0
GRAV = 9.81
KP, KD = 16.0, 8.0
P21, P22 = 3.125, 6.640625  # second row of P for K = [16, 8], Q = 100 I
GAMMA_F, GAMMA_G, F_MAX, G_MIN, G_MAX = 0.01, 0.001, 20.0, 0.5, 2.5

_cp = -np.pi + (np.arange(3) + 0.5) * 2 * np.pi / 3
_cv = -2 * np.pi + (np.arange(3) + 0.5) * 4 * np.pi / 3
_sp, _sv = 2 * np.pi / 3, 4 * np.pi / 3
# Grids, first input slowest: f_i over (q1, q2, qd_i), g_ii over (q1, q2).
CF = np.array([[a, b, c] for a in _cp for b in _cp for c in _cv])  # (27, 3)
CG = np.array([[a, b] for a in _cp for b in _cp])  # (9, 2)
SF = np.array([_sp, _sp, _sv])
SG = np.array([_sp, _sp])
PHASE = np.array([0.0, np.pi / 2])


def initial_state() -> np.ndarray:
    x = np.zeros(4 + 2 * NF + 2 * NG)
    x[:4] = [0.5, -0.5, 2.0, 1.0]
    x[4 + 2 * NF:] = 0.5
    return x


def reference(t: float):
    qr = np.sin(t + PHASE) + np.sin(2 * t + PHASE)
    qdr = np.cos(t + PHASE) + 2 * np.cos(2 * t + PHASE)
    qddr = -np.sin(t + PHASE) - 4 * np.sin(2 * t + PHASE)
    return qr, qdr, qddr


def rhs(t: float, x: np.ndarray) -> np.ndarray:
    q, qd = x[0:2], x[2:4]
    thf = x[4:4 + 2 * NF].reshape(2, NF)
    thg = x[4 + 2 * NF:].reshape(2, NG)
    qr, qdr, qddr = reference(t)
    # Normalised Gaussians, one exp per RBF.
    inf = np.stack([np.array([q[0], q[1], qd[i]]) for i in range(2)])  # (2, 3)
    phi = np.exp(-(((inf[:, None, :] - CF[None]) / SF) ** 2).sum(-1) / 2)  # (2, 27)
    phi /= phi.sum(axis=1, keepdims=True)
    psi = np.exp(-(((q[None, :] - CG) / SG) ** 2).sum(-1) / 2)  # (9,)
    psi /= psi.sum()
    f_hat = (thf * phi).sum(axis=1)
    g_hat = thg @ psi
    e1, e2 = qr - q, qdr - qd
    u = (-f_hat + qddr + KP * e1 + KD * e2) / g_hat
    s = P21 * e1 + P22 * e2
    yf = (-GAMMA_F * s)[:, None] * phi
    yg = (-GAMMA_G * s * u)[:, None] * psi[None, :]
    # Projection (10), (11), (13), per joint.
    for th, y, bound in ((thf, yf, F_MAX), (thg, yg, G_MAX)):
        n2 = (th * th).sum(axis=1)
        ty = (th * y).sum(axis=1)
        on = (n2 >= bound * bound * (1 - 1e-12)) & (ty > 0)
        y[on] -= (ty[on] / n2[on])[:, None] * th[on]
    yg[(thg <= G_MIN) & (yg < 0)] = 0.0
    # Plant: M qdd = u − c − g.
    d = q[0] - q[1]
    M = np.array([[(M1 + M2) * L1 * L1, M2 * L1 * L2 * np.cos(d)], [M2 * L1 * L2 * np.cos(d), M2 * L2 * L2]])
    b = np.array([M2 * L1 * L2 * np.sin(d) * qd[1] ** 2 - (M1 + M2) * GRAV * L1 * np.sin(q[0]),
                  -M2 * L1 * L2 * np.sin(d) * qd[0] ** 2 - M2 * GRAV * L2 * np.sin(q[1])])
    qdd = np.linalg.solve(M, u - b)
    return np.concatenate([qd, qdd, yf.ravel(), yg.ravel()])


def put_back(x: np.ndarray) -> None:
    thf = x[4:4 + 2 * NF].reshape(2, NF)
    thg = x[4 + 2 * NF:].reshape(2, NG)
    n = np.linalg.norm(thf, axis=1)
    thf[n > F_MAX] *= (F_MAX / n[n > F_MAX])[:, None]
    np.maximum(thg, G_MIN, out=thg)
    for i in range(2):  # the norm bound of θ_g is never reached in 3a; bisection as in the core
        if np.linalg.norm(thg[i]) > G_MAX:
            lo, hi = 0.0, 1.0
            for _ in range(80):
                c = 0.5 * (lo + hi)
                lo, hi = (lo, c) if np.linalg.norm(np.maximum(G_MIN, c * thg[i])) > G_MAX else (c, hi)
            thg[i] = np.maximum(G_MIN, lo * thg[i])


def rk4_loop(horizon: float = 40.0, dt: float = 1e-3) -> np.ndarray:
    """Fixed-step RK4, put-back after each step. Returns q (nstep+1, 2)."""
    n = int(round(horizon / dt))
    x = initial_state()
    out = np.empty((n + 1, 2))
    for k in range(n + 1):
        out[k] = x[:2]
        if k == n:
            break
        t = k * dt
        k1 = rhs(t, x)
        k2 = rhs(t + dt / 2, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, x + dt / 2 * k2)
        k4 = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        put_back(x)
    return out


def solve_ivp_run(horizon: float = 40.0, dt: float = 1e-3, rtol: float = 1e-8, atol: float = 1e-10):
    """scipy's adaptive RK45 on the same right-hand side (projection inside
    the rates; no put-back: solve_ivp has no hook for it). Returns (q at the
    1-ms grid, number of right-hand-side evaluations)."""
    from scipy.integrate import solve_ivp

    n = int(round(horizon / dt))
    t_eval = np.arange(n + 1) * dt
    sol = solve_ivp(rhs, (0.0, horizon), initial_state(), method="RK45", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol.y[:2].T, sol.nfev
