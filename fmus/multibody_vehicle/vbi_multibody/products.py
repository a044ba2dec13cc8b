"""Products with the train's fixed block matrices, without scipy.sparse's per-call checks.

`A @ x` with a CSR matrix costs scipy about 5 µs of Python (dispatch, shape and dtype checks,
the output allocation) around its compiled `csr_matvec`; a 20-coach train steps with two such
products and publishes with a third. `RowProduct` calls the same compiled routine with the same
arguments (so the bits are those of `A @ x`) and falls back to `A @ x` where that routine is
not there (a scipy without `scipy.sparse._sparsetools`) or the matrix is dense (BLAS).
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

    def columns(self, X: np.ndarray) -> np.ndarray:
        """A X for a float matrix X (n, k), a new (m, k) array, as `A @ X`."""
        if not self.direct or X.dtype != np.float64 or X.ndim != 2:
            return np.asarray(self.matrix @ X)
        m, n, indptr, indices, data = self._arguments
        k = X.shape[1]
        Y = np.zeros((m, k))
        csr_matvecs(m, n, k, indptr, indices, data, X.ravel(), Y.ravel())
        return Y
