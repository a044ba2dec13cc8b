"""Monolithic references for the master's tests: the same discrete equations, solved in one piece.

`newmark` integrates M a + C v + K x = f (constant f) with Newmark average acceleration, the
scheme every test FMU uses; a converged co-simulation of the split system must reproduce it.
"""

from __future__ import annotations

import numpy as np


def newmark(M, C, K, f, x0, v0, h: float, steps: int) -> np.ndarray:
    """Displacements at t = h, 2h, ..., steps·h (shape steps × n), starting consistently at rest of forces."""
    M, C, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, C, K))
    f = np.asarray(f, dtype=float)
    x, v = np.array(x0, dtype=float), np.array(v0, dtype=float)
    a = np.linalg.solve(M, f - C @ v - K @ x)
    keff = 4.0 / h**2 * M + 2.0 / h * C + K
    out = np.empty((steps, x.size))
    for n in range(steps):
        rhs = f + M @ (4.0 / h**2 * x + 4.0 / h * v + a) + C @ (2.0 / h * x + v)
        x1 = np.linalg.solve(keff, rhs)
        a1 = 4.0 / h**2 * (x1 - x) - 4.0 / h * v - a
        v = 2.0 / h * (x1 - x) - v
        x, a = x1, a1
        out[n] = x
    return out


def two_masses(m1, m2, k1, k2, kc, x0, v0, h, steps) -> np.ndarray:
    """Mass 1 on k1, mass 2 on k2, joined by kc: columns x1, x2."""
    M = np.diag([m1, m2])
    K = np.array([[k1 + kc, -kc], [-kc, k2 + kc]])
    return newmark(M, np.zeros((2, 2)), K, np.zeros(2), x0, v0, h, steps)


def quarter_car_on_spring(mc, mw, k, c, M, K, C, g, body_velocity0, h, steps) -> np.ndarray:
    """Quarter car in rigid contact with a one-mode bridge, from the bridge's static state: columns z_c, u.

    The wheel moves with the bridge, so DOFs are [z_c, u] with masses [m_c, M + m_w]; the total
    static weight (m_c + m_w) g loads the bridge. Start: u0 = −F0/K with F0 = (m_c+m_w) g − c v0,
    body in equilibrium on u0 moving at v0.
    """
    weight = (mc + mw) * g
    u0 = -(weight - c * body_velocity0) / K
    Mm = np.diag([mc, M + mw])
    Cm = np.array([[c, -c], [-c, c + C]])
    Km = np.array([[k, -k], [-k, k + K]])
    f = np.array([0.0, -weight])
    return newmark(Mm, Cm, Km, f, [u0, u0], [body_velocity0, 0.0], h, steps)
