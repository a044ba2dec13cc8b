"""Mass, damping and stiffness of the vehicle (paper Eq. 4-7) in our DOF order and sign convention.

DOFs q = [z_c, theta, z_w,0 ... z_w,n-1] (theta dropped for one axle), upward and nose-down positive.
The body point above axle i moves by z_c - theta a_i; the suspension extension is
Delta_i = z_c - theta a_i - z_w,i.
"""

from __future__ import annotations

import numpy as np

from .parameters import VehicleParameters


def axle_arms(params: VehicleParameters) -> np.ndarray:
    """Matrix T (n_axles x body DOFs) mapping body DOFs to the body displacement above each axle."""
    offsets = np.asarray(params.axle_offset)
    if not params.has_pitch:
        return np.ones((params.n_axles, 1))
    return np.column_stack([np.ones_like(offsets), -offsets])


def body_dofs(params: VehicleParameters) -> int:
    """Number of body DOFs: 2 (bounce, pitch), or 1 for a single axle."""
    return 2 if params.has_pitch else 1


def suspension_matrices(params: VehicleParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (m, C, K): diagonal masses as a vector and the full damping and stiffness matrices.

    The suspension energy 1/2 sum k_i Delta_i^2 with Delta = [T, -I] q gives K = [T, -I]^T diag(k) [T, -I];
    likewise for C. Tyres are not included.
    """
    arms = axle_arms(params)
    coupling = np.hstack([arms, -np.eye(params.n_axles)])
    k = np.asarray(params.suspension_stiffness)
    c = np.asarray(params.suspension_damping)
    K = coupling.T @ (k[:, None] * coupling)
    C = coupling.T @ (c[:, None] * coupling)
    body = [params.body_mass, params.body_pitch_inertia][: body_dofs(params)]
    m = np.concatenate([body, params.wheel_mass])
    return m, C, K
