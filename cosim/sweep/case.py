"""One sweep case on a worker: run the co-simulation, reduce it to a record, never raise.

This is the function Dask ships to workers, so it takes and returns plain data. A worker gets the
FMUs it needs in the task (`FmuBundle`) and installs them in its own cache if they are missing,
so a cluster whose workers cannot build (no pythonfmu build tools, another file system) works too.
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from cosim.file_modes import publish

STATUS_OK = "ok"
STATUS_FAILED = "failed"
STATUS_UNCONVERGED = "unconverged"


@dataclass(frozen=True)
class FmuBundle:
    """Our built FMUs as bytes, keyed by kind, with the source hash their cache folder is named by."""

    files: dict[str, tuple[str, str, bytes]] = field(default_factory=dict)  # kind -> (hash, file name, bytes)

    @classmethod
    def build(cls, kinds=("bridge", "vehicle")) -> FmuBundle:
        """Build (or find cached) our FMUs on this machine and read them."""
        from cosim.build import SOURCES, build_fmu, source_hash

        files = {}
        for kind in kinds:
            path = build_fmu(kind)
            files[kind] = (source_hash(SOURCES[kind]), path.name, path.read_bytes())
        return cls(files)

    def install(self) -> None:
        """Put every FMU where this machine's `cosim.build.build_fmu` looks for it, unless it is there.

        Only when this machine's sources hash the same (else the worker runs other code and builds
        its own). Each file is written under a unique temporary name and renamed into place, so
        workers installing at the same time never see a partial file.
        """
        from cosim.build import SOURCES, cache_dir, source_hash

        for kind, (digest, name, data) in self.files.items():
            if source_hash(SOURCES[kind]) != digest:
                continue
            folder = cache_dir() / "fmus" / f"{kind}-{digest}"
            target = folder / name
            if target.exists():
                continue
            folder.mkdir(parents=True, exist_ok=True)
            fd, partial = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".part")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            publish(partial, target)


@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs to run one case."""

    id: str
    parameters: dict[str, Any]
    document: dict[str, Any]
    base_dir: str  # folder the base scenario's relative paths are taken from
    outputs: tuple[str, ...]  # result columns reduced to max |.| and r.m.s.
    daf_span: int = 0
    series_dir: str | None = None  # keep the case's own result files here (None: memory only)
    one_way: bool = True  # moving forces only: one bridge evaluation per step (cosim.one_way)
    fmi_runtime: str | None = None  # "auto" / "binary" as the sweep was started with (None: the worker's)


def prime_worker(bundle: FmuBundle | None = None) -> bool:
    """Install the FMUs and load each of our FMUs once in this worker's main thread.

    `Client.run` calls this on every worker's event-loop (main) thread before any case. pythonfmu
    remembers the thread of a library's first instantiation and its exit-time finaliser uses it:
    when that was a Dask task thread, long gone at exit, glibc aborts the worker process with a
    corrupted heap (measured: 5 of 5 exits; 0 of 5 after priming in the main thread). Returns
    whether it ran in the main thread.
    """
    from cosim.build import build_fmu
    from cosim.fmu import FmuInstance

    if bundle is not None:
        bundle.install()
    for kind in bundle.files if bundle is not None else ("bridge", "vehicle", "multibody_vehicle"):
        # through the binary whatever the runtime: it is the export library that needs priming
        FmuInstance.load(build_fmu(kind), f"prime-{kind}-{os.getpid()}", runtime="binary").terminate()
    return threading.current_thread() is threading.main_thread()


_PRIMED: list[bool] = []  # what prime_worker returned in this process (empty: not primed)


class PrimingPlugin(WorkerPlugin):
    """Primes every worker of a cluster, also those that join (or restart) after the sweep began.

    `setup` is what a worker calls, on its event-loop (main) thread, when the plugin is registered
    or when the worker starts.
    """

    name = "cosim-prime"

    def __init__(self, bundle: FmuBundle | None):
        self.bundle = bundle

    def setup(self, worker: Any = None) -> None:
        _PRIMED.append(prime_worker(self.bundle))

    def teardown(self, worker: Any = None) -> None:
        pass


def primed_in_main_thread() -> bool:
    """Whether this worker was primed, and in its main thread (`Client.run` asks every worker)."""
    return bool(_PRIMED) and all(_PRIMED)


def execute_case(task: CaseTask, bundle: FmuBundle | None = None) -> dict[str, Any]:
    """Run one case and return its record; any error becomes a `failed`/`unconverged` record."""
    from cosim.errors import ConvergenceError

    started, cpu = time.perf_counter(), time.process_time()
    record: dict[str, Any] = {
        "started_at": time.time(),
        "id": task.id,
        "parameters": task.parameters,
        "status": STATUS_FAILED,
        "completed": False,
        "error": None,
        "metrics": {},
        "daf": {},
        "convergence": {},
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "fmus": {kind: digest for kind, (digest, _, _) in bundle.files.items()} if bundle else {},
    }
    try:
        from cosim.fmu import RUNTIME_VARIABLE, fmi_runtime

        if task.fmi_runtime is not None:
            os.environ[RUNTIME_VARIABLE] = task.fmi_runtime
        record["fmi_runtime"] = fmi_runtime()
        if bundle is not None:
            bundle.install()
        results, scenario = _run(task)
        record["metrics"] = reduce_outputs(results, task.outputs)
        record["units"] = {name: results.units.get(name, "") for name in task.outputs}
        record["convergence"] = dict(results.summary.get("convergence", {}))
        record["daf"] = amplification(results, scenario, task.daf_span)
        record["design"] = design_record(results.summary.get("design_checks"))
        record["coupling_path"] = results.summary.get("coupling_path", "master")
        unconverged = record["convergence"].get("unconverged_steps") or 0
        if unconverged:
            record["status"] = STATUS_UNCONVERGED
            record["error"] = (
                f'{unconverged} step(s) accepted without convergence (on_nonconvergence = "warn")'
            )
        else:
            record["status"] = STATUS_OK
        record["completed"] = True
    except ConvergenceError as exc:
        record["status"] = STATUS_UNCONVERGED
        record["error"] = f"ConvergenceError: {exc}"
    except Exception as exc:  # a failed case is recorded, the sweep goes on
        record["error"] = f"{type(exc).__name__}: {exc}"
        if not _is_user_error(exc):
            record["traceback"] = traceback.format_exc(limit=8)
    record["wall_time_s"] = time.perf_counter() - started
    record["cpu_time_s"] = time.process_time() - cpu  # this process's CPU: the case's cost on a busy machine
    record["finished_at"] = time.time()
    return record


def _run(task: CaseTask):
    """The same path as `cosim.run` for one scenario, with the base scenario's folder for paths.

    A crossing of moving forces only takes the one-way path (`cosim.one_way`: one bridge
    evaluation per step, the same results), unless the task asks for the master.
    """
    from cosim import one_way
    from cosim.run import run_case
    from cosim.scenario.loader import load_scenario
    from cosim.scenario.system import plan_system

    doc = load_scenario(task.document, base_dir=task.base_dir)
    case = doc.cases[0]
    folder = Path(task.series_dir) if task.series_dir else None
    if task.one_way:
        plan = plan_system(case, doc.source)
        if one_way.applies(plan):
            return one_way.run_case(doc, case, folder, plan), case.scenario
    return run_case(doc, case, folder), case.scenario


def reduce_outputs(results, names) -> dict[str, dict[str, float]]:
    """max |x| and r.m.s. of each chosen output.

    The summary's quantities (mid-span, body) are taken from the run's summary, which covers every
    step whatever the decimation; other columns from the recorded rows.
    """
    known = _summary_extrema(results.summary)
    out = {}
    for name in names:
        if name in known:
            out[name] = known[name]
            continue
        if name not in results:
            raise KeyError(f"output {name!r} is not a result column; columns: {', '.join(results.series)}")
        x = results[name]
        out[name] = {"max": float(abs(x).max()), "rms": float(math.sqrt((x * x).mean()))}
    return out


def _summary_extrema(summary: dict) -> dict[str, dict[str, float]]:
    """The run summary's max/r.m.s. figures by result-column name."""
    out = {}
    for span in summary.get("bridge", {}).get("spans", []):
        for q, v in span.items():
            if isinstance(v, dict):
                out[f"bridge.{q}[{span['span']}]"] = {"max": v["max_abs"], "rms": v["rms"]}
    for vehicle, quantities in summary.get("vehicles", {}).items():
        for q, v in quantities.items():
            out[f"{vehicle}.{q}"] = {"max": v["max_abs"], "rms": v["rms"]}
    return out


def amplification(results, scenario, span: int) -> dict[str, Any]:
    """DAF = max |dynamic mid-span deflection| / max |static mid-span deflection| of one span."""
    from cosim.sweep.statics import static_reference

    dynamic = _summary_extrema(results.summary).get(f"bridge.midspan_displacement[{span}]", {}).get("max")
    out: dict[str, Any] = {"span": span, "dynamic_max_deflection": dynamic}
    try:
        ref = static_reference(scenario, span)
    except ValueError as exc:
        out.update(static_max_deflection=None, daf=None, note=str(exc))
        return out
    out.update(
        static_max_deflection=ref.max_deflection,
        daf=dynamic / ref.max_deflection if dynamic is not None and ref.max_deflection > 0 else None,
        first_frequency=ref.first_frequency,
        axle_spacing=ref.axle_spacing,
        span_length=float(scenario.bridge.parameters.span_length[span]),
    )
    return out


def design_record(section: dict | None) -> dict[str, dict[str, Any]]:
    """The run's design checks by name: value, limit, utilisation, passed (empty without [design])."""
    if not section:
        return {}
    return {
        c["name"]: {k: c.get(k) for k in ("value", "limit", "utilisation", "passed", "unit")}
        for c in section.get("checks", [])
    }


def _is_user_error(exc: Exception) -> bool:
    from cosim.errors import CosimError

    return isinstance(exc, CosimError)
