"""One view of an FMU's model description: variables by name and value reference, FMI 3 array
elements addressed as `x[i]`, array sizes, units and parameters.

The scenario checks (`cosim.scenario.ports`) and the loaded instance (`cosim.fmu`) both read a model
description through this class, so "which variable does `x[3]` name" has one answer.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

REAL_TYPES = ("Real", "Float64")
PARAMETER_CAUSALITIES = ("parameter", "structuralParameter")
ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>\d+)\]$")

# parsed model descriptions by archive and content (`_content_key`): a run reads each FMU's several
# times (the scenario checks, the state probe's instance, the run's instance); the bridge's is
# ~0.3 MB of XML, ~40 ms a parse. Nobody mutates a parsed description.
_PARSED: dict[tuple, Any] = {}
MAX_PARSED = 64


class ModelDescriptionView:
    """Name lookup over an FMPy model description (FMI 2 or 3), built once per FMU file."""

    def __init__(self, model_description: Any, path: str | Path):
        md = model_description
        self.path = Path(path)
        self.model_description = md
        self.fmi_version = "2.0" if md.fmiVersion == "2.0" else md.fmiVersion
        self.fmi3 = md.fmiVersion != "2.0"
        self.variables: dict[str, Any] = {v.name: v for v in md.modelVariables}
        self.by_vr: dict[int, Any] = {v.valueReference: v for v in md.modelVariables}
        self._units: dict[str, str] = {}
        for v in md.modelVariables:
            unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)
            if unit:
                self._units[v.name] = unit

    @classmethod
    def read(cls, path: str | Path, label: str, error: Callable[[str], Exception]) -> ModelDescriptionView:
        """Read `path`'s model description (parsed once per file version and process); FMPy's bare
        exceptions become `error` naming `label`."""
        from fmpy import read_model_description

        key = _content_key(path)
        md = _PARSED.get(key) if key is not None else None
        if md is None:
            try:
                md = read_model_description(str(path), validate=False)
            except Exception as exc:  # FMPy raises bare exceptions on malformed archives
                raise error(f"{label}: cannot read the model description of {path}: {exc}") from None
            if key is not None:
                if len(_PARSED) >= MAX_PARSED:  # bounded: a long sweep must not grow
                    _PARSED.pop(next(iter(_PARSED)))
                _PARSED[key] = md
        return cls(md, path)

    @property
    def co_simulation(self) -> Any:
        return self.model_description.coSimulation

    @property
    def can_iterate(self) -> bool:
        """True when the FMU declares canGetAndSetFMUstate (needed for rollback)."""
        cs = self.co_simulation
        return bool(cs and cs.canGetAndSetFMUstate)

    def lookup(self, name: str) -> tuple[Any, int | None] | None:
        """(variable, element or None) for "x" or "x[i]" (an FMI 2 scalar, or element i of an
        FMI 3 array); None if there is no such variable or element."""
        var = self.variables.get(name)
        if var is not None:
            return var, None
        match = ELEMENT.match(name)
        if match:
            var = self.variables.get(match["base"])
            if var is not None and getattr(var, "dimensions", None):
                index = int(match["index"])
                return (var, index) if index < self.array_size(var) else None
        return None

    def array_of(self, name: str) -> Any | None:
        """The FMI 3 array that "x[i]" would be an element of (for an index out of range), else None."""
        match = ELEMENT.match(name)
        var = self.variables.get(match["base"]) if match else None
        return var if var is not None and getattr(var, "dimensions", None) else None

    def has(self, name: str) -> bool:
        return self.lookup(name) is not None

    def is_scalar(self, name: str) -> bool:
        """`name` is a variable that is not an array."""
        var = self.variables.get(name)
        return var is not None and not getattr(var, "dimensions", None)

    def array_size(self, var: Any) -> int:
        """Number of elements of an FMI 3 array (dimensions by start value or by a structural parameter)."""
        size = 1
        for dim in var.dimensions:
            start = dim.start if dim.start is not None else self.by_vr[dim.valueReference].start
            size *= int(start)
        return size

    def size(self, var: Any) -> int:
        """Values the variable holds: its array size, 1 for a scalar."""
        return self.array_size(var) if getattr(var, "dimensions", None) else 1

    def unit(self, var: Any) -> str | None:
        return self._units.get(var.name)

    def real_outputs(self) -> list[str]:
        """Names of every Real/Float64 output (FMI 3 arrays by their array name)."""
        return [
            v.name
            for v in self.model_description.modelVariables
            if v.causality == "output" and v.type in REAL_TYPES
        ]

    def element_names(self, var: Any) -> list[str]:
        """`x` for a scalar, `x[0]` … `x[n-1]` for an FMI 3 array of n elements."""
        if not getattr(var, "dimensions", None):
            return [var.name]
        return [f"{var.name}[{i}]" for i in range(self.array_size(var))]


def _content_key(path: str | Path) -> tuple | None:
    """What identifies an FMU archive's model description: the archive (path, inode, size, mtime)
    and its modelDescription.xml member's CRC-32 and size from the zip directory, so a file rewritten
    in place within the clock's resolution is still told apart. None (no caching) for anything that
    is not a readable zip archive: FMPy then says what is wrong with it."""
    import zipfile

    try:
        resolved = Path(path).resolve()
        info = resolved.stat()
        with zipfile.ZipFile(resolved) as archive:
            member = archive.getinfo("modelDescription.xml")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    return (str(resolved), info.st_ino, info.st_size, info.st_mtime_ns, member.CRC, member.file_size)
