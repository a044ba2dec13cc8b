"""Which implementation does IQN-ILS's least-squares update: the numba kernel or the plain numpy path.

`COSIM_MASTER_KERNEL` chooses: "auto" (default: the kernel if numba imports and, on a small
problem, gives the plain path's bits; else the plain path), "numpy" (force the plain path, e.g. in
tests), "numba" (require the kernel; an error if it cannot load). The kernel (`iqn_kernel.py`) is
cached by numba next to its source (or in numba's user cache), so a process pays its load
(tenths of a second with numba already imported), not its compilation.
"""

from __future__ import annotations

import logging
import os
from types import ModuleType

import numpy as np

ENV = "COSIM_MASTER_KERNEL"
MODES = ("auto", "numpy", "numba")

log = logging.getLogger("cosim.master")
_kernels: dict[str, ModuleType | None] = {}


def kernel_mode() -> str:
    mode = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if mode not in MODES:
        from cosim.errors import ConfigurationError

        raise ConfigurationError(f"{ENV} must be one of {MODES}, got {mode!r}")
    return mode


def iqn_kernel() -> ModuleType | None:
    """The compiled IQN-ILS update (`iqn_kernel.update`), or None for the plain path."""
    mode = kernel_mode()
    if mode == "numpy":
        return None
    if mode not in _kernels:
        try:
            from cosim.acceleration import iqn_kernel as module

            if not _agrees(module):
                raise RuntimeError("the compiled IQN-ILS update differs from the plain path on this build")
            _kernels[mode] = module
        except Exception as exc:
            if mode == "numba":
                raise
            log.debug("IQN-ILS uses the plain path: %s", exc)
            _kernels[mode] = None
    return _kernels[mode]


def _agrees(module: ModuleType) -> bool:
    """The kernel's iterate equals the plain path's, bit for bit, on a few small problems (other
    numpy/BLAS builds than the ones it was checked on may sum differently: then the plain path)."""
    from cosim.acceleration.qr_filter import qr_filter

    rng = np.random.default_rng(14)
    for m, n in ((1, 1), (2, 1), (2, 3), (5, 4)):
        v, w = rng.standard_normal((n, m)), rng.standard_normal((n, m))
        weights, residual, x_tilde = rng.random(m) + 0.5, rng.standard_normal(m), rng.standard_normal(m)
        kept = np.empty(n, dtype=np.intp)
        k, prefix, got = module.update(
            v, w, 0, n, weights, residual, x_tilde, -weights, 1e-8, kept, module.FLAGS
        )
        qr = qr_filter(v.T * weights[:, None], 1e-8)
        columns = w.T[:, : qr.kept.size] if qr.prefix else w[qr.kept].T
        expected = x_tilde + columns.dot(qr.solve(-weights * residual))
        if k != qr.kept.size or not np.array_equal(got, expected):
            return False
    return True
