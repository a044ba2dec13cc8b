"""History of the road displacement under each wheel and its rates, as the vehicle sees them.

Rate w': source "newmark" uses the Newmark relation on the displacement sequence,
w'+ = 2/h (w+ - w) - w' (the pair a+ = 4/h^2 (w+ - w) - 4/h w' - a, w'+ = w' + h/2 (a + a+) combined);
source "input" takes the given rate.

Acceleration w'': the second-order backward difference of the last four displacements (for a constant
step (2 w+ - 5 w + 4 w- - w--) / h^2). The Newmark displacement relation of docs/interface.md is NOT
used for w'': on a prescribed sequence its (w', w'') recursion has a double eigenvalue -1, so any
mismatch of the starting rate (or a kink in w, e.g. a wheel entering the bridge) makes w'' drift
linearly in time without bound (measured: 1 cm, 1 Hz road, exact start rate, 10 s: error 8.3 m/s^2 for
every dt). Before t0 the history is extended linearly backwards with the initial rate, at the first
step size.
"""

from __future__ import annotations

import numpy as np


def backward_first_derivative_weights(h1: float, h2: float) -> np.ndarray:
    """Weights for w' at t_{n+1} from w at t_{n+1}, t_n, t_{n-1} (steps h1, h2 backwards).

    The derivative of the quadratic through the three points (BDF2), hence second order;
    (3, -4, 1) / (2h) for equal steps.
    """
    return np.array([1.0 / h1 + 1.0 / (h1 + h2), -(h1 + h2) / (h1 * h2), h1 / (h2 * (h1 + h2))])


def backward_second_derivative_weights(h1: float, h2: float, h3: float) -> np.ndarray:
    """Weights for w'' at t_{n+1} from w at t_{n+1}, t_n, t_{n-1}, t_{n-2} (steps h1, h2, h3 backwards).

    Exact for cubics, hence second order; (2, -5, 4, -1) / h^2 for equal steps.
    """
    s = np.array([0.0, -h1, -h1 - h2, -h1 - h2 - h3])
    vandermonde = np.vander(s, 4, increasing=True).T
    return np.linalg.solve(vandermonde, np.array([0.0, 0.0, 2.0, 0.0]))


class RoadSequence:
    """Road displacement w, rate w' and acceleration w'' under each wheel at the current time."""

    def __init__(self, n: int, source: str, data: np.ndarray | None = None):
        """`data`: a (5, n) array to keep the history in (a view into a model's state buffer)."""
        if source not in ("backward", "newmark", "input"):
            raise ValueError(f"road_rate_source must be 'backward', 'newmark' or 'input', got {source!r}")
        self.source = source
        # rows: w at t_n, t_{n-1}, t_{n-2}, then w' and w'' at t_n
        self._data = np.zeros((5, n)) if data is None else data
        self.w, self.wdot, self.wddot = self._data[0], self._data[3], self._data[4]
        # views that `advance` reads and writes: the last three w, w at t_{n-1}, the shift
        self._history, self._older = self._data[:3], self._data[1]
        self._shift_from, self._shift_to = self._data[0:2], self._data[1:3]
        # (t_n - t_{n-1}, t_{n-1} - t_{n-2}); None until the first step extends the history before t0
        self._steps: tuple[float, float] | None = None
        # per (h, t_n - t_{n-1}, t_{n-1} - t_{n-2}): the weights of w'' and of the backward w'
        self._weights: dict[tuple, tuple] = {}
        self.start_pending = False

    def start(self, w, wdot) -> None:
        """Begin the history at t0 with displacement w, rate wdot and zero acceleration.

        Source "backward": the rate at t0 is not known at t0 (a bridge at rest cannot give it), so
        `start_pending` stays True until the model replaces wdot by `start_rate` at the first step.
        """
        self.w[:] = w
        self.wdot[:] = wdot
        self.wddot[:] = 0.0
        self._steps = None
        self.start_pending = self.source == "backward"

    def start_rate(self, h: float, w_new) -> np.ndarray:
        """The rate at t0 consistent with the first step, (w(t0+h) - w(t0)) / h (source "backward").

        The history before t0 is then the road moving at that constant rate, so the first step's
        rate is the same and its acceleration is zero: a vehicle starting on a slope sees no kink.
        """
        return (np.asarray(w_new, dtype=float) - self.w) / h

    def _weights_for(self, key: tuple) -> tuple:
        """(c0, c[1:], d0, d1, d2) for steps `key` = (h, h1, h2): w'' = c0 w+ + c[1:] · (w, w-, w--)
        and the backward w' = d0 w+ + d1 w + d2 w-, as Python floats where a scalar multiplies
        (the same products as with the arrays' own entries), cached: the steps repeat."""
        weights = self._weights.get(key)
        if weights is None:
            if len(self._weights) > 8:
                self._weights.clear()
            c = backward_second_derivative_weights(*key)
            d = backward_first_derivative_weights(key[0], key[1])
            weights = (float(c[0]), c[1:], float(d[0]), float(d[1]), float(d[2]))  # c[1:] as before: a view
            self._weights[key] = weights
        return weights

    def advance(self, h: float, w_new, wdot_new) -> None:
        """Move to t+h with the road displacement (and, for source "input", the rate) at t+h.

        Written in place, in the order that keeps every value the formulas need: w'' and w' from
        the history, then the history shifts.
        """
        data = self._data
        h = float(h)
        if type(w_new) is not np.ndarray or w_new.dtype != float:
            w_new = np.asarray(w_new, dtype=float)
        self.start_pending = False
        steps = self._steps
        if steps is None:
            data[1] = self.w - h * self.wdot
            data[2] = self.w - 2.0 * h * self.wdot
            steps = (h, h)
        c0, c_rest, d0, d1, d2 = self._weights_for((h, steps[0], steps[1]))
        wddot = self.wddot  # no formula reads the old w''
        np.add(w_new * c0, c_rest.dot(self._history), out=wddot)  # the dgemv of `@`, cheaper
        source = self.source
        wdot = self.wdot
        if source == "backward":  # d0 w+ + d1 w + d2 w-, summed left to right
            np.multiply(w_new, d0, out=wdot)
            wdot += d1 * self.w
            wdot += d2 * self._older
        elif source == "newmark":
            np.subtract((2.0 / h) * (w_new - self.w), wdot, out=wdot)
        else:
            wdot[:] = np.asarray(wdot_new, dtype=float)
        self._shift_to[:] = self._shift_from
        self._steps = (h, steps[0])
        self.w[:] = w_new

    def get_state(self) -> tuple:
        return self._data.copy(), self._steps, self.start_pending

    def set_state(self, state) -> None:
        data, self._steps, self.start_pending = state
        np.copyto(self._data, data)
