"""One whole coupling iteration after the sweep, compiled: finiteness, residual and Eq. 21 norms, the
stop test, the acceleration update and, at acceptance, the scaling weights and the predictor history.

The scheme's plain loop (cosim/schemes/base.py) makes ~20 Python and numpy calls for this per
iteration; `iteration` is one numba call on preallocated state (`cosim/schemes/compiled_step.py`
lays it out and drives it). Every number is computed by the plain path's operations in its order
(IEEE element by element; numpy's own ddot through `kernels._dot`; the Aitken and IQN-ILS updates
are `kernels.aitken` and `kernels.next_iterate` themselves), so the iterates are the same bits.
Loaded only where `compiled.kernels()` gives the compiled updates (COSIM_MASTER_KERNEL).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cosim.acceleration.kernels import _dot, aitken, next_iterate

# the float state `fs`: scalars, then blocks of m entries
F_CTOL = 0  # compatibility tolerance (m)
F_RES = 1  # out: residual norm of the last iteration (1 = at the tolerance)
F_COMPAT = 2  # out: compatibility norm of the last iteration (NaN without pairs)
F_TEND = 3  # end time of the current step (set by `predict`)
F_T0 = 4  # time of the older predictor value
F_T1 = 5  # time of the newer predictor value
F_OMEGA = 6  # constant factor / Aitken's ω_0 / IQN-ILS initial relaxation ...
F_THRESHOLD = 7  # ... followed by the IQN-ILS filter threshold (the kernel's `parameters`)
F_AITKEN = 8  # Aitken's [ω, ω_0, has previous] (AitkenRelaxation._state is this view)
F_BLOCKS = 11
# blocks (offset F_BLOCKS + b·m): atol, rtol, weights, observed x, last (2 blocks), history (2 blocks)
B_ATOL, B_RTOL, B_WEIGHTS, B_OBSERVED, B_LAST, B_HISTORY, N_BLOCKS = 0, 1, 2, 3, 4, 6, 8

# the int state `ints`
I_M = 0  # iterated entries
I_NREAD = 1  # entries of the sweep's `read` (work = read | g | x)
I_KIND = 2  # KIND_*
I_NORM = 3  # NORM_*
I_NPAIRS = 4  # Eq. 21 pairs
I_LEAST = 5  # min_iterations
I_MOST = 6  # max_iterations
I_IT = 7  # iterations of the current step
I_HAS_LAST = 8  # IQN-ILS: the step has a previous iteration (a new column comes)
I_START = 9  # IQN-ILS: the live columns are rows start..end-1 of the buffers, newest first
I_END = 10
I_CURRENT = 11  # IQN-ILS: columns of the current step
I_K = 12  # IQN-ILS: columns kept by the last update (negative: a LAPACK info)
I_PREFIX = 13  # IQN-ILS: they were the first k
I_OBSERVED = 14  # the observed-x block holds an iterate the weights have not been taken from
I_READY = 15  # the weights have been set once
I_NHIST = 16  # predictor values held (0..I_ORDER+1)
I_ORDER = 17  # 0 constant, 1 linear
I_NGROUPS = 18  # quantities (weight groups)
I_UPDATES = 19  # acceleration updates so far
I_REUSE = 20  # IQN-ILS: steps whose columns are reused
I_PAST_HEAD = 21  # IQN-ILS: the columns of each reused step, oldest first, in a ring of reuse + 1 ...
I_PAST_COUNT = 22  # ... from its head (DifferenceColumns._past)
I_HEADER = 23  # then the pairs (first, second: positions in read), the group of each entry, the ring

KIND_CONSTANT, KIND_AITKEN, KIND_IQN = 0, 1, 2
NORM_ABSOLUTE, NORM_RELATIVE, NORM_RELATIVE_ZERO_ATOL = 0, 1, 2
CONTINUE, CONVERGED, UNCONVERGED, NON_FINITE, LINALG, NEED_ROOM = (
    0,
    1,
    2,
    3,
    4,
    5,
)  # CONTINUE is 0: `if status`


@njit(cache=True, nogil=True, error_model="numpy")
def _block(fs, m, b, count=1):
    start = F_BLOCKS + b * m
    return fs[start : start + count * m]


@njit(cache=True, nogil=True, error_model="numpy")
def _update_weights(fs, ints, values):
    """QuantityScaling.update on `values`: each quantity's weight 1/‖its values‖ (1 where 0)."""
    m = ints[I_M]
    weights = _block(fs, m, B_WEIGHTS)
    if ints[I_NGROUPS] == 1:
        norm = math.sqrt(_dot(values, values))
        weight = 1.0 / norm if norm > 0.0 else 1.0
        for i in range(m):
            weights[i] = weight
    else:
        groups = ints[I_HEADER + 2 * ints[I_NPAIRS] : I_HEADER + 2 * ints[I_NPAIRS] + m]
        part = np.empty(m)
        for q in range(ints[I_NGROUPS]):
            n = 0
            for i in range(m):
                if groups[i] == q:
                    part[n] = values[i]  # values[group]: a contiguous copy in index order
                    n += 1
            norm = math.sqrt(_dot(part[:n], part[:n]))
            weight = 1.0 / norm if norm > 0.0 else 1.0
            for i in range(m):
                if groups[i] == q:
                    weights[i] = weight
    ints[I_READY] = 1
    ints[I_OBSERVED] = 0


@njit(cache=True, nogil=True, error_model="numpy")
def _residual_norm(g, x, atol, rtol, kind):
    """ResidualNorm.of_difference(g, x): max |g − x| / (atol + rtol |g|), NaN if any entry is NaN."""
    largest = 0.0
    nan = False
    for i in range(g.shape[0]):
        size = abs(g[i] - x[i])
        if kind == NORM_ABSOLUTE:
            value = size / atol[i]
        elif kind == NORM_RELATIVE_ZERO_ATOL and size == 0.0:
            value = 0.0
        else:
            value = size / (atol[i] + rtol[i] * abs(g[i]))
        if value != value:
            nan = True
        elif value > largest:
            largest = value
    return math.nan if nan else largest


@njit(cache=True, nogil=True, error_model="numpy")
def _compatibility(read, pairs, n):
    """max |read[a] − read[b]| over the Eq. 21 pairs (NaN without pairs, or if any is NaN)."""
    if n == 0:
        return math.nan
    largest = 0.0
    nan = False
    for p in range(n):
        value = abs(read[pairs[p]] - read[pairs[n + p]])
        if value != value:
            nan = True
        elif value > largest:
            largest = value
    return math.nan if nan else largest


@njit(cache=True, nogil=True, error_model="numpy")
def accept(work, fs, ints):
    """The step is accepted at G(x) (`g`): weights from the last observed iterate, the acceleration's
    per-step history ends, G(x) joins the predictor's history at the step's end time."""
    m, nread = ints[I_M], ints[I_NREAD]
    if ints[I_OBSERVED]:
        _update_weights(fs, ints, _block(fs, m, B_OBSERVED))
    fs[F_AITKEN + 2] = 0.0  # Aitken: no previous residual at the next step's start
    ints[I_HAS_LAST] = 0
    if ints[I_KIND] == KIND_IQN and ints[I_CURRENT]:  # DifferenceColumns.step_converged
        reuse = ints[I_REUSE]
        if reuse:
            ring = ints[I_HEADER + 2 * ints[I_NPAIRS] + m : I_HEADER + 2 * ints[I_NPAIRS] + m + reuse + 1]
            head, count = ints[I_PAST_HEAD], ints[I_PAST_COUNT]
            ring[(head + count) % (reuse + 1)] = ints[I_CURRENT]
            count += 1
            if count > reuse:  # the oldest reused step's columns leave from the back
                ints[I_END] -= ring[head]
                head = (head + 1) % (reuse + 1)
                count -= 1
            ints[I_PAST_HEAD], ints[I_PAST_COUNT] = head, count
        else:
            ints[I_START] = ints[I_END]
        ints[I_CURRENT] = 0
    history = _block(fs, m, B_HISTORY, 2)
    if ints[I_ORDER] == 1:
        for i in range(m):
            history[i] = history[m + i]
        fs[F_T0] = fs[F_T1]
    for i in range(m):
        history[m + i] = work[nread + i]
    fs[F_T1] = fs[F_TEND]
    ints[I_NHIST] = min(ints[I_NHIST] + 1, ints[I_ORDER] + 1)


@njit(cache=True, nogil=True, error_model="numpy")
def predict(x, fs, ints, t_end):
    """Extrapolation.predict(t_end) into x; starts the step. Returns 1, or 0 without any accepted
    value, or -1 where the plain path's (t_end − t1) / (t1 − t0) divides by zero (nothing done)."""
    m = ints[I_M]
    if ints[I_NHIST] == 0:
        return 0
    if ints[I_NHIST] >= 2 and fs[F_T1] - fs[F_T0] == 0.0:
        return -1
    fs[F_TEND] = t_end
    ints[I_IT] = 0
    history = _block(fs, m, B_HISTORY, 2)
    if ints[I_NHIST] < 2:
        for i in range(m):
            x[i] = history[m + i]
    else:
        t1 = fs[F_T1]
        factor = (t_end - t1) / (t1 - fs[F_T0])
        for i in range(m):
            a = history[m + i]
            x[i] = a + (a - history[i]) * factor
    return 1


@njit(cache=True, nogil=True, error_model="numpy")
def iteration(work, fs, ints, columns, kept):
    """After a sweep at the iterate x: measure, decide, and either accept or put the next iterate in x.

    work = read | g | x (the sweep's outputs, G(x), the iterate). Returns CONTINUE (x is the next
    iterate), CONVERGED (accepted: `accept` done), UNCONVERGED (max_iterations reached: the caller
    raises or calls `accept`), NON_FINITE (an output is NaN or infinite: nothing else done),
    LINALG (the IQN-ILS least squares failed, info in ints[I_K]) or NEED_ROOM (IQN-ILS: no row free
    in front of the columns; nothing done: the caller grows the buffers and calls again)."""
    m, nread = ints[I_M], ints[I_NREAD]
    kind = ints[I_KIND]
    if kind == KIND_IQN and ints[I_HAS_LAST] and ints[I_START] == 0:
        return NEED_ROOM
    read = work[:nread]
    g = work[nread : nread + m]
    x = work[nread + m : nread + 2 * m]
    for i in range(nread):
        if not math.isfinite(read[i]):
            return NON_FINITE
    iterations = ints[I_IT] + 1
    ints[I_IT] = iterations
    residual = _residual_norm(g, x, _block(fs, m, B_ATOL), _block(fs, m, B_RTOL), ints[I_NORM])
    npairs = ints[I_NPAIRS]
    compat = _compatibility(read, ints[I_HEADER : I_HEADER + 2 * npairs], npairs)
    fs[F_RES] = residual
    fs[F_COMPAT] = compat
    ok = residual <= 1.0 and (compat != compat or compat <= fs[F_CTOL])
    if (ok and iterations >= ints[I_LEAST]) or iterations >= ints[I_MOST]:
        if ok:
            accept(work, fs, ints)
            return CONVERGED
        return UNCONVERGED
    r = np.empty(m)
    for i in range(m):
        r[i] = g[i] - x[i]
    observed = _block(fs, m, B_OBSERVED)  # a copy: x is overwritten below
    for i in range(m):
        observed[i] = x[i]
    ints[I_OBSERVED] = 1
    if not ints[I_READY]:
        _update_weights(fs, ints, observed)  # the very first iterate sets the weights
    ints[I_UPDATES] += 1
    weights = _block(fs, m, B_WEIGHTS)
    if kind == KIND_CONSTANT:
        omega = fs[F_OMEGA]
        for i in range(m):
            x[i] = x[i] + omega * r[i]
        return CONTINUE
    if kind == KIND_AITKEN:
        out = aitken(x, r, weights, _block(fs, m, B_LAST), fs[F_AITKEN : F_AITKEN + 3])
    else:
        new = ints[I_HAS_LAST] != 0
        start = ints[I_START]
        if new:  # DifferenceColumns.claim: the row in front
            start -= 1
            ints[I_START] = start
            ints[I_CURRENT] += 1
        ints[I_HAS_LAST] = 1
        last = _block(fs, m, B_LAST, 2).reshape((2, m))
        k, prefix, out = next_iterate(
            x, r, last, columns, start, ints[I_END], new, weights, fs[F_OMEGA : F_OMEGA + 2], kept
        )
        ints[I_K] = k
        ints[I_PREFIX] = 1 if prefix else 0
        if k < 0:
            return LINALG
    for i in range(m):
        x[i] = out[i]
    return CONTINUE
