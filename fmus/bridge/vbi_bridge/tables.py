"""Numeric CSV tables (meshes, irregularity profiles, ballast stiffness) read from user files."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_table(path: str | Path, n_columns: int, what: str) -> np.ndarray:
    """Read a comma-separated table of `n_columns` numbers per row, shape (n_rows, n_columns).

    Blank lines and lines starting with '#' are skipped, and so is the first other line if it is
    not numeric (a header). Relative paths are taken from the current directory. `what` names the
    table in error messages.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what}: file not found: {path}")
    rows = []
    header_allowed = True
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            values = [float(field) for field in text.split(",")]
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise ValueError(f"{what}: {path}:{number}: not a row of numbers: {line!r}") from None
        header_allowed = False
        if len(values) != n_columns:
            raise ValueError(f"{what}: {path}:{number}: expected {n_columns} columns, got {len(values)}")
        rows.append(values)
    if not rows:
        raise ValueError(f"{what}: {path} holds no rows")
    table = np.array(rows, dtype=float)
    if not np.all(np.isfinite(table)):
        raise ValueError(f"{what}: {path} holds non-finite values")
    return table


def read_profile(path: str | Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Read a two-column table `x,value` with strictly increasing x and at least two rows."""
    table = read_table(path, 2, what)
    x, value = table[:, 0], table[:, 1]
    if len(x) < 2 or np.any(np.diff(x) <= 0):
        raise ValueError(f"{what}: {path}: x must be strictly increasing with at least two rows")
    return x, value
