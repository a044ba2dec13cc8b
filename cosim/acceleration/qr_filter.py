"""QR factorisation of the quasi-Newton difference matrix that drops near-dependent columns.

Columns are taken in the order given (newest first, so newer information wins). A column is
dropped when its component orthogonal to the columns kept before it is below `threshold` times
its own norm, i.e. |R_jj| < threshold·|v_j| (the "QR2" filter of Haelterman et al. 2016, as in
preCICE). Implemented with LAPACK's Householder QR: factorise the first m candidate columns, drop
the first offending column, repeat (rarely more than once per call); at most m = rows columns can
be independent, so later ones are not considered.

LAPACK is called directly (dgeqrf/dorgqr/dtrtrs, the routines behind numpy.linalg.qr): on the
few-column matrices of a coupling step numpy's wrappers cost 15 µs a call, the routines 1 µs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import lapack

try:  # np.einsum without its Python wrapper: with optimize=False (its default) it calls this
    from numpy._core.multiarray import c_einsum
except ImportError:  # numpy < 2
    from numpy.core.multiarray import c_einsum  # type: ignore[no-redef]


@dataclass
class FilteredQR:
    """V[:, kept] = Q R with Q orthonormal (m × k) and R upper triangular (k × k)."""

    kept: np.ndarray
    q: np.ndarray
    r: np.ndarray
    prefix: bool = False  # kept is 0, 1, ..., k-1: V[:, kept] is the view V[:, :k]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Least-squares α minimising |V[:, kept] α − rhs|."""
        if self.kept.size == 0:
            return np.empty(0)
        # R is triangular, well conditioned after filtering; ndarray.dot is @ without matmul's dispatch
        alpha, info = lapack.dtrtrs(self.r, self.q.T.dot(rhs))
        if info != 0:
            raise np.linalg.LinAlgError(f"triangular solve failed (LAPACK dtrtrs info {info})")
        return alpha


def qr_filter(v: np.ndarray, threshold: float) -> FilteredQR:
    """Filtered QR of the columns of `v` (m × n)."""
    m, n = v.shape
    norms = np.sqrt(c_einsum("ij,ij->j", v, v)).tolist()
    candidates = [j for j, norm in enumerate(norms) if norm > 0.0]  # plain floats: a few columns only
    while candidates:
        kept = candidates[:m]
        k = len(kept)
        prefix = kept[-1] == k - 1  # increasing: the first k columns
        q, r = householder_qr(v[:, :k] if prefix else v[:, kept])  # LAPACK gets a copy either way
        diagonal = r.diagonal().tolist()
        bad = [i for i, (d, j) in enumerate(zip(diagonal, kept)) if abs(d) < threshold * norms[j]]
        if not bad:
            return FilteredQR(kept=np.array(kept, dtype=np.intp), q=q, r=r, prefix=prefix)
        del candidates[bad[0]]
    return FilteredQR(kept=np.zeros(0, dtype=np.intp), q=np.zeros((m, 0)), r=np.zeros((0, 0)))


def householder_qr(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reduced QR of a (m × k, k <= m) by LAPACK dgeqrf + dorgqr, as numpy.linalg.qr computes it."""
    k = a.shape[1]
    packed, tau, _, info = lapack.dgeqrf(a)
    if info != 0:
        raise np.linalg.LinAlgError(f"QR factorisation failed (LAPACK dgeqrf info {info})")
    r = np.where(_upper(k), packed[:k, :k], 0.0)  # np.triu, without rebuilding its mask every call
    q, _, info = lapack.dorgqr(packed[:, :k], tau)
    if info != 0:
        raise np.linalg.LinAlgError(f"QR factorisation failed (LAPACK dorgqr info {info})")
    return q, r


@lru_cache(maxsize=256)
def _upper(k: int) -> np.ndarray:
    """Boolean mask of the upper triangle (diagonal included) of a k × k matrix."""
    return np.triu(np.ones((k, k), dtype=bool))
