"""`cosim sweep SWEEP.toml`: run a parameter study on Dask (registered on the `cosim` group)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from cosim.cli_options import fmi_runtime_option, no_progress_option, output_option

EXIT_INCOMPLETE = 1  # some cases failed or did not converge (they are recorded; rerun to retry)
SHOWN_ROWS = 40


@click.command()
@click.argument("sweep_file", metavar="SWEEP", type=click.Path(dir_okay=False, path_type=Path))
@output_option("Output folder (default: the sweep's output_folder, else results/<sweep name>).")
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Address of a running Dask scheduler (default: a local cluster on this machine).",
)
@click.option(
    "-n",
    "--workers",
    "n_workers",
    type=click.IntRange(min=1),
    help="Worker processes of the local cluster (default: the number of CPUs).",
)
@click.option("--list", "list_only", is_flag=True, help="List the cases (id and parameters) and exit.")
@no_progress_option
@fmi_runtime_option
@click.option("--no-plots", is_flag=True, help="Do not write the DAF / acceleration plot.")
@click.option(
    "--only",
    "only",
    multiple=True,
    metavar="ID",
    help="Run only the cases with these ids (repeatable, or comma-separated; shell patterns allowed).",
)
@click.option("--limit", type=click.IntRange(min=1), help="Run only the first N cases (after --only).")
def sweep(
    sweep_file: Path,
    output_dir: Path | None,
    scheduler: str | None,
    n_workers: int | None,
    list_only: bool,
    no_progress: bool,
    no_plots: bool,
    only: tuple[str, ...] = (),
    limit: int | None = None,
) -> None:
    """Run every case of SWEEP (a TOML file) not already stored, then write the table and plots.

    Each finished case is stored in <output>/cases/<id>.json at once; a rerun computes only the
    missing, failed and unconverged cases.
    """
    from cosim.sweep.runner import run_sweep
    from cosim.sweep.spec import load_sweep
    from cosim.sweep.store import TABLE_CSV, TABLE_PARQUET

    plan = select_cases(load_sweep(sweep_file), only, limit)
    if list_only:
        _print_cases(plan)
        return
    outcome = run_sweep(
        plan,
        output_dir,
        scheduler=scheduler,
        n_workers=n_workers,
        progress=not no_progress,
        plots=False if no_plots else None,
    )
    _print_table(outcome, plan)
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts().items()))
    click.echo(
        f"{len(plan.cases)} cases: {counts}; run now: {len(outcome.executed)}, "
        f"found stored: {len(outcome.reused)}"
    )
    if outcome.stale:
        click.echo(
            f"warning: {len(outcome.stale)} stored case(s) were computed with FMUs built from other "
            f"sources (the code changed since); delete {outcome.folder / 'cases'} to recompute them",
            err=True,
        )
    click.echo(f"table: {outcome.folder / TABLE_PARQUET} and {TABLE_CSV}")
    for path in outcome.plots:
        click.echo(f"plot: {path}")
    incomplete = [r for r in outcome.records if not r.get("completed")]
    if incomplete:
        click.echo(
            f"{len(incomplete)} case(s) did not complete (see the error column); rerun to retry them",
            err=True,
        )
        sys.exit(EXIT_INCOMPLETE)


def select_cases(plan, only=(), limit: int | None = None):
    """The plan restricted to the cases whose id matches one of `only`, then to the first `limit`."""
    import dataclasses
    import fnmatch

    from cosim.errors import ScenarioError

    cases = list(plan.cases)
    patterns = [p.strip() for item in only for p in item.split(",") if p.strip()]
    if patterns:
        for pattern in patterns:
            if not any(fnmatch.fnmatchcase(c.id, pattern) for c in cases):
                raise ScenarioError(
                    f"{plan.source}: --only {pattern}: no case has this id; ids: "
                    f"{', '.join(c.id for c in cases[:12])}{' …' if len(cases) > 12 else ''}"
                )
        cases = [c for c in cases if any(fnmatch.fnmatchcase(c.id, p) for p in patterns)]
    if limit is not None:
        cases = cases[:limit]
    if len(cases) == len(plan.cases):
        return plan
    return dataclasses.replace(plan, cases=tuple(cases))


def _print_cases(plan) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{plan.title}: {len(plan.cases)} cases")
    table.add_column("id")
    for key in plan.parameter_keys:
        table.add_column(key, justify="right")
    for case in plan.cases:
        table.add_row(case.id, *(str(case.parameters.get(k)) for k in plan.parameter_keys))
    Console().print(table)


def _print_table(outcome, plan) -> None:
    from rich.console import Console
    from rich.table import Table

    frame = outcome.table
    if len(frame) > SHOWN_ROWS:
        return
    table = Table(title=plan.title)
    columns = [*plan.parameter_keys, "daf", "mean_iterations", "status"]
    for column in columns:
        table.add_column(
            column.replace("mean_iterations", "mean it."), justify="left" if column == "status" else "right"
        )
    for _, row in frame.iterrows():
        table.add_row(*(_cell(row.get(c)) for c in columns))
    Console().print(table)


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
