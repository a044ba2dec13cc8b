"""`RoadSequence.advance` (written in place, weights cached per step sizes) against the formulas
of road.py's docstring written out here with fresh arrays: the same operations in the same
order, so equal bit for bit; over step-size changes, for the three rate sources.

And the formulas themselves: the backward w' and w'' are exact for a quadratic and a cubic
sampled with unequal steps (the weights' defining property), to round-off of their size."""

import numpy as np
import pytest
from vbi_fmus.vehicle.vbi_vehicle.road import (
    RoadSequence,
    backward_first_derivative_weights,
    backward_second_derivative_weights,
)


def reference_advance(state, h, w_new, wdot_new, source):
    """One step of the sequence from (w, w-, w--, w', w'', steps) with new arrays."""
    w, w1, w2, wdot, wddot, steps = state
    if steps is None:
        w1, w2, steps = w - h * wdot, w - 2.0 * h * wdot, (h, h)
    c = backward_second_derivative_weights(h, *steps)
    wddot = c[0] * w_new + c[1:] @ np.array([w, w1, w2])
    if source == "backward":
        d = backward_first_derivative_weights(h, steps[0])
        wdot = d[0] * w_new + d[1] * w + d[2] * w1
    elif source == "newmark":
        wdot = (2.0 / h) * (w_new - w) - wdot
    else:
        wdot = np.asarray(wdot_new, dtype=float)
    return w_new, w, w1, wdot, wddot, (h, steps[0])


@pytest.mark.parametrize("source", ["backward", "newmark", "input"])
def test_advance_equals_the_formulas_bit_for_bit(source):
    rng = np.random.default_rng(3)
    n = 5
    road = RoadSequence(n, source)
    w0, v0 = rng.standard_normal(n) * 1e-3, rng.standard_normal(n) * 1e-2
    road.start(w0, v0)
    state = (w0.copy(), None, None, v0.copy(), np.zeros(n), None)
    for k in range(300):
        h = (1e-3, 1e-3, 5e-4, 2e-3)[(k // 7) % 4]  # step sizes that change and repeat
        w_new = 1e-3 * np.sin(0.01 * k + np.arange(n)) + rng.standard_normal(n) * 1e-6
        wdot_new = rng.standard_normal(n) * 1e-2
        road.advance(h, w_new, wdot_new)
        state = reference_advance(state, h, w_new, wdot_new, source)
        w, w1, w2, wdot, wddot, steps = state
        assert np.array_equal(road._data, np.array([w, w1, w2, wdot, wddot]))
        assert road._steps == steps


def test_backward_rates_are_exact_for_polynomials_with_unequal_steps():
    road = RoadSequence(1, "backward")
    times = [0.0]

    def cubic(t):
        return 0.3 + 2.0 * t - 5.0 * t**2 + 7.0 * t**3

    road.start([cubic(0.0)], [2.0])
    road.start_pending = False
    # three steps first so that the history holds real values, not the linear extension
    for h in (1e-2, 2e-2, 1.5e-2, 0.5e-2, 1e-2):
        times.append(times[-1] + h)
        road.advance(h, [cubic(times[-1])], None)
    t = times[-1]
    assert road.wddot[0] == pytest.approx(-10.0 + 42.0 * t, rel=1e-9)
    # the first derivative is second order: exact for a quadratic
    quad = RoadSequence(1, "backward")
    quad.start([0.0], [0.0])
    quad.start_pending = False
    t = 0.0
    for h in (1e-2, 2e-2, 1.5e-2, 0.5e-2):
        t += h
        quad.advance(h, [1.0 + 3.0 * t - 4.0 * t**2], None)
    assert quad.wdot[0] == pytest.approx(3.0 - 8.0 * t, rel=1e-10)
