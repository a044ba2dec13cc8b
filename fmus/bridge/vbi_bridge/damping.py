"""Rayleigh damping C = α M + β K fitted to damping ratios of two modes."""

from __future__ import annotations


def rayleigh_coefficients(ratios: tuple[float, float], omegas: tuple[float, float]) -> tuple[float, float]:
    """(α, β) such that ζ(ω) = α/(2ω) + βω/2 equals the given ratio at both circular frequencies."""
    (z1, z2), (w1, w2) = ratios, omegas
    if min(z1, z2) < 0:
        raise ValueError(f"damping ratios must not be negative, got {ratios}")
    if not (w1 > 0 and w2 > 0) or abs(w2 - w1) <= 1e-9 * max(w1, w2):
        raise ValueError(f"Rayleigh damping needs two distinct positive frequencies, got {omegas} rad/s")
    denominator = w2**2 - w1**2
    alpha = 2.0 * w1 * w2 * (z1 * w2 - z2 * w1) / denominator
    beta = 2.0 * (z2 * w2 - z1 * w1) / denominator
    return alpha, beta
