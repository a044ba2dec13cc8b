"""The FE bridge's step compiled with numba: contact rows, track, load, Newmark average
acceleration, outputs, maxima.

One call does what `BridgeModel.step` does with about fifty numpy calls before the optional
responses: when the positions changed, the contact rows and the track values at them (harmonic,
constant, flat and tabulated profiles; a tabulated ballast stiffness is sampled by numpy before
the call), then spread the
contact forces onto the nodal loads, form the
Newmark right-hand side (banded mass and stiffness products), solve with the banded Cholesky
factor of the effective matrix, update u, u̇, ü in place, evaluate every output row, the contact
outputs and the maxima. Same formulas in the same order of operations as the numpy path, sums
included: the band product and the triangular solves sum as OpenBLAS's dsbmv/dtbsv do and the
rows as numpy's einsum does, so on this project's numpy/OpenBLAS the two paths agree bit for bit
(tests/bridge/test_bridge_kernel.py allows 1e-13 of the peak for other builds). Loaded by
`compiled.py` (which gives it a stable on-disk cache); never imported directly.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.core.extending import intrinsic

BANDWIDTH = 3


@intrinsic
def _fma(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's fma), as the BLAS product of `BeamProbe.contact_weights` sums."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        double = ir.DoubleType()
        function = builder.module.declare_intrinsic(
            "llvm.fma", [double], ir.FunctionType(double, [double, double, double])
        )
        return builder.call(function, args)

    return signature, codegen


@njit(cache=True, nogil=True)
def probe_contacts(x, edges, origin, length, scale, cell_dofs, shapes, weights, dofs):
    """The contact rows of `BeamProbe.contact_cells`/`contact_weights`/`contact_dofs` in one call:
    cell of every x (searchsorted right in `edges`), ξ, [1, ξ, ξ², ξ³] @ `shapes` (4, 24) summed as
    the BLAS product does (a fused multiply-add chain; for one contact, the two lanes of the
    matrix-vector kernel OpenBLAS uses then), times the cell's scale; weights and dofs (n, 3, 8)."""
    n = x.shape[0]
    _probe_rows(x, edges, edges.shape[0], origin, length, scale, cell_dofs, shapes,
                weights.reshape(3 * n, 8), dofs.reshape(3 * n, 8))  # fmt: skip


@njit(cache=True, nogil=True)
def _probe_rows(x, edges, n_edges, origin, length, scale, cell_dofs, shapes, weights, dofs):
    """`probe_contacts` into the first 3 n rows of the output row tables (3 n + …, 8)."""
    single = x.shape[0] == 1
    for i in range(x.shape[0]):
        xi_ = x[i]
        if xi_ != xi_:  # NaN sorts last
            cell = n_edges
        else:
            low, high = 0, n_edges
            while low < high:  # first edge > x
                middle = (low + high) // 2
                if edges[middle] <= xi_:
                    low = middle + 1
                else:
                    high = middle
            cell = low
        xi = (xi_ - origin[cell]) / length[cell]
        square = xi * xi
        cube = square * xi
        for row in range(3):
            for k in range(8):
                column = 8 * row + k
                if single:  # OpenBLAS does a one-row product as dgemv: two lanes, then added
                    even = _fma(square, shapes[2, column], shapes[0, column])
                    odd = _fma(cube, shapes[3, column], xi * shapes[1, column])
                    total = even + odd
                else:  # dgemm: one fused multiply-add chain
                    total = _fma(1.0, shapes[0, column], 0.0)
                    total = _fma(xi, shapes[1, column], total)
                    total = _fma(square, shapes[2, column], total)
                    total = _fma(cube, shapes[3, column], total)
                weights[3 * i + row, k] = total * scale[cell, row, k]
                dofs[3 * i + row, k] = cell_dofs[cell, row, k]


@njit(cache=True, nogil=True)
def _sample_track(x, track, tables, surface):
    """Rows of `surface` (2, 2, n_c: [[r, r'], [c, c']]) whose profile `track` (2, 4) describes,
    as `track.py`'s sample_into computes them: kind 0 flat (0, 0), 1 constant (level, 0),
    2 harmonic a (1 − cos k x), a k sin k x (columns a, k, a·k), 4 tabulated (column 1 the number
    of points, `tables[p]` its x, values and slopes: `_sample_table`); kind 3 was sampled by numpy."""
    for p in range(2):
        kind = track[p, 0]
        if kind == 3.0:
            continue
        if kind == 4.0:
            _sample_table(x, int(track[p, 1]), tables[p], surface[p])
            continue
        for i in range(x.shape[0]):
            if kind == 2.0:
                phase = track[p, 2] * x[i]
                surface[p, 0, i] = (1.0 - math.cos(phase)) * track[p, 1]
                surface[p, 1, i] = math.sin(phase) * track[p, 3]
            else:
                surface[p, 0, i] = track[p, 1]  # 0 for flat
                surface[p, 1, i] = 0.0


@njit(cache=True, nogil=True)
def _sample_table(x, m, table, out):
    """`TabulatedProfile.value` (numpy's interp: the end values outside, the table value at a
    point, else slope·(x − x_j) + v_j, from the other end if that is NaN) and `.slope` (its slope
    table at searchsorted(right)) at every x into out[0] and out[1]. `table` rows: the m points,
    their values, the m + 1 slopes (0, the intervals', 0) of `TabulatedProfile._slopes`; the
    interval's slope is the one interp forms, (v_j+1 − v_j)/(x_j+1 − x_j), so the bits agree."""
    points, values, slopes = table[0], table[1], table[2]
    for i in range(x.shape[0]):
        xi = x[i]
        if xi != xi:  # NaN: interp gives it back; searchsorted puts it after every point
            out[0, i] = xi
            out[1, i] = slopes[m]
            continue
        lo, hi = 0, m  # k = the number of points <= xi (searchsorted right)
        while lo < hi:
            mid = (lo + hi) >> 1
            if xi >= points[mid]:
                lo = mid + 1
            else:
                hi = mid
        k = lo
        out[1, i] = slopes[k]
        if k == 0:
            out[0, i] = values[0]
        elif k == m or points[k - 1] == xi:
            out[0, i] = values[k - 1]
        else:
            j = k - 1
            value = slopes[k] * (xi - points[j]) + values[j]
            if value != value:
                value = slopes[k] * (xi - points[j + 1]) + values[j + 1]
                if value != value and values[j] == values[j + 1]:
                    value = values[j]
            out[0, i] = value


@njit(cache=True, nogil=True)
def _band_matvec(ab, x, y):
    """y = A x for a symmetric band matrix in LAPACK upper storage ab[3 + i - j, j] (as dsbmv)."""
    n = x.shape[0]
    for j in range(n):
        y[j] = 0.0
    for j in range(n):
        xj = x[j]
        first = j - BANDWIDTH if j > BANDWIDTH else 0
        for i in range(first, j):
            y[i] += xj * ab[BANDWIDTH + i - j, j]
        total = 0.0
        for i in range(first, j):
            total += ab[BANDWIDTH + i - j, j] * x[i]
        y[j] = (y[j] + xj * ab[BANDWIDTH, j]) + total


@njit(cache=True, nogil=True)
def _band_solve(factor, b):
    """b ← A⁻¹ b with A = Uᵀ U, U upper band (the dpbtrf factor): Uᵀ y = b, then U x = y."""
    n = b.shape[0]
    for j in range(n):
        first = j - BANDWIDTH if j > BANDWIDTH else 0
        total = 0.0
        for i in range(first, j):
            total += factor[BANDWIDTH + i - j, j] * b[i]
        b[j] = (b[j] - total) / factor[BANDWIDTH, j]
    for j in range(n - 1, -1, -1):
        b[j] = b[j] / factor[BANDWIDTH, j]
        xj = b[j]
        first = j - BANDWIDTH if j > BANDWIDTH else 0
        for i in range(first, j):
            b[i] += -xj * factor[BANDWIDTH + i - j, j]


@njit(cache=True, nogil=True)
def _row_value(weights, dofs, flat):
    """Σ_k weights[k] flat[dofs[k]] over an 8-entry row, summed as numpy's einsum sums it (two
    SIMD lanes of even and odd entries, each accumulated from the last entry down, then added), so
    that the output rows equal the numpy path's bit for bit where numpy is built that way."""
    even = weights[6] * flat[dofs[6]]
    odd = weights[7] * flat[dofs[7]]
    for k in (4, 2, 0):
        even += weights[k] * flat[dofs[k]]
        odd += weights[k + 1] * flat[dofs[k + 1]]
    return even + odd


@njit(cache=True, nogil=True)
def sample_and_step(
    state,
    x,
    force,
    probe_dofs,
    probe_weights,
    surface,
    track,
    tables,
    geometry,
    scale,
    cell_dofs,
    shapes,
    bands,
    h,
    alpha,
    beta,
    work,
):
    """`newmark_step` at new positions: first the contact rows (as `probe_contacts`) and the track
    values at x (`_sample_track`). `track` (2, 4) and `tables` describe the profiles; `geometry` (3, n_cells:
    the edges with one pad, origin, length), `scale`, `cell_dofs` and `shapes` are the cell
    tables of `probe_contacts`."""
    _probe_rows(x, geometry[0], geometry.shape[1] - 1, geometry[1], geometry[2], scale, cell_dofs,
                shapes, probe_weights, probe_dofs)  # fmt: skip
    _sample_track(x, track, tables, surface)
    newmark_step(state, x, force, probe_dofs, probe_weights, surface, bands, h, alpha, beta, work)


@njit(cache=True, nogil=True)
def newmark_step(state, x, force, probe_dofs, probe_weights, surface, bands, h, alpha, beta, work):
    """One `BridgeModel.step` at sampled positions: advance the motion by h under the
    end-of-step contact forces and write the outputs and maxima; the last inputs then become x,
    force. Few arguments: the dispatch of a numba call costs about 0.13 µs per array argument.

    `state` is `BridgeModel._state`, flat: [u, u̇, ü (3 n) | x, F of the last call (2 n_c) |
    w, w', ẇ (3 n_c) | mid-span rows (4 n_s) | maxima (3 n_s)]. `probe_dofs`/`probe_weights`
    (3 n_c + 4 n_s, 8: exactly 8 entries a row) are the output rows over the flat motion (contact
    rows first, see `BridgeModel._contact_probe_table`); `surface` (2, 2, n_c) the track
    [[r, r'], [c, c']]; `bands` (3, 4, n) mass, stiffness and the effective factor in band
    storage; `work` (6, n).
    """
    n = bands.shape[2]
    n_c = x.shape[0]
    n_spans = (probe_dofs.shape[0] - 3 * n_c) // 4
    mass = bands[0]
    stiffness = bands[1]
    factor = bands[2]
    u = state[0:n]
    v = state[n : 2 * n]
    a = state[2 * n : 3 * n]
    flat = state[0 : 3 * n]
    previous = 3 * n  # offsets of the last inputs, contact outputs, mid-span rows, maxima
    contact = previous + 2 * n_c
    midspan = contact + 3 * n_c
    maxima = midspan + 4 * n_spans
    load = work[0]
    inertia = work[1]
    c1v = work[2]
    rhs = work[3]
    product = work[4]
    stiff_arg = work[5]
    # nodal loads −Σ F_i N(x_i)ᵀ, accumulated in contact order (as np.bincount)
    for j in range(n):
        load[j] = 0.0
    for i in range(n_c):
        fi = force[i]
        for k in range(4):
            load[probe_dofs[3 * i, k]] += probe_weights[3 * i, k] * fi
    for j in range(n):
        load[j] = -load[j]
    # Newmark average acceleration (NewmarkAverageAcceleration.step, same operations)
    c0 = 4.0 / h**2
    c1 = 4.0 / h
    for j in range(n):
        c1v[j] = v[j] * c1
        inertia[j] = (u[j] * c0 + c1v[j]) + a[j]
    if alpha != 0.0 or beta != 0.0:
        # rhs = load + M (inertia + α d) + K (β d), d = 2/h u + u̇
        two_over_h = 2.0 / h
        for j in range(n):
            damping_arg = two_over_h * u[j] + v[j]
            product[j] = inertia[j] + alpha * damping_arg
            stiff_arg[j] = beta * damping_arg
        _band_matvec(mass, product, rhs)
        _band_matvec(stiffness, stiff_arg, product)
        for j in range(n):
            rhs[j] = (load[j] + rhs[j]) + product[j]
    else:
        _band_matvec(mass, inertia, rhs)
        for j in range(n):
            rhs[j] = load[j] + rhs[j]
    _band_solve(factor, rhs)  # rhs is u(t + h) now
    for j in range(n):
        a_new = ((rhs[j] - u[j]) * c0 - c1v[j]) - a[j]
        v[j] += (a[j] + a_new) * (0.5 * h)
        u[j] = rhs[j]
        a[j] = a_new
    # output rows over the flat motion [u, u̇, ü]
    n_rows = probe_dofs.shape[0]
    for r in range(n_rows):
        total = _row_value(probe_weights[r], probe_dofs[r], flat)
        if r < 3 * n_c:
            i = r // 3
            row = r - 3 * i
            if row < 2:
                state[contact + row * n_c + i] = (total + surface[0, row, i]) - force[i] * surface[1, row, i]
            else:
                state[contact + 2 * n_c + i] = total  # N u̇, completed below
        else:
            state[midspan + r - 3 * n_c] = total
    for i in range(n_c):
        x_rate = (x[i] - state[previous + i]) / h
        force_rate = (force[i] - state[previous + n_c + i]) / h
        slope = state[contact + n_c + i]
        wdot = state[contact + 2 * n_c + i]
        state[contact + 2 * n_c + i] = (x_rate * slope + wdot) - force_rate * surface[1, 0, i]
        state[previous + i] = x[i]
        state[previous + n_c + i] = force[i]
    for s in range(3 * n_spans):
        value = abs(state[midspan + s])
        current = state[maxima + s]
        if current == current and not current >= value:  # np.maximum: NaN wins
            state[maxima + s] = value


@njit(cache=True, nogil=True)
def published_step(
    state,
    x,
    force,
    sampled,
    probe_dofs,
    probe_weights,
    surface,
    track,
    tables,
    geometry,
    scale,
    cell_dofs,
    shapes,
    bands,
    h,
    alpha,
    beta,
    work,
    reals,
    block,
):
    """The FMU's whole doStep in one call (`published_step.PublishedStep`): 0 without touching
    anything if an input is not finite; else `newmark_step`, after `sample_and_step`'s sampling
    if x differs bitwise from `sampled` (the positions last sampled, updated), and the output
    block (the tail of `state`) copied to reals[block]. Returns 2 if it sampled, else 1."""
    n_c = x.shape[0]
    for i in range(n_c):
        if not (math.isfinite(x[i]) and math.isfinite(force[i])):
            return 0
    same = True
    for i in range(n_c):
        if x[i] != sampled[i] or math.copysign(1.0, x[i]) != math.copysign(1.0, sampled[i]):
            same = False  # unequal bits: -0.0 and 0.0 differ as in x.tobytes(); NaN never equals
            break
    if same:
        newmark_step(state, x, force, probe_dofs, probe_weights, surface, bands, h, alpha, beta, work)
    else:
        sample_and_step(state, x, force, probe_dofs, probe_weights, surface, track, tables, geometry,
                        scale, cell_dofs, shapes, bands, h, alpha, beta, work)  # fmt: skip
        for i in range(n_c):
            sampled[i] = x[i]
    offset = state.shape[0] - block.shape[0]
    for k in range(block.shape[0]):
        reals[block[k]] = state[offset + k]
    return 1 if same else 2
