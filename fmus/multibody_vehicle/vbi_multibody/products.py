"""Products with the train's fixed block matrices, without scipy.sparse's per-call checks.

`A @ x` with a CSR matrix costs scipy about 5 µs of Python (dispatch, shape and dtype checks,
the output allocation) around its compiled `csr_matvec`; a 20-coach train steps with two such
products and publishes with a third. `RowProduct` calls the same compiled routine with the same
arguments (so the bits are those of `A @ x`) and falls back to `A @ x` where that routine is
not there (a scipy without `scipy.sparse._sparsetools`) or the matrix is dense (BLAS).
`into(x, out)` writes the product into a buffer: the CSR routine adds to a zeroed `out`, as
scipy's product adds to a new zero array; a dense matrix makes the dgemv of `@` through
`ndarray.dot(out=)` (the same bits, tests/vehicle/test_multibody_products.py).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix

try:  # scipy's own compiled kernels behind `csr_matrix @ vector` / `@ matrix`
    from scipy.sparse._sparsetools import csr_matvec, csr_matvecs
except ImportError:  # pragma: no cover - other scipy layouts: the public product
    csr_matvec = csr_matvecs = None


class RowProduct:
    """y = A x for a fixed A (a dense array or a CSR matrix), as `A @ x` computes it."""

    def __init__(self, A):
        self.matrix = A
        self.direct = isinstance(A, csr_matrix) and csr_matvec is not None and A.dtype == np.float64
        if self.direct:
            A.sort_indices()  # what scipy's product would use (a no-op for matrices built here)
            self._arguments = (A.shape[0], A.shape[1], A.indptr, A.indices, A.data)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """A x for a float vector x (contiguous), a new array."""
        if not self.direct or x.dtype != np.float64 or x.ndim != 1 or not x.flags.c_contiguous:
            return self.matrix @ x
        y = np.zeros(self._arguments[0])
        csr_matvec(*self._arguments, x, y)
        return y

    def into(self, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """A x for a contiguous float vector x, written into `out` (contiguous, m floats)."""
        if self.direct:
            out.fill(0.0)
            csr_matvec(*self._arguments, x, out)
        elif isinstance(self.matrix, np.ndarray):
            self.matrix.dot(x, out=out)
        else:  # pragma: no cover - a CSR matrix without scipy's kernels
            np.copyto(out, self.matrix @ x)
        return out

    def columns_into(self, X: np.ndarray, flat: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`columns(X)` written into `out` (m, k), with `flat` (n k floats, C order) the buffer that
        X is copied into first, as `columns` ravels it."""
        if not self.direct:
            np.copyto(out, np.asarray(self.matrix @ X))
            return out
        m, n, indptr, indices, data = self._arguments
        np.copyto(flat.reshape(X.shape), X)
        out.fill(0.0)
        csr_matvecs(m, n, X.shape[1], indptr, indices, data, flat, out.reshape(-1))
        return out

    def columns(self, X: np.ndarray) -> np.ndarray:
        """A X for a float matrix X (n, k), a new (m, k) array, as `A @ X`."""
        if not self.direct or X.dtype != np.float64 or X.ndim != 2:
            return np.asarray(self.matrix @ X)
        m, n, indptr, indices, data = self._arguments
        k = X.shape[1]
        Y = np.zeros((m, k))
        csr_matvecs(m, n, k, indptr, indices, data, X.ravel(), Y.ravel())
        return Y
