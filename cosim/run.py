"""`cosim.run`: load a scenario, run each case through the master, record, summarise, plot.

Only the standard library is imported at module level: `cosim/__init__.py` imports `run` from
here eagerly (so the name `cosim.run` is always the function, never this module) and `import
cosim` must stay fast.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import add_note

if TYPE_CHECKING:
    from cosim.results import Comparison, Results
    from cosim.scenario.loader import ScenarioCase, ScenarioDocument


DEFAULT_RESULTS = Path("results")


def run(
    scenario: str | Path | dict,
    output_dir: str | Path | None = None,
    progress: bool = False,
    case: str | None = None,
    plots: bool | None = None,
    overrides: list[str] | None = None,
    error_estimate: bool | None = None,
) -> Results | Comparison:
    """Run a scenario file (or dict) and return its results.

    Without `[[case]]`s (or with `case=` naming one) this returns a `Results`; with several cases
    a `Comparison` (a dict of `Results` by case name). Files go to `output_dir`, else the
    scenario's `[output] folder`, else `results/<file stem>` in the current folder; a dict
    scenario without either is kept in memory only. `plots` overrides `[output] plots`,
    `error_estimate` overrides `[output] error_estimate` (cosim/error_estimate.py).
    `scenario` may also be an SSP system (`.ssp`, `.ssd`: `cosim.ssp`); `overrides` are
    `KEY=VALUE` assignments applied before validation (`cosim run --set`).
    SIGINT/SIGTERM stop the run between steps (`cosim.errors.RunInterrupted`).
    """
    from cosim.scenario.loader import load_scenario

    doc = load_scenario(scenario, overrides=overrides)
    return run_document(doc, scenario, output_dir, progress, case, plots, error_estimate)


def run_document(
    doc: ScenarioDocument,
    scenario: str | Path | dict,
    output_dir: str | Path | None = None,
    progress: bool = False,
    case: str | None = None,
    plots: bool | None = None,
    error_estimate: bool | None = None,
) -> Results | Comparison:
    """`run` of a document already loaded from `scenario` (the CLI has loaded it to name the
    output folder: the file is not read and validated twice)."""
    from cosim.interruption import stop_on_signals
    from cosim.results import SUMMARY_JSON, Comparison, write_json

    folder = output_folder(doc, scenario, output_dir)
    cases = [doc.case(case)] if case else list(doc.cases)
    if folder is not None:
        check_output_folder(folder, _output_key(doc, output_dir))
    with stop_on_signals() as stop:
        results = []
        try:
            with _progress(progress) as bar:
                for c in cases:
                    sub = folder / str(c.name) if (folder is not None and doc.has_cases) else folder
                    results.append(run_case(doc, c, sub, bar))
                    if c.scenario.output.error_estimate if error_estimate is None else error_estimate:
                        _estimate_errors(doc, c, results[-1], sub)
        except BaseException as exc:
            if results and folder is not None:
                names = ", ".join(str(r.name) for r in results)
                add_note(exc, f"results of the completed case(s) {names} are in {folder}")
            raise
        stop.raise_if_requested(" after the last step")
        want_plots = cases[0].scenario.output.plots if plots is None else plots
        if want_plots and folder is not None:
            from cosim.plots import write_plots

            write_plots(results, folder, doc.title)
            from cosim.bridge_response import plot_envelopes

            plot_envelopes(results, folder, doc.title)
        if len(results) == 1 and (case or not doc.has_cases):
            return results[0]
        comparison = Comparison(results, folder)
        if folder is not None:
            write_json(
                folder / SUMMARY_JSON,
                {"scenario": doc.source, "title": doc.title, "cases": comparison.summary},
            )
        return comparison


def output_folder(doc: ScenarioDocument, scenario: Any, output_dir: str | Path | None) -> Path | None:
    if output_dir is not None:
        return Path(output_dir)
    configured = doc.cases[0].scenario.output.folder
    if configured:
        return Path(configured)
    if isinstance(scenario, dict):
        return None
    return DEFAULT_RESULTS / Path(scenario).stem


def _output_key(doc: ScenarioDocument, output_dir: str | Path | None) -> str:
    """Where the output folder came from, for error messages."""
    if output_dir is not None:
        return "output folder (-o/--output, output_dir)"
    if doc.cases[0].scenario.output.folder:
        return f"{doc.source}: output.folder"
    return "output folder (the default results/<scenario name>)"


def check_output_folder(folder: Path, key: str) -> None:
    """Refuse an output folder that is not, and cannot be made, a writable directory.

    The nearest existing folder on the path must be a directory in which a file can be created
    (tried with a temporary file, removed at once: permission bits do not tell for root or /proc).
    """
    import os
    import tempfile

    from cosim.errors import ScenarioError

    folder = Path(folder)
    probe = folder.absolute()
    while not probe.exists() and probe.parent != probe:
        if probe.is_symlink():
            raise ScenarioError(f"{key}: {folder}: {probe} is a broken symbolic link")
        probe = probe.parent
    if not probe.is_dir():
        what = (
            "is not a directory"
            if probe == folder.absolute()
            else f"cannot be created: {probe} is not a directory"
        )
        raise ScenarioError(f"{key}: {folder} {what}")
    try:
        fd, name = tempfile.mkstemp(dir=probe, prefix=".cosim-write-test-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        where = "" if probe == folder.absolute() else f" ({probe} does not let folders be created)"
        raise ScenarioError(f"{key}: {folder} is not writable{where}: {exc.strerror or exc}") from None


def run_case(doc: ScenarioDocument, case: ScenarioCase, folder: Path | None, bar: Any = None) -> Results:
    """Run one case; on failure the streamed files and a `failed` summary stay, and the error is raised.

    The summary is written with status `running` before the first step (a killed run stays
    recognisable), and `completed`, `failed` or `interrupted` at the end.
    """
    from cosim import garbage_collection as collection
    from cosim.contact_summary import ContactMonitor
    from cosim.errors import RunInterrupted, ScenarioError
    from cosim.interruption import stop_on_signals
    from cosim.master import CouplingOptions, Master
    from cosim.results import (
        RESOLVED_JSON,
        RESOLVED_TOML,
        SUMMARY_JSON,
        Recorder,
        close_summary,
        scenario_toml,
        summary_header,
        write_json,
    )
    from cosim.scenario.system import plan_system

    plan = plan_system(case, doc.source)
    from cosim.contact_probe import check_rigid_contacts

    check_rigid_contacts(plan)
    contact = ContactMonitor(plan)
    s = plan.scenario
    check_memory(plan, folder)
    summary: dict[str, Any] = summary_header(doc, case, s)
    if folder is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            write_json(folder / RESOLVED_JSON, plan.resolved())
            (folder / RESOLVED_TOML).write_text(scenario_toml(s, doc.title), encoding="utf-8")
            write_json(folder / SUMMARY_JSON, summary)
        except OSError as exc:
            raise ScenarioError(f"output folder {folder}: cannot write: {exc.strerror or exc}") from None
    stop = stop_on_signals()  # SIGINT/SIGTERM set a flag, checked between steps
    instances: list = []
    master = None
    recorder = None
    task = bar.add_task(case.label or doc.title or "run", total=s.n_steps) if bar is not None else None
    every = max(1, s.n_steps // 200)
    start = time.perf_counter()
    try:
        instances = plan.instantiate()
        master = Master(
            instances=instances,
            connections=plan.connections,
            signals=plan.signals,
            options=CouplingOptions(**plan.coupling_options()),
        )
        recorder = Recorder(
            plan.columns, {i.name: i for i in instances}, s.n_steps, s.output.decimation, folder
        )
        contact.follow(recorder)  # fed the recorder's samples a chunk at a time
        stop.raise_if_requested(" before the first step")
        master.initialize(start_time=s.simulation.start_time, step_size=s.simulation.dt)
        _check_startup(plan, instances, summary)
        recorder.sample(0, s.simulation.start_time)
        collection.stepping()  # `cosim run`: the start-up heap frozen, the collector on again
        for k in range(1, s.n_steps + 1):
            stop.raise_if_requested(f" at t = {master.time:.6g} s, after {k - 1} step(s)")
            stats = master.step()
            recorder.log_step(stats)
            recorder.sample(k, master.time)
            if task is not None and (k % every == 0 or k == s.n_steps):
                bar.update(task, completed=k)
        summary["status"] = "completed"
    except BaseException as exc:
        interrupted = isinstance(exc, (RunInterrupted, KeyboardInterrupt))
        summary["status"] = "interrupted" if interrupted else "failed"
        summary["error"] = f"{type(exc).__name__}: {exc}"
        if folder is not None and recorder is not None and recorder.steps > 0:
            add_note(
                exc,
                f"partial results (every step computed so far) are in {folder} "
                f"({recorder.steps} of {s.n_steps} steps)",
            )
        _explain_convergence_failure(exc, plan)
        raise
    finally:
        summary["wall_time_s"] = time.perf_counter() - start
        if recorder is not None:
            close_summary(summary, recorder, plan)
            envelope = _guarded_envelope(plan, instances)
            if envelope is not None:
                summary["bridge"]["envelope"] = envelope
            summary["convergence"] = recorder.convergence.summary()
            _report_coupling(plan, recorder.stats(), summary)  # per-step records, read back once
            summary["contact"] = contact.summary()
        if master is not None:
            summary["master"] = _master_summary(master)
            _terminate(master.terminate)
        for inst in instances:
            _terminate(inst.terminate)
        try:
            if folder is not None:
                write_json(folder / SUMMARY_JSON, summary)
        finally:
            stop.restore()
    results = recorder.results(summary, case.name, case.label)
    if s.design is not None:
        _design_checks(s, results, folder)
    return results


def check_memory(plan: Any, folder: Path | None) -> None:
    """Refuse a case whose in-memory results (no output folder) would not fit in the memory available."""
    from cosim.errors import ScenarioError

    if folder is not None:
        return  # rows and step records stream to disk; memory does not grow with the steps
    s = plan.scenario
    rows = s.n_steps // s.output.decimation + 2
    columns = 1 + sum(1 for c in plan.columns if c.write)
    need = 8 * (rows * columns + (s.n_steps + 1) * 7)  # decimated rows + per-step records
    available = _available_memory()
    if available is not None and need > available // 2:
        raise ScenarioError(
            f"{plan.where} keeping {rows} rows x {columns} columns and {s.n_steps} step "
            f"records in memory needs {need / 2**30:.3g} GiB, more than half the "
            f"{available / 2**30:.3g} GiB available; give an output folder (results "
            f"then stream to disk) or raise output.decimation"
        )


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return None


def _guarded_envelope(plan: Any, instances: list) -> Any:
    from cosim import bridge_response

    try:
        return bridge_response.read_envelope(plan, next(i for i in instances if i.name == "bridge"))
    except Exception as exc:  # a summary must not hide the run's own error
        return {"error": f"envelope unavailable: {exc}"}


def _estimate_errors(doc: Any, case: Any, result: Any, folder: Path | None) -> None:
    """Error estimate and observed order of every summary quantity, into the summary (and its file)."""
    from cosim.error_estimate import estimate_errors
    from cosim.results import SUMMARY_JSON, write_json

    result.summary["error_estimate"] = estimate_errors(
        result.summary, case, lambda refined: run_case(doc, refined, None).summary
    )
    if folder is not None:
        write_json(folder / SUMMARY_JSON, result.summary)


def _check_startup(plan: Any, instances: list, summary: dict) -> None:
    """Start-up imbalance of every contact into the summary, warnings above the limit (startup.py)."""
    from cosim.errors import CosimError
    from cosim.startup import startup_imbalance

    try:
        summary["startup"], warnings = startup_imbalance(
            plan, {i.name: i for i in instances}, plan.scenario.simulation.start_time
        )
    except CosimError as exc:  # the flat-ground probe of a third-party FMU failed: say so, run on
        summary["startup"] = {"error": str(exc)}
        warnings = [f"start-up imbalance not checked: {exc}"]
    summary["warnings"] += warnings


def _report_coupling(plan: Any, stats: dict, summary: dict) -> None:
    """Steps over tolerance, max and r.m.s. of compatibility and residual, a warning line."""
    from cosim.coupling_report import coupling_accuracy, coupling_warning

    c = plan.scenario.coupling
    accuracy = coupling_accuracy(stats, c.compatibility_tol)
    summary["convergence"].update(accuracy)
    warning = coupling_warning(accuracy, len(stats["converged"]), c.iterative)
    if warning:
        summary["warnings"].append(warning)


def _explain_convergence_failure(exc: BaseException, plan: Any) -> None:
    """A step whose fixed point converged but whose Eq. 21 compatibility did not: an elastic contact."""
    from cosim.errors import ConvergenceError

    if isinstance(exc, ConvergenceError) and plan.compatibility and exc.residual <= 1.0:
        pairs = ", ".join(sorted({f"{a}.{va}" for a, va, _, _ in plan.compatibility}))
        add_note(
            exc,
            f"the fixed point converged (residual <= 1) but compatibility did not: the mapped wheel "
            f"displacement ({pairs}) is not the road displacement, i.e. the contact is elastic (a tyre); "
            f"unmap it (wheel_displacement = false): Eq. 21 holds for rigid contact only",
        )


def _design_checks(scenario: Any, results: Results, folder: Path | None) -> None:
    """Add the `design_checks` section (cosim/design) to the summary; a failing check never fails the run."""
    from cosim.design.evaluate import design_checks
    from cosim.results import SUMMARY_JSON, write_json

    try:
        results.summary["design_checks"] = design_checks(scenario, results)
    except Exception as exc:  # the run's results stand; the section says why the checks are missing
        results.summary["design_checks"] = {"error": f"{type(exc).__name__}: {exc}", "checks": []}
    if folder is not None:
        write_json(folder / SUMMARY_JSON, results.summary)


def _master_summary(master: Any) -> Any:
    try:
        return master.summary()
    except Exception as exc:  # a summary must not hide the run's own error
        return {"error": f"summary unavailable: {exc}"}


def _terminate(function: Callable[[], None]) -> None:
    try:
        function()
    except Exception:
        pass  # an instance that already failed may refuse to terminate; the run's error matters


def _progress(show: bool):
    if not show:
        return nullcontext(None)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} steps"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        transient=False,
    )
