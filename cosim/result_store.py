"""Binary result tables: float64 rows appended to one raw file per table, read back by numpy.

A run writes `results.f64` (time and the written columns) and `steps.f64` (per-step convergence
records) as little-endian float64 rows, C order, no header; `results.store.json` names the
columns of each. A row costs a copy into a block in memory; the block goes to the file when full
or, while rows come in, at least every `FLUSH_SECONDS`, and on `flush()`/`close()` (the run's
`finally`, so an error, SIGINT or SIGTERM loses nothing). Only a SIGKILL can lose the rows of the
last `FLUSH_SECONDS`; a torn last row is dropped on reading. The CSV files are written from these
at the end of the run (`write_csv`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

STORE_JSON = "results.store.json"
FORMAT = "vbi-cosim float64 rows"
DTYPE = np.dtype("<f8")
BLOCK_ROWS = 512
FLUSH_SECONDS = 0.25
NUMBER_FORMAT = "%.17g"  # 17 significant digits round-trip every double


class RowStore:
    """Rows of `len(names)` float64 appended to `path` through a block of `BLOCK_ROWS` in memory."""

    def __init__(self, path: Path, names: Sequence[str], block_rows: int = BLOCK_ROWS):
        self.path = Path(path)
        self.names = list(names)
        self.width = len(self.names)
        self.rows = 0
        self._block = np.empty((block_rows, self.width), dtype=DTYPE)
        self._k = 0
        self._deadline = time.monotonic() + FLUSH_SECONDS
        self._file = open(self.path, "wb")

    def append(self, row: np.ndarray | Sequence[float]) -> None:
        k = self._k
        self._block[k] = row
        self._k = k = k + 1
        self.rows += 1
        if k == len(self._block) or (k & 15 == 0 and time.monotonic() > self._deadline):
            self.flush()

    def extend(self, rows: np.ndarray) -> None:
        """Append a block of rows: written to the file, and the file to the OS, at once."""
        if self._file.closed:
            return  # as append(): rows after close() go nowhere
        if self._k:
            self._file.write(self._block[: self._k].tobytes())
            self._k = 0
        self._file.write(np.ascontiguousarray(rows, dtype=DTYPE).reshape(-1, self.width).tobytes())
        self.rows += len(rows)
        self._file.flush()
        self._deadline = time.monotonic() + FLUSH_SECONDS

    def flush(self) -> None:
        """Write the rows held in memory to the file (and the file to the OS)."""
        if self._file.closed:
            return
        if self._k:
            self._file.write(self._block[: self._k].tobytes())
            self._k = 0
        self._file.flush()
        self._deadline = time.monotonic() + FLUSH_SECONDS

    def close(self) -> None:
        self.flush()
        if not self._file.closed:
            self._file.close()

    def read(self) -> np.ndarray:
        """Every row appended so far, shape (rows, width)."""
        self.flush()
        return read_rows(self.path, self.width)


def read_rows(path: Path, width: int) -> np.ndarray:
    """The whole rows of a `RowStore` file (a torn last row, from a killed process, is dropped)."""
    data = np.fromfile(path, dtype=DTYPE)
    rows = data.size // width if width else 0
    return data[: rows * width].reshape(rows, width)


def write_store_index(folder: Path, tables: dict[str, RowStore]) -> None:
    """`results.store.json`: the file and the column names of every table."""
    index = {
        "format": FORMAT,
        "version": 1,
        "dtype": DTYPE.str,
        "tables": {name: {"file": t.path.name, "columns": t.names} for name, t in tables.items()},
    }
    (Path(folder) / STORE_JSON).write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")


def read_store(folder: Path, table: str) -> tuple[list[str], np.ndarray] | None:
    """(column names, rows) of `table` in a run's folder, or None if the folder has no store."""
    index_path = Path(folder) / STORE_JSON
    if not index_path.exists():
        return None
    index = json.loads(index_path.read_text(encoding="utf-8"))
    entry = index["tables"].get(table)
    if entry is None or not (Path(folder) / entry["file"]).exists():
        return None
    names = list(entry["columns"])
    return names, read_rows(Path(folder) / entry["file"], len(names))


def write_csv(path: Path, names: Sequence[str], rows: np.ndarray, chunk: int = 4096) -> None:
    """The FMPy layout: quoted header of names, then `%.17g` values (written in chunks of rows)."""
    line = ",".join([NUMBER_FORMAT] * len(names)) + "\n"
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for start in range(0, len(rows), chunk):
            block = rows[start : start + chunk]
            f.write((line * len(block)) % tuple(block.ravel().tolist()))  # one format per chunk
