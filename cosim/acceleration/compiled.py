"""Which implementation does the Aitken and IQN-ILS updates: the numba kernels or the plain numpy path.

`COSIM_MASTER_KERNEL` chooses: "auto" (default: the kernel if numba imports and, on a small
problem, gives the plain path's bits; else the plain path), "numpy" (force the plain path, e.g. in
tests), "numba" (require the kernels; an error if they cannot load). The kernels (`kernels.py`) are
cached by numba next to their source (or in numba's user cache), so a process pays their load
(tenths of a second with numba already imported), not their compilation.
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


def kernels() -> ModuleType | None:
    """The compiled updates (`kernels.aitken`, `kernels.next_iterate`), or None for the plain path."""
    mode = kernel_mode()
    if mode == "numpy":
        return None
    if mode not in _kernels:
        _kernels[mode] = None  # the plain path while the check below builds its IQN-ILS instances
        try:
            from cosim.acceleration import kernels as module

            if not _agrees(module):
                raise RuntimeError("the compiled updates differ from the plain path on this build")
            _kernels[mode] = module
        except Exception as exc:
            if mode == "numba":
                raise
            log.debug("the accelerations use the plain path: %s", exc)
            _kernels[mode] = None
    return _kernels[mode]


def _agrees(module: ModuleType) -> bool:
    """Aitken and IQN-ILS with the kernels give the plain path's iterates, bit for bit, on small
    problems (other numpy/BLAS builds than the ones they were checked on may sum differently: then
    the plain path). This also loads the compiled code once, before any step is timed."""
    from cosim.acceleration.aitken import AitkenRelaxation
    from cosim.acceleration.iqn_ils import IQNILS

    rng = np.random.default_rng(14)
    for make in (AitkenRelaxation, lambda: IQNILS(reuse=2)):
        for m in (1, 2, 5):
            a = 0.5 * rng.standard_normal((m, m)) / m
            b = rng.standard_normal(m)
            fast, plain = make(), make()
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
