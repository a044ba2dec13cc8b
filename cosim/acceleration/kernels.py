"""The acceleration updates compiled with numba: one call per iteration instead of 5–15 numpy calls.

`aitken` is `AitkenRelaxation.next_iterate` (two dot products by numpy's own ddot). `next_iterate`
is `IQNILS.next_iterate`: the new column, then `update`, which weighs V, filters and factorises it,
solves and adds W α with the same
routines on the same data: LAPACK's dgeqrf/dorgqr/dtrtrs of scipy (scipy.linalg.cython_lapack,
the library behind scipy.linalg.lapack) and the CBLAS of numpy's own OpenBLAS (dgemv/ddot, as
`ndarray.dot` calls them: dgemv for a matrix, ddot for one row, a product for 1 × 1, 0 + α w for
one column). The arithmetic is therefore that of the plain path bit for bit; the column norms
(which only decide which columns the filter keeps) are summed in order. What it saves is the
Python around ~15 numpy and LAPACK calls on matrices of 2–40 rows. Loaded by `compiled.py`
(COSIM_MASTER_KERNEL); tests compare it with the plain path (tests/master/test_master_fast_paths.py).
"""

from __future__ import annotations

import ctypes
import importlib
import math

import llvmlite.binding as llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

# numpy's CBLAS (ndarray.dot's): the ILP64 OpenBLAS numpy wheels bundle. Another numpy build raises
# here (AttributeError/OSError), and compiled.py falls back to the plain path.
_numpy_blas = ctypes.CDLL(importlib.import_module("numpy._core._multiarray_umath").__file__)
for _name, _symbol in (
    ("cosim_iqn_dgemv", "scipy_cblas_dgemv64_"),
    ("cosim_iqn_ddot", "scipy_cblas_ddot64_"),
):
    llvm.add_symbol(_name, ctypes.cast(getattr(_numpy_blas, _symbol), ctypes.c_void_p).value)
for _routine in ("dgeqrf", "dorgqr", "dtrtrs"):
    llvm.add_symbol(
        f"cosim_iqn_{_routine}", get_cython_function_address("scipy.linalg.cython_lapack", _routine)
    )

_p = types.voidptr
_i64, _i32, _f64 = types.int64, types.int32, types.float64
_dgemv = types.ExternalFunction(
    "cosim_iqn_dgemv", types.void(_i32, _i32, _i64, _i64, _f64, _p, _i64, _p, _i64, _f64, _p, _i64)
)
_ddot = types.ExternalFunction("cosim_iqn_ddot", _f64(_i64, _p, _i64, _p, _i64))
_dgeqrf = types.ExternalFunction("cosim_iqn_dgeqrf", types.void(_p, _p, _p, _p, _p, _p, _p, _p))
_dorgqr = types.ExternalFunction("cosim_iqn_dorgqr", types.void(_p, _p, _p, _p, _p, _p, _p, _p, _p))
_dtrtrs = types.ExternalFunction("cosim_iqn_dtrtrs", types.void(_p, _p, _p, _p, _p, _p, _p, _p, _p, _p))

ROW_MAJOR, COL_MAJOR, NO_TRANS = 101, 102, 111
FLAGS = np.array([ord("U"), ord("N"), ord("N")], dtype=np.uint8)  # dtrtrs: upper, no transpose, non-unit


@njit(cache=True, nogil=True)
def _dot(a, b):
    """a · b as ndarray.dot computes it for vectors: 0 + ddot (numpy's DOUBLE_dot), 0 + a b for one entry."""
    if a.shape[0] == 1:
        return 0.0 + a[0] * b[0]
    return 0.0 + _ddot(a.shape[0], a.ctypes, 1, b.ctypes, 1)


@njit(cache=True, nogil=True)
def aitken(x, residual, weights, previous, state):
    """x + ω r with Aitken's ω: state = [ω, ω_0, has previous]; `previous` (the last scaled
    residual w ∘ r) and `state` are updated in place. The operations of `AitkenRelaxation`."""
    m = x.shape[0]
    scaled = np.empty(m)
    for i in range(m):
        scaled[i] = weights[i] * residual[i]
    if state[2] == 0.0:
        state[0] = state[1]
    else:
        delta = np.empty(m)
        for i in range(m):
            delta[i] = scaled[i] - previous[i]
        denom = _dot(delta, delta)
        if denom > 0.0:
            state[0] = -state[0] * _dot(previous, delta) / denom
    for i in range(m):
        previous[i] = scaled[i]
    state[2] = 1.0
    omega = state[0]
    out = np.empty(m)
    for i in range(m):
        out[i] = x[i] + omega * residual[i]
    return out


@njit(cache=True, nogil=True)
def next_iterate(x, residual, last, columns, start, end, new, weights, parameters, kept):
    """`IQNILS.next_iterate` after observing x: the new column, then the update (a new iterate).

    x̃ = x + r; if `new`, Δr = r − last[0] and Δx̃ = x̃ − last[1] go to the row `start` of
    columns[0] (V) and columns[1] (W) (the front: the live columns are rows start..end−1, newest
    first); last = (r, x̃). With
    the kept columns, x̃ + W α (`update`); without any, x + ω r (ω = parameters[0], the filter
    threshold parameters[1]). Returns (k, prefix, iterate) as `update` does."""
    m = x.shape[0]
    x_tilde = np.empty(m)
    for i in range(m):
        x_tilde[i] = x[i] + residual[i]
    if new:
        for i in range(m):
            columns[0, start, i] = residual[i] - last[0, i]
            columns[1, start, i] = x_tilde[i] - last[1, i]
    for i in range(m):
        last[0, i] = residual[i]
        last[1, i] = x_tilde[i]
    k, prefix, iterate = 0, False, x_tilde
    if end > start:
        k, prefix, iterate = update(
            columns[0], columns[1], start, end, weights, residual, x_tilde, parameters[1], kept
        )
    if k == 0:
        iterate = np.empty(m)
        for i in range(m):
            iterate[i] = x[i] + parameters[0] * residual[i]
    return k, prefix, iterate


@njit(cache=True, nogil=True)
def update(vbuf, wbuf, start, end, weights, residual, x_tilde, threshold, kept):
    """x̃ + W[:, kept] α with α = argmin |Ṽ[:, kept] α + w ∘ r| (Ṽ = diag(w) V, the QR2 filter).

    V, W are the rows start:end of `vbuf`, `wbuf` (newest first). Returns (k, prefix, iterate):
    k kept columns, listed in `kept[:k]` (prefix: they are 0..k−1); k = 0 leaves the iterate to the
    caller (a constant relaxation), a negative k is a LAPACK info to raise."""
    m = vbuf.shape[1]
    n = end - start
    scaled = np.empty((n, m))
    norms = np.empty(n)
    count = 0
    for j in range(n):
        total = 0.0
        for i in range(m):
            value = vbuf[start + j, i] * weights[i]
            scaled[j, i] = value
            total += value * value
        norms[j] = math.sqrt(total)
        if norms[j] > 0.0:
            kept[count] = j
            count += 1
    ints = np.empty(6, dtype=np.int32)  # m, k, lda, lwork, info, nrhs
    a = np.empty((max(min(count, m), 1), m))  # the candidates' columns as rows: Fortran m × k, lda = m
    tau = np.empty(m)
    work = np.empty(3 * m)
    k = 0
    while count:
        k = min(count, m)
        for c in range(k):
            a[c, :] = scaled[kept[c], :]
        ints[0], ints[1], ints[2], ints[3], ints[4] = m, k, m, 3 * k, 0
        _dgeqrf(ints[0:].ctypes, ints[1:].ctypes, a.ctypes, ints[2:].ctypes, tau.ctypes, work.ctypes,
                ints[3:].ctypes, ints[4:].ctypes)  # fmt: skip
        if ints[4] != 0:
            return -abs(ints[4]), False, x_tilde
        bad = -1
        for c in range(k):
            if abs(a[c, c]) < threshold * norms[kept[c]]:
                bad = c
                break
        if bad < 0:
            break
        for c in range(bad, count - 1):
            kept[c] = kept[c + 1]
        count -= 1
        k = 0
    if k == 0:
        return 0, False, x_tilde
    r = np.zeros((k, k))  # R (upper triangle of the packed factor), Fortran k × k: r[column, row]
    for c in range(k):
        for i in range(c + 1):
            r[c, i] = a[c, i]
    _dorgqr(ints[0:].ctypes, ints[1:].ctypes, ints[1:].ctypes, a.ctypes, ints[2:].ctypes, tau.ctypes,
            work.ctypes, ints[3:].ctypes, ints[4:].ctypes)  # fmt: skip
    if ints[4] != 0:
        return -abs(ints[4]), False, x_tilde
    rhs = np.empty(m)
    for i in range(m):
        rhs[i] = (-weights[i]) * residual[i]  # -(w r) exactly: the sign does not round
    alpha = np.empty(k)  # Q^T rhs as ndarray.dot computes it (Q^T: the rows of `a`, C order k × m)
    if m == 1:
        alpha[0] = 0.0 + a[0, 0] * rhs[0]
    elif k == 1:
        alpha[0] = 0.0 + _ddot(m, a.ctypes, 1, rhs.ctypes, 1)
    else:
        _dgemv(ROW_MAJOR, NO_TRANS, k, m, 1.0, a.ctypes, m, rhs.ctypes, 1, 0.0, alpha.ctypes, 1)
    ints[1], ints[5] = k, 1
    flags = FLAGS
    _dtrtrs(flags[0:].ctypes, flags[1:].ctypes, flags[2:].ctypes, ints[1:].ctypes, ints[5:].ctypes,
            r.ctypes, ints[1:].ctypes, alpha.ctypes, ints[1:].ctypes, ints[4:].ctypes)  # fmt: skip
    if ints[4] != 0:
        return -abs(ints[4]), False, x_tilde
    prefix = kept[k - 1] == k - 1
    w = np.empty((k, m))  # W[:, kept] as rows: Fortran m × k
    for c in range(k):
        w[c, :] = wbuf[start + kept[c], :]
    out = np.empty(m)
    if m == 1:
        out[0] = x_tilde[0] + (0.0 + w[0, 0] * alpha[0])
    elif k == 1:
        for i in range(m):
            out[i] = x_tilde[i] + (0.0 + alpha[0] * w[0, i])
    else:
        _dgemv(COL_MAJOR, NO_TRANS, m, k, 1.0, w.ctypes, m, alpha.ctypes, 1, 0.0, out.ctypes, 1)
        for i in range(m):
            out[i] = x_tilde[i] + out[i]
    return k, prefix, out
