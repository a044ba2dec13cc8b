"""Results of a run: streamed to a binary store as the run goes, kept as arrays, and summarised.

Files (docs/scenario-format.md, "What a run writes"): `results.f64` and `steps.f64` with their
index `results.store.json` (float64 rows streamed during the run, `cosim.result_store`), then at
the end of the run, from those, `results.csv` (FMPy layout: quoted header of names, `time`
first) and `steps.csv` (per-step iterations and residuals); `results.units.json` (column -> unit
sidecar), `summary.json`. The store is flushed in the run's `finally`, so a run that fails or is
interrupted leaves every row it computed on disk, and its CSV files too.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from itertools import chain
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np

from cosim import result_store
from cosim.result_store import RowStore, read_store, write_csv, write_store_index

RESULTS_CSV = "results.csv"
UNITS_JSON = "results.units.json"
STEPS_CSV = "steps.csv"
SUMMARY_JSON = "summary.json"
RESOLVED_JSON = "scenario.resolved.json"
RESOLVED_TOML = "scenario.resolved.toml"  # the case as a scenario file: `cosim run` it as is
NUMBER_FORMAT = "%.17g"  # 17 significant digits round-trip every double (FMPy writes 16, which do not: 0.006000000000000001)
CHUNK_STEPS = 512  # samples the recorder processes at once (see Recorder)
STEP_FIELDS = ("step", "time", "iterations", "residual", "compatibility", "rollbacks", "converged")


class CsvStream:
    """A CSV file written row by row, each row flushed to the OS as soon as it is written.

    No longer used by the recorder (it streams `RowStore`s and writes the CSV at the end); kept
    for callers that want a text file growing row by row.
    """

    def __init__(self, path: Path, names: Sequence[str]):
        self.path = Path(path)
        self._file = open(self.path, "w", encoding="utf-8", newline="")
        self._file.write(",".join(f'"{n}"' for n in names) + "\n")
        self._file.flush()

    def write(self, values: Iterable[float]) -> None:
        self._file.write(",".join(NUMBER_FORMAT % v for v in values) + "\n")
        self._file.flush()

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


class Extrema:
    """Running max |x| and r.m.s. (sqrt of the mean of x² over the samples) of several series."""

    def __init__(self, size: int):
        self.max_abs = np.zeros(size)
        self._sum_sq = np.zeros(size)
        self.count = 0

    def add(self, values: np.ndarray) -> None:
        np.maximum(self.max_abs, np.abs(values), out=self.max_abs)
        self._sum_sq += values * values
        self.count += 1

    def add_rows(self, rows: np.ndarray) -> None:
        """`add` of every row of a (samples, series) block, to the bit: the squares are summed in
        row order (a cumulative sum, never numpy's pairwise sum), NaN stays NaN in the maxima."""
        if not len(rows):
            return
        np.maximum(self.max_abs, np.abs(rows).max(axis=0), out=self.max_abs)
        squares = rows * rows
        squares[0] += self._sum_sq
        self._sum_sq[:] = np.add.accumulate(squares, axis=0)[-1]
        self.count += len(rows)

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(self._sum_sq / self.count) if self.count else np.full_like(self._sum_sq, np.nan)


class GrowingTable:
    """Rows of floats appended one at a time into blocks of fixed size (no list per row)."""

    BLOCK = 4096

    def __init__(self, width: int):
        self.width = width
        self.rows = 0
        self._blocks: list[np.ndarray] = []

    def append(self, row: Any) -> None:
        k = self.rows % self.BLOCK
        if k == 0:
            self._blocks.append(np.empty((self.BLOCK, self.width)))
        self._blocks[-1][k] = row
        self.rows += 1

    def extend(self, rows: np.ndarray) -> None:
        """`append` of every row of a block (copied block by block)."""
        done = 0
        while done < len(rows):
            k = self.rows % self.BLOCK
            if k == 0:
                self._blocks.append(np.empty((self.BLOCK, self.width)))
            take = min(self.BLOCK - k, len(rows) - done)
            self._blocks[-1][k : k + take] = rows[done : done + take]
            self.rows += take
            done += take

    def array(self) -> np.ndarray:
        if not self._blocks:
            return np.empty((0, self.width))
        return np.concatenate(self._blocks)[: self.rows]


class ConvergenceTally:
    """`convergence_summary` of the accepted steps, accumulated step by step (constant memory)."""

    def __init__(self) -> None:
        self.steps = 0
        self.iterations = 0
        self.max_iterations = 0
        self.max_residual = -math.inf  # over non-NaN residuals
        self.finite_residual = False
        self.final_residual = math.nan
        self.max_compatibility = -math.inf  # over finite values
        self.unconverged = 0
        self.rollbacks = 0

    def add(
        self, iterations: int, residual: float, compatibility: float, rollbacks: int, converged: bool
    ) -> None:
        self.steps += 1
        self.iterations += iterations
        self.max_iterations = max(self.max_iterations, iterations)
        if not math.isnan(residual):
            self.max_residual = max(self.max_residual, residual)
            self.finite_residual = self.finite_residual or math.isfinite(residual)
        self.final_residual = residual
        if math.isfinite(compatibility):
            self.max_compatibility = max(self.max_compatibility, compatibility)
        self.unconverged += not converged
        self.rollbacks += rollbacks

    def add_records(self, records: np.ndarray) -> None:
        """`add` of every step record (rows of `STEP_FIELDS`), vectorised and equal to the bit: the
        maxima keep the first of equal values as Python's `max` does, counts stay Python ints."""
        if not len(records):
            return
        iterations, residual, compatibility = records[:, 2], records[:, 3], records[:, 4]
        self.steps += len(records)
        self.iterations += int(iterations.sum())
        self.max_iterations = max(self.max_iterations, int(iterations.max()))
        numbers = residual[~np.isnan(residual)]
        self.max_residual = first_max(self.max_residual, numbers)
        self.finite_residual = self.finite_residual or bool(np.isfinite(numbers).any())
        self.final_residual = float(residual[-1])
        self.max_compatibility = first_max(self.max_compatibility, compatibility[np.isfinite(compatibility)])
        self.unconverged += int((records[:, 6] == 0.0).sum())
        self.rollbacks += int(records[:, 5].sum())

    def summary(self) -> dict[str, Any]:
        if self.steps == 0:
            return {"steps": 0}
        return {
            "steps": self.steps,
            "mean_iterations": self.iterations / self.steps,
            "max_iterations": self.max_iterations,
            "max_residual": self.max_residual if self.finite_residual else None,
            "final_residual": self.final_residual,
            "max_compatibility": self.max_compatibility if self.max_compatibility > -math.inf else None,
            "unconverged_steps": self.unconverged,
            "rollbacks": self.rollbacks,
        }


class Recorder:
    """Reads the result columns after every step, streams the decimated series and summarises.

    `columns` are `cosim.scenario.system.Column`s; `instances` maps instance names to loaded
    `FmuInstance`s. Every step feeds the extrema and the convergence tally (the summary ignores
    decimation); every `decimation`-th step and the last one are written. With a `folder` the
    rows and step records go only to disk (memory does not grow with the steps; `series()` and
    `stats()` read them back); without one they are kept in memory.

    A step costs one copy of each instance's values into a chunk of `chunk` rows and a tuple of
    its convergence figures; scaling, extrema, decimation, the convergence tally and the
    `watch`ers (the contact monitor) work on a whole chunk at once, when it is full, at least every
    `FLUSH_SECONDS` while steps come in (so a killed run loses no more than before), and on
    `close()` (the run's `finally`).
    """

    def __init__(
        self,
        columns: Sequence[Any],
        instances: Mapping[str, Any],
        n_steps: int,
        decimation: int = 1,
        folder: Path | None = None,
        chunk: int = CHUNK_STEPS,
    ):
        from cosim.coupling import as_index  # here, not at import: reading results loads no FMU code

        self.columns = list(columns)
        self.decimation = decimation
        self.n_steps = n_steps
        self._chunk = max(int(chunk), 1)
        readers, spans, source = [], [], np.zeros(len(self.columns), dtype=np.intp)
        width = 0
        for name, inst in instances.items():
            cols = [j for j, c in enumerate(self.columns) if c.instance == name]
            if not cols:
                continue
            variables = list(dict.fromkeys(self.columns[j].variable for j in cols))
            group = inst.group(variables)
            for j in cols:  # where column j sits in a raw row (the groups' values side by side)
                source[j] = width + variables.index(self.columns[j].variable)
            read_into = getattr(group, "read_into", None)  # a FmuInstance's group; stand-ins may only get()
            if read_into is None:
                read_into = lambda out, group=group: out.__setitem__(slice(None), group.get())
            readers.append(read_into)
            spans.append((width, width + len(variables)))
            width += len(variables)
        unread = [j for j, c in enumerate(self.columns) if c.instance not in instances]
        source[unread] = width  # a column of an instance not given reads a zero
        self._raw = np.zeros((self._chunk, width + 1))
        # the views each step reads into, made once: a step allocates no array
        self._targets = [
            [(read, self._raw[i, a:b]) for read, (a, b) in zip(readers, spans)] for i in range(self._chunk)
        ]
        self._source = as_index(source)
        self._scale = np.array([c.scale for c in self.columns], dtype=float)
        self._unscaled = bool(np.all(self._scale == 1.0))  # x * 1.0 is x: only the offset is added
        self._offset = np.array([c.offset for c in self.columns], dtype=float)
        self._written = np.array([j for j, c in enumerate(self.columns) if c.write], dtype=np.intp)
        self._all_written = len(self._written) == len(self.columns)  # then a row is the sample as it is
        self.names = [self.columns[j].name for j in self._written]
        self.units = {"time": "s", **{self.columns[j].name: self.columns[j].unit for j in self._written}}
        self._rows = 0  # rows written (decimated), not counting the chunk in memory
        self._extrema = Extrema(len(self.columns))
        self._convergence = ConvergenceTally()
        self._index = {c.name: j for j, c in enumerate(self.columns)}
        self._positions: dict[tuple[str, ...], np.ndarray] = {}  # see values()
        self._current = np.zeros(len(self.columns))  # the last sample of the last chunk processed
        self._times: list[float] = [0.0] * self._chunk  # lists: a step stores a reference, no numpy call
        self._step_of: list[int] = [0] * self._chunk
        self._n = 0  # samples in the chunk
        self._records: list[tuple] = [()] * self._chunk  # step records in the chunk
        self._m = 0
        self._record_of = attrgetter(*STEP_FIELDS)
        self._deadline = time.monotonic() + result_store.FLUSH_SECONDS
        self._watchers: list[Callable[[np.ndarray, np.ndarray, np.ndarray], None]] = []
        self.steps = 0
        self.folder = Path(folder) if folder else None
        self._store: RowStore | None = None
        self._steps_store: RowStore | None = None
        self._rows_kept: GrowingTable | None = None
        self._steps_kept: GrowingTable | None = None
        self._closed = False
        # where rows go (both take extend(rows)): the tables in memory, or the file stores
        self._row_sink: RowStore | GrowingTable
        self._step_sink: RowStore | GrowingTable
        if not self.folder:
            self._rows_kept = self._row_sink = GrowingTable(1 + len(self._written))
            self._steps_kept = self._step_sink = GrowingTable(len(STEP_FIELDS))
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            (self.folder / UNITS_JSON).write_text(json.dumps(self.units, indent=1) + "\n")
            for stale in (RESULTS_CSV, STEPS_CSV):  # written again at close(), from the store
                (self.folder / stale).unlink(missing_ok=True)
            self._store = self._row_sink = RowStore(self.folder / "results.f64", ["time", *self.names])
            self._steps_store = self._step_sink = RowStore(self.folder / "steps.f64", STEP_FIELDS)
            write_store_index(self.folder, {"results": self._store, "steps": self._steps_store})

    def sample(self, step: int, t: float) -> None:
        """Read every column at the end of step `step` (0 = the initial state at t0)."""
        n = self._n
        for read_into, out in self._targets[n]:
            read_into(out)
        self._times[n] = t
        self._step_of[n] = step
        self._n = n = n + 1
        if n == self._chunk or (n & 15 == 0 and time.monotonic() > self._deadline):
            self.flush()

    def log_step(self, stats: Any) -> None:
        """Record one accepted step's convergence figures (a master `StepStats`)."""
        m = self._m
        self._records[m] = self._record_of(stats)
        self.steps += 1
        self._m = m = m + 1
        if m == self._chunk:
            self.flush()

    def watch(self, watcher: Callable[[np.ndarray, np.ndarray, np.ndarray], None]) -> None:
        """Call `watcher(steps, times, values)` with every chunk of samples (values: one row per
        sample, one column per result column, scaled, in the order of `columns`)."""
        self._watchers.append(watcher)

    def column_positions(self, names: Sequence[str]) -> np.ndarray:
        """Where columns sit in the rows a watcher gets."""
        return np.array([self._index[n] for n in names], dtype=np.intp)

    def flush(self) -> None:
        """Process the chunk in memory: extrema and tally, rows and records to their sinks, watchers."""
        self._deadline = time.monotonic() + result_store.FLUSH_SECONDS
        m, self._m = self._m, 0
        if m:
            width = len(STEP_FIELDS)
            flat = chain.from_iterable(self._records[:m])
            records = np.fromiter(flat, dtype=float, count=m * width).reshape(m, width)
            records[:, -1] = records[:, -1] != 0.0  # converged: float(bool(x)), as ever
            self._step_sink.extend(records)
            self._convergence.add_records(records)
        n, self._n = self._n, 0
        if not n:
            return
        values = self._scaled(self._raw[:n])
        self._extrema.add_rows(values)
        self._current[:] = values[-1]
        steps = np.fromiter(self._step_of[:n], dtype=np.int64, count=n)
        times = np.fromiter(self._times[:n], dtype=float, count=n)
        keep = (
            slice(None) if self.decimation == 1 else (steps % self.decimation == 0) | (steps == self.n_steps)
        )
        kept = values[keep]
        rows = np.empty((len(kept), 1 + len(self._written)))
        rows[:, 0] = times[keep]
        rows[:, 1:] = kept if self._all_written else kept[:, self._written]
        self._row_sink.extend(rows)
        self._rows += len(rows)
        for watcher in self._watchers:
            watcher(steps, times, values)

    def _scaled(self, raw: np.ndarray) -> np.ndarray:
        """Result values from raw reads (a new array): the same operations as ever, x * scale + offset."""
        values = raw[:, self._source]
        if isinstance(self._source, slice):
            values = values.copy()
        if not self._unscaled:
            values *= self._scale
        values += self._offset  # always: -0.0 + 0.0 is +0.0, as the rows have always had it
        return values

    @property
    def rows(self) -> int:
        """Rows written so far (decimated), the chunk in memory included."""
        if self.decimation == 1:
            return self._rows + self._n
        steps = np.array(self._step_of[: self._n], dtype=np.int64)
        return self._rows + int(((steps % self.decimation == 0) | (steps == self.n_steps)).sum())

    @property
    def extrema(self) -> Extrema:
        self.flush()
        return self._extrema

    @property
    def convergence(self) -> ConvergenceTally:
        self.flush()
        return self._convergence

    def _latest(self) -> np.ndarray:
        """The last sample's values (every column)."""
        if self._n:
            return self._scaled(self._raw[self._n - 1 : self._n])[0]
        return self._current

    def value(self, name: str) -> float:
        """The current (last sampled) value of a column, written or summary-only."""
        return float(self._latest()[self._index[name]])

    def values(self, names: Sequence[str]) -> list[float]:
        """The current values of several columns (their positions looked up once per list of names)."""
        key = tuple(names)
        where = self._positions.get(key)
        if where is None:
            where = self._positions[key] = np.array([self._index[n] for n in key], dtype=np.intp)
        return self._latest()[where].tolist()

    def extremum(self, name: str) -> dict[str, float]:
        j = self._index[name]
        extrema = self.extrema
        return {"max_abs": float(extrema.max_abs[j]), "rms": float(extrema.rms[j])}

    def close(self, csv: bool = True) -> None:
        """Process the last chunk; flush and close the store; with `csv`, write results.csv and
        steps.csv from it (once)."""
        if self._closed:
            return
        try:
            self.flush()
        finally:
            if self._store is not None and self._steps_store is not None:
                self._closed = True
                self._store.close()
                self._steps_store.close()
                if csv and self.folder is not None:
                    write_csv(self.folder / RESULTS_CSV, self._store.names, self._store.read())
                    write_csv(self.folder / STEPS_CSV, self._steps_store.names, self._steps_store.read())

    def _table(self) -> np.ndarray:
        """The recorded rows (time first): kept in memory, or read back from the store."""
        self.flush()
        if self._rows_kept is not None:
            return self._rows_kept.array()
        assert self._store is not None
        return self._store.read()

    @property
    def time(self) -> np.ndarray:
        return self._table()[:, 0]

    def series(self) -> dict[str, np.ndarray]:
        table = self._table()
        return {n: table[:, k + 1].copy() for k, n in enumerate(self.names)}

    def stats(self) -> dict[str, np.ndarray]:
        self.flush()
        if self._steps_kept is not None:
            table = self._steps_kept.array()
        else:
            assert self._steps_store is not None
            table = self._steps_store.read()
        return step_arrays(dict(zip(STEP_FIELDS, table.T)))

    def results(self, summary: dict[str, Any], name: str | None = None, label: str = "") -> Results:
        """The run's `Results`: the arrays kept in memory, or the files (read when first used)."""
        if self.folder:
            return Results(None, None, self.units, None, summary, self.folder, name, label)
        table = self._table()
        series = {n: table[:, k + 1].copy() for k, n in enumerate(self.names)}
        return Results(table[:, 0].copy(), series, self.units, self.stats(), summary, None, name, label)


def first_max(current: Any, values: np.ndarray) -> Any:
    """Python's running `max(current, v)` over NaN-free `values`, vectorised: the first of equal
    values wins (so -0.0 stays -0.0 before a 0.0), and `current` if no value exceeds it."""
    if not values.size:
        return current
    top = values.max()
    return float(values[np.argmax(values == top)]) if top > current else current


def first_min(current: Any, values: np.ndarray) -> Any:
    """Python's running `min(current, v)` over NaN-free `values` (see `first_max`)."""
    if not values.size:
        return current
    low = values.min()
    return float(values[np.argmax(values == low)]) if low < current else current


def step_arrays(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per-step records with their types: counts as int, `converged` as bool."""
    out = {f: np.array(v, dtype=float) for f, v in columns.items()}
    for f in ("step", "iterations", "rollbacks"):
        if f in out:
            out[f] = out[f].astype(int)
    if "converged" in out:
        out["converged"] = out["converged"].astype(bool)
    return out


class Results:
    """The outcome of one run (one case): the series, the summary, and where files went.

    `time`, `series` and `stats` given as None are read from `output_dir` when first used (a run
    with an output folder keeps nothing per step in memory).
    """

    def __init__(
        self,
        time: np.ndarray | None,
        series: dict[str, np.ndarray] | None,
        units: dict[str, str],
        stats: dict[str, np.ndarray] | None,
        summary: dict[str, Any],
        output_dir: Path | None,
        name: str | None = None,
        label: str = "",
    ):
        self._time = time
        self._series = series
        self.units = units
        self._stats = stats
        self.summary = summary
        self.output_dir = output_dir
        self.name = name
        self.label = label or (name or "")

    @property
    def time(self) -> np.ndarray:
        return self._read_series()[0]

    @property
    def series(self) -> dict[str, np.ndarray]:
        return self._read_series()[1]

    @property
    def stats(self) -> dict[str, np.ndarray]:
        if self._stats is None:
            names, table = read_run_table(self._folder(), "steps")
            self._stats = step_arrays({n: table[:, k] for k, n in enumerate(names)})
        return self._stats

    def _folder(self) -> Path:
        if self.output_dir is None:
            raise ValueError("these results were kept in memory only: nothing to read from disk")
        return Path(self.output_dir)

    def _read_series(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(time, series), read from the run's folder the first time."""
        if self._time is None or self._series is None:
            names, table = read_run_table(self._folder(), "results")
            self._time = table[:, names.index("time")]
            self._series = {n: table[:, k] for k, n in enumerate(names) if n != "time"}
        return self._time, self._series

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.series[name]
        except KeyError:
            raise KeyError(f"no result column {name!r}; columns: {', '.join(self.series)}") from None

    def __contains__(self, name: object) -> bool:
        return name == "time" or name in self.series

    def keys(self) -> list[str]:
        return ["time", *self.series]

    @property
    def completed(self) -> bool:
        return self.summary.get("status") == "completed"

    @classmethod
    def load(cls, folder: str | Path) -> Results:
        """Read back a run's folder (the binary store, else results.csv and steps.csv; units, summary)."""
        folder = Path(folder)
        names, data = read_run_table(folder, "results")
        units = json.loads((folder / UNITS_JSON).read_text()) if (folder / UNITS_JSON).exists() else {}
        step_names, steps = read_run_table(folder, "steps")
        stats = {n: steps[:, k] for k, n in enumerate(step_names)}
        summary = json.loads((folder / SUMMARY_JSON).read_text()) if (folder / SUMMARY_JSON).exists() else {}
        series = {n: data[:, k] for k, n in enumerate(names) if n != "time"}
        return cls(
            data[:, names.index("time")],
            series,
            units,
            stats,
            summary,
            folder,
            summary.get("case"),
            summary.get("label", ""),
        )

    def to_pandas(self, steps: bool = False):
        """The series as a DataFrame indexed by time (s); `steps=True`: the per-step convergence table.

        `df.attrs["units"]` maps each column to its unit; `attrs` also hold the case name and label.
        """
        import pandas as pd

        if steps:
            frame = pd.DataFrame({k: np.asarray(v) for k, v in self.stats.items()})
            units = {"time": "s", "residual": "", "compatibility": "m"}
        else:
            frame = pd.DataFrame(self.series, index=pd.Index(self.time, name="time"))
            units = {"time": "s", **{k: self.units.get(k, "") for k in self.series}}
        frame.attrs.update(units=units, case=self.name, label=self.label, title=self.summary.get("title", ""))
        return frame

    def to_xarray(self):
        """The series as an `xarray.Dataset` on the time coordinate, each variable with its `units`."""
        import xarray as xr

        data = {k: ("time", v, {"units": self.units.get(k, "")}) for k, v in self.series.items()}
        return xr.Dataset(
            data,
            coords={"time": ("time", self.time, {"units": "s"})},
            attrs={"case": self.name or "", "label": self.label, "title": self.summary.get("title", "")},
        )

    def __repr__(self) -> str:
        where = f", {self.output_dir}" if self.output_dir else ""
        return f"Results({self.label!r}, {len(self.time)} rows, {len(self.series)} columns{where})"


class Comparison(dict):
    """Results of a scenario with several `[[case]]`s, by case name (in the order of the file)."""

    def __init__(self, results: Sequence[Results], output_dir: Path | None):
        super().__init__((r.name, r) for r in results)
        self.output_dir = output_dir

    @property
    def summary(self) -> dict[str, Any]:
        return {name: r.summary for name, r in self.items()}


def load_results(folder: str | Path) -> Results | Comparison:
    """A run's folder: its `Results`, or for a scenario with several cases a `Comparison` of them."""
    folder = Path(folder)
    summary_path = folder / SUMMARY_JSON
    has_results = (folder / RESULTS_CSV).exists() or read_store(folder, "results") is not None
    if not has_results and summary_path.exists():
        summary = json.loads(summary_path.read_text())
        if isinstance(summary.get("cases"), dict):
            return Comparison([Results.load(folder / name) for name in summary["cases"]], folder)
    if not has_results:
        from cosim.errors import CosimError

        raise CosimError(f"{folder}: no {RESULTS_CSV} and no multi-case {SUMMARY_JSON}: not a run's folder")
    return Results.load(folder)


def read_run_table(folder: Path, table: str) -> tuple[list[str], np.ndarray]:
    """`results` or `steps` of a run's folder: from the binary store, else from its CSV file."""
    stored = read_store(folder, table)
    if stored is not None:
        return stored
    return _read_named_table(folder / (RESULTS_CSV if table == "results" else STEPS_CSV))


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """A numeric CSV with a header: pandas' C parser if pandas is there, else numpy (both exact)."""
    try:
        import pandas as pd
    except ImportError:
        return _read_named_table(path)
    frame = pd.read_csv(path, dtype=float)
    return list(frame.columns), frame.to_numpy(dtype=float).reshape(-1, len(frame.columns))


def scenario_toml(scenario: Any, title: str = "") -> str:
    """A validated case as a scenario file that reruns as is (its own keys; defaults stay defaults)."""
    import tomli_w

    doc = scenario.model_dump(mode="json", by_alias=True, exclude_none=True, exclude_unset=True)
    if title and not doc.get("title"):
        doc = {"title": title, **doc}
    output = doc.get("output")
    if isinstance(output, dict):
        output.pop("folder", None)  # a rerun writes where it is told, not over these results
    return tomli_w.dumps(doc)


def _read_named_table(path: Path) -> tuple[list[str], np.ndarray]:
    """A CSV written by `CsvStream`: (column names, array of shape (rows, columns))."""
    with open(path, encoding="utf-8", newline="") as f:
        names = next(csv.reader(f))
    return names, _read_table(path, len(names))


def _read_table(path: Path, width: int) -> np.ndarray:
    """The numeric rows of a `CsvStream` file (header skipped), parsed by numpy in one go."""
    with open(path, encoding="utf-8") as f:
        f.readline()
        start = f.tell()
        if not f.read(1):
            return np.empty((0, width))
        f.seek(start)
        return np.loadtxt(f, delimiter=",", ndmin=2, dtype=float).reshape(-1, width)  # read in chunks


def json_safe(value: Any) -> Any:
    """Plain JSON: numpy scalars to Python, NaN/inf to null (JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: Path, data: Any) -> None:
    Path(path).write_text(json.dumps(json_safe(data), indent=2) + "\n", encoding="utf-8")


def summary_header(doc: Any, case: Any, scenario: Any, status: str = "running", steps_done: int = 0) -> dict:
    """The head of every run's summary.json: where it came from, its status and its time window."""
    sim = scenario.simulation
    return {
        "schema_version": 1,
        "scenario": doc.source,
        "title": doc.title,
        "case": case.name,
        "label": case.label,
        "status": status,
        "error": None,
        "warnings": [],
        "time": {
            "start": sim.start_time,
            "stop": scenario.stop_time,
            "dt": sim.dt,
            "steps_planned": scenario.n_steps,
            "steps_done": steps_done,
        },
    }


def close_summary(summary: dict, recorder: Any, plan: Any) -> None:
    """Steps done and the recorded response (mid-span, bodies, sensors, reactions) into the summary."""
    from cosim import bridge_response

    recorder.close()
    summary["time"]["steps_done"] = recorder.steps
    summary.update(response_summary(recorder, plan.summary_channels()))
    summary["bridge"].update(bridge_response.response_summary(recorder, plan))


def response_summary(recorder: Recorder, channels: Mapping[str, Any]) -> dict[str, Any]:
    """Max |.| and r.m.s. per span and per vehicle (the quantities of the paper's Tables 1–4)."""
    spans = [
        {"span": s, **{q: recorder.extremum(col) for q, col in span.items()}}
        for s, span in enumerate(channels["spans"])
    ]
    vehicles = {
        name: {q: recorder.extremum(col) for q, col in quantities.items()}
        for name, quantities in channels["vehicles"].items()
    }
    return {"bridge": {"spans": spans}, "vehicles": vehicles}


def convergence_summary(stats: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Iterations and residuals over the accepted steps."""
    iterations = stats["iterations"]
    if iterations.size == 0:
        return {"steps": 0}
    compat = stats["compatibility"]
    finite = compat[np.isfinite(compat)]
    return {
        "steps": int(iterations.size),
        "mean_iterations": float(iterations.mean()),
        "max_iterations": int(iterations.max()),
        "max_residual": float(np.nanmax(stats["residual"])) if np.isfinite(stats["residual"]).any() else None,
        "final_residual": float(stats["residual"][-1]),
        "max_compatibility": float(finite.max()) if finite.size else None,
        "unconverged_steps": int((~stats["converged"].astype(bool)).sum()),
        "rollbacks": int(stats["rollbacks"].sum()),
    }
