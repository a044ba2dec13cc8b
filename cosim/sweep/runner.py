"""Run a sweep's cases on Dask: a local cluster of processes by default, or any existing scheduler.

Processes, not threads: pythonfmu FMUs run inside the interpreter that loads them and hold its
GIL, so threads of one worker would take turns. Each finished case is stored as soon as it
arrives; cases already stored (completed runs) are not run again.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import ScenarioError
from cosim.sweep.case import CaseTask, FmuBundle, PrimingPlugin, execute_case, primed_in_main_thread
from cosim.sweep.spec import SweepPlan
from cosim.sweep.store import CaseStore, reusable, table_rows, table_units, write_table

log = logging.getLogger("cosim.sweep")

CASE_KEY = "cosim-case-"  # Dask key of a case: CASE_KEY + case id + "-" + run token
RETRIES = 2  # a case whose task raised (not a failed case: those are records) is resubmitted this often

DEFAULT_OUTPUTS = (
    "midspan_displacement",
    "midspan_acceleration",
)  # per span, plus the summary's body quantities


@dataclass
class SweepOutcome:
    """What a sweep run did and where its results are."""

    folder: Path
    table: Any  # pandas.DataFrame, one row per case in sweep order
    records: list[dict[str, Any]]
    executed: list[str] = field(default_factory=list)  # ids of the cases run this time
    reused: list[str] = field(default_factory=list)  # ids of the cases found stored
    stale: list[str] = field(default_factory=list)  # reused, but computed from other FMU sources
    plots: list[Path] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for record in self.records:
            out[record["status"]] = out.get(record["status"], 0) + 1
        return out


def run_sweep(
    plan: SweepPlan,
    output_dir: str | Path | None = None,
    *,
    scheduler: str | None = None,
    client: Any = None,
    n_workers: int | None = None,
    progress: bool = False,
    plots: bool | None = None,
    on_record: Callable[[dict], None] | None = None,
) -> SweepOutcome:
    """Run every case of `plan` that has no completed stored record; write the table and the plots.

    Cluster: `client` (a `distributed.Client`) if given, else a new client of `scheduler` (an
    address), else a new `LocalCluster` of `n_workers` processes (default: the CPU count) that is
    closed at the end.
    """
    folder = Path(output_dir).resolve() if output_dir is not None else plan.output_folder
    store = CaseStore(folder)
    outputs = resolve_outputs(plan)
    records: dict[str, dict] = {}
    todo = []
    for case in plan.cases:
        stored = store.load(case.id)
        if stored is not None and reusable(stored, outputs):
            records[case.id] = stored
        else:
            todo.append(case)
    reused = [c.id for c in plan.cases if c.id in records]
    executed: list[str] = []
    if todo:
        from cosim.fmu import RUNTIME_VARIABLE

        bundle = FmuBundle.build(fmu_kinds(plan))
        check_outputs(plan)
        tasks = [
            CaseTask(
                case.id,
                case.parameters,
                case.document,
                str(plan.base_dir),
                outputs,
                plan.spec.daf.span,
                str(store.cases / case.id) if plan.spec.sweep.save_series else None,
                plan.spec.sweep.one_way,
                os.environ.get(RUNTIME_VARIABLE),  # set by --fmi-runtime
            )
            for case in todo
        ]
        with _cluster(client, scheduler, n_workers) as dask_client:
            for record in _dispatch(dask_client, tasks, bundle, progress):
                store.save(record)
                records[record["id"]] = record
                executed.append(record["id"])
                if on_record is not None:
                    on_record(record)
    ordered = [records[c.id] for c in plan.cases]
    table = write_table(
        table_rows(ordered, plan.parameter_keys, outputs), folder, table_units(ordered, outputs)
    )
    outcome = SweepOutcome(folder, table, ordered, executed, reused, _stale(ordered, reused))
    want_plots = plan.spec.plots.enabled if plots is None else plots
    if want_plots:
        from cosim.sweep.plots import write_sweep_plots

        outcome.plots = write_sweep_plots(table, plan, folder)
        from cosim.sweep.report import write_report  # the HTML report with envelopes and checks

        outcome.plots += write_report(table, plan, folder)
    return outcome


def fmu_kinds(plan: SweepPlan) -> tuple[str, ...]:
    """Our FMUs the cases need: bridge and vehicle always, the multibody vehicle if a case uses it."""
    from cosim.scenario.schema import BUILTIN_MULTIBODY

    multibody = any(
        isinstance(v, dict) and v.get("fmu") == BUILTIN_MULTIBODY
        for case in plan.cases
        for v in case.document.get("vehicle", [])
    )
    return ("bridge", "vehicle", "multibody_vehicle") if multibody else ("bridge", "vehicle")


def _stale(records: list[dict], reused: list[str]) -> list[str]:
    """Reused cases whose FMUs were built from sources other than today's (a code change)."""
    from cosim.build import SOURCES, source_hash

    now = {kind: source_hash(source) for kind, source in SOURCES.items()}
    ids = set(reused)
    return [
        r["id"]
        for r in records
        if r["id"] in ids and any(now.get(kind) != digest for kind, digest in r.get("fmus", {}).items())
    ]


def resolve_outputs(plan: SweepPlan) -> tuple[str, ...]:
    """The outputs reduced to max/r.m.s.: as the sweep asks, else the run summary's quantities."""
    if plan.spec.sweep.outputs is not None:
        return tuple(plan.spec.sweep.outputs)
    from cosim.scenario.loader import load_scenario
    from cosim.scenario.schema import BuiltinBridge, BuiltinModalBridge

    doc = load_scenario(plan.cases[0].document, base_dir=plan.base_dir)
    scenario = doc.cases[0].scenario
    names = []
    if isinstance(scenario.bridge, BuiltinBridge):
        spans = scenario.bridge.parameters.n_spans
    elif isinstance(scenario.bridge, BuiltinModalBridge):  # its spans come from the modes file
        from cosim.scenario.system import plan_system

        spans = plan_system(doc.cases[0], doc.source).span_count
    else:
        spans = 0
    for s in range(spans):
        names += [f"bridge.{q}[{s}]" for q in DEFAULT_OUTPUTS]
    for v in scenario.vehicles:
        names += [f"{v.name}.{q}" for q in ("body_z", "body_zddot", "body_pitch")]
    return tuple(names)


def check_outputs(plan: SweepPlan) -> None:
    """Every chosen output must be a result column of the first case (checked before dispatch)."""
    from cosim.scenario.loader import load_scenario
    from cosim.scenario.system import plan_system

    doc = load_scenario(plan.cases[0].document, base_dir=plan.base_dir)
    columns = {c.name for c in plan_system(doc.cases[0], doc.source).columns}
    missing = [name for name in resolve_outputs(plan) if name not in columns]
    if missing:
        raise ScenarioError(
            f"{plan.source}: outputs: {', '.join(map(repr, missing))} not recorded by the base "
            f"scenario; result columns: {', '.join(sorted(columns))} (add the variable to the "
            f"base scenario's output.variables)"
        )


class _cluster:
    """Context manager yielding a Dask client (and closing what it created)."""

    def __init__(self, client: Any, scheduler: str | None, n_workers: int | None):
        self.client, self.scheduler, self.n_workers = client, scheduler, n_workers
        self._own: list[Any] = []

    def __enter__(self):
        if self.client is not None:
            return self.client
        from distributed import Client

        if self.scheduler is not None:
            client = Client(self.scheduler)
        else:
            client = Client(local_cluster(self.n_workers))
            self._own.append(client.cluster)
        self._own.insert(0, client)
        return client

    def __exit__(self, *exc) -> None:
        for thing in self._own:
            thing.close()


def local_cluster(n_workers: int | None = None):
    """A LocalCluster of single-threaded worker processes (pythonfmu FMUs hold the GIL)."""
    import logging

    from distributed import LocalCluster

    return LocalCluster(
        n_workers=n_workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
    )


def _dispatch(client: Any, tasks: list[CaseTask], bundle: FmuBundle, progress: bool):
    """Submit every task; yield each record as its case finishes (a lost worker becomes a failed record)."""
    from distributed import as_completed

    client.register_plugin(PrimingPlugin(bundle), name="cosim-prime")  # also workers that join later
    primed = client.run(primed_in_main_thread)
    if not all(primed.values()):
        log.warning("some workers could not load our FMUs in their main thread: %s", primed)
    shared = client.scatter(bundle, broadcast=True)
    run = uuid.uuid4().hex[:8]  # keys name the case (dashboards, `Client.processing`) and this run
    futures = {
        client.submit(execute_case, task, shared, key=f"{CASE_KEY}{task.id}-{run}", retries=RETRIES): task
        for task in tasks
    }
    bar, job = _progress(progress, len(tasks))
    try:
        for future in as_completed(futures):
            task = futures[future]
            try:
                record = future.result()
            except Exception as exc:  # the worker died or the task could not be run at all
                record = {
                    "id": task.id,
                    "parameters": task.parameters,
                    "status": "failed",
                    "completed": False,
                    "error": f"{type(exc).__name__}: {exc}",
                    "metrics": {},
                    "daf": {},
                    "convergence": {},
                }
            if bar is not None:
                bar.update(job, advance=1, status=_status_text(record))
            yield record
    finally:  # the same shape as a run's clean-up (benchmarks/measure.py close_run), other objects
        if bar is not None:
            bar.stop()
        for future in futures:
            future.release()


def _progress(show: bool, total: int):
    if not show:
        return None, None
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("cases"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
    )
    bar.start()
    return bar, bar.add_task("sweep", total=total, status="")


def _status_text(record: dict) -> str:
    daf = (record.get("daf") or {}).get("daf")
    text = f"{record['id'][:8]} {record['status']}"
    return text + (f" DAF {daf:.3f}" if daf is not None else "")
