"""Which implementation steps the FE bridge: the compiled kernel (`step_kernel.py`, numba, the
optional extra `fast`) or the plain numpy path.

`VBI_BRIDGE_KERNEL` chooses: "auto" (default: the kernel if numba imports, else numpy), "numpy"
(force the plain path, e.g. in tests), "numba" (require the kernel; an error if numba is missing).

numba's on-disk cache is keyed by the source file's path and modification time, and an FMU is
extracted to a new temporary folder by every process, so compiling in place would recompile
(seconds) in every run. The kernel's source is therefore copied once into a cache folder named by
its hash (`VBI_KERNEL_CACHE`, else `$COSIM_CACHE/kernels`, else `~/.cache/vbi-cosim/kernels`) and imported from there under a
name of the same hash: every process and every copy of the FMU then shares one compiled kernel.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

ENV = "VBI_BRIDGE_KERNEL"
CACHE_ENV = "VBI_KERNEL_CACHE"
MODES = ("auto", "numpy", "numba")
SOURCE = Path(__file__).with_name("step_kernel.py")

_kernels: dict[str, ModuleType | None] = {}


def kernel_mode() -> str:
    mode = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise ValueError(f"{ENV} must be one of {MODES}, got {mode!r}")
    return mode


def kernels() -> ModuleType | None:
    """The compiled kernels (`step_kernel.py`: `sample_and_step`, `newmark_step`, `probe_contacts`), or None for the
    numpy path (see the module docstring)."""
    mode = kernel_mode()
    if mode == "numpy":
        return None
    if mode not in _kernels:
        try:
            _kernels[mode] = _load()
        except Exception:
            if mode == "numba":
                raise
            _kernels[mode] = None  # numba missing or unusable: the numpy path
    return _kernels[mode]


def _cache_root() -> Path:
    given = os.environ.get(CACHE_ENV)
    if given:
        return Path(given)
    if os.environ.get("COSIM_CACHE"):  # next to the built FMUs (cosim.build.cache_dir)
        return Path(os.environ["COSIM_CACHE"]) / "kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "vbi-cosim" / "kernels"


def _load() -> ModuleType:
    """Import the kernel from its hash-named copy (made once; written atomically)."""
    import numba  # noqa: F401  (ImportError: the numpy path)

    source = SOURCE.read_bytes()
    digest = hashlib.sha256(source).hexdigest()[:16]
    name = f"vbi_bridge_step_kernel_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    folder = _cache_root() / name
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        folder = Path(tempfile.gettempdir()) / f"vbi-cosim-kernels-{os.getuid()}" / name
        folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists() or path.read_bytes() != source:
        handle, temporary = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(handle, "wb") as out:
            out.write(source)
        os.replace(temporary, path)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
