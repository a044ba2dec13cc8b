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
        _kernels[mode] = None  # the plain path while the check below builds its IQN-ILS instances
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
    """IQN-ILS with the kernel gives the plain path's iterates, bit for bit, on small problems (other
    numpy/BLAS builds than the ones it was checked on may sum differently: then the plain path).
    This also loads the compiled code once, before any step is timed."""
    from cosim.acceleration.iqn_ils import IQNILS

    rng = np.random.default_rng(14)
    for m in (1, 2, 5):
        a = 0.5 * rng.standard_normal((m, m)) / m
        b = rng.standard_normal(m)
        fast, plain = IQNILS(reuse=2), IQNILS(reuse=2)
        fast._kernel, plain._kernel = module, None
        for acceleration in (fast, plain):
            acceleration.setup(["q"] * m)
        x_fast = x_plain = np.zeros(m)
        for step in range(3):
            for _ in range(3):
                x_fast = fast.next_iterate(x_fast, a @ x_fast + b * (1 + step) - x_fast)
                x_plain = plain.next_iterate(x_plain, a @ x_plain + b * (1 + step) - x_plain)
                if not np.array_equal(x_fast, x_plain):
                    return False
            fast.step_converged()
            plain.step_converged()
    return True
