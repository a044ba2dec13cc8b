"""The `cosim` command: run, check, info, build. Imports are lazy so `cosim --help` stays fast.

User errors (`CosimError`) print one message and exit with status 2, without a traceback.
"""

from __future__ import annotations

import logging
import re
import sys
from pathlib import Path

import click

from cosim.cli_options import fmi_runtime_option, no_progress_option, output_option, overrides_option

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130
MAX_MESSAGE = 2000  # characters of an error message shown (the rest is elided)


LOG_LEVELS = ("debug", "info", "warning", "error")


class _CliHandler(logging.StreamHandler):
    """The handler -v/--log-level adds (once, however often the options are given)."""


def _set_logging(verbose: int, quiet: bool, log_level: str | None, fmu_log: bool = False) -> None:
    """`-v` INFO, `-vv` DEBUG, `-q` errors only, `--log-level` explicit; `--fmu-log` the FMUs' own lines."""
    import logging

    if log_level:
        level = getattr(logging, log_level.upper())
    elif quiet:
        level = logging.ERROR
    elif verbose:
        level = logging.DEBUG if verbose > 1 else logging.INFO
    else:
        level = None
    root = logging.getLogger("cosim")
    if level is not None:
        root.setLevel(level)
    if fmu_log:
        logging.getLogger("cosim.fmu").setLevel(logging.INFO)
    if (level is not None or fmu_log) and not any(isinstance(h, _CliHandler) for h in root.handlers):
        handler = _CliHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        root.addHandler(handler)
        root.propagate = False


def _logging_options(function):
    """-v/-q/--log-level, accepted before and after the command name."""

    def apply(ctx, param, value):
        if value:  # a default after the command name must not undo a flag given before it
            ctx.ensure_object(dict)[param.name] = value
        return value

    for option in (
        click.option(
            "--log-level",
            type=click.Choice(LOG_LEVELS, case_sensitive=False),
            expose_value=False,
            callback=apply,
            help="Level of cosim's log messages on stderr.",
        ),
        click.option(
            "-q",
            "--quiet",
            is_flag=True,
            expose_value=False,
            callback=apply,
            help="Only errors: no progress bar, no summary tables.",
        ),
        click.option(
            "-v",
            "--verbose",
            count=True,
            expose_value=False,
            callback=apply,
            help="More log messages (-vv: debug).",
        ),
    ):
        function = option(function)
    return function


def _quiet() -> bool:
    ctx = click.get_current_context(silent=True)
    return bool(ctx is not None and ctx.obj and ctx.obj.get("quiet"))


def _configure_logging(fmu_log: bool = False) -> None:
    obj = click.get_current_context().obj or {}
    _set_logging(obj.get("verbose", 0), bool(obj.get("quiet")), obj.get("log_level"), fmu_log)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="vbi-cosim", prog_name="cosim")
@_logging_options
def cosim() -> None:
    """Vehicle-bridge interaction by iterative FMI co-simulation."""
    import logging

    # the CLI echoes the contact warnings of summary.json itself (see _print_summary): no second copy
    # through logging's last-resort handler
    logging.getLogger("cosim.contact").addHandler(logging.NullHandler())


@cosim.command()
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@output_option("Output folder (default: the scenario's [output] folder, else results/<name>).")
@click.option("--case", help="Run only this [[case]] of the scenario.")
@overrides_option
@no_progress_option
@fmi_runtime_option
@click.option("--no-plots", is_flag=True, help="Do not write PNG plots.")
@click.option("--fmu-log", is_flag=True, help="Print the FMUs' own log lines as they come (stderr).")
@click.option(
    "--error-estimate",
    is_flag=True,
    default=None,
    help="Also run at dt/2 and dt/4: time-discretisation error and observed order per summary quantity.",
)
@_logging_options
def run(
    scenario: Path,
    output_dir: Path | None,
    case: str | None,
    overrides: tuple[str, ...],
    no_progress: bool,
    no_plots: bool,
    fmu_log: bool,
    error_estimate: bool | None,
) -> None:
    """Run SCENARIO (a TOML file, or an SSP system .ssp/.ssd) and write results, summary and plots."""
    from cosim.garbage_collection import deferred

    _configure_logging(fmu_log)
    quiet = _quiet()
    with deferred():  # no collections during start-up (cosim/garbage_collection.py)
        from cosim.run import output_folder, run_document
        from cosim.scenario.loader import load_scenario

        doc = load_scenario(scenario, overrides=list(overrides))
        folder = output_folder(doc, scenario, output_dir)
        outcome = run_document(
            doc,
            scenario,
            output_dir=output_dir,
            progress=not (no_progress or quiet),
            case=case,
            plots=False if no_plots else None,
            error_estimate=error_estimate or None,
        )
    from cosim.results import Results

    # isinstance, not hasattr(outcome, "series"): that would read a whole run's rows back from disk
    results = [outcome] if isinstance(outcome, Results) else list(outcome.values())
    if not quiet:
        _print_summary(results)
    click.echo(f"results written to {folder}")


@cosim.command()
@click.argument("folder", type=click.Path(file_okay=False, exists=True, path_type=Path))
@_logging_options
def plot(folder: Path) -> None:
    """Redraw the plots of a run's FOLDER from its stored files (results.csv, summary.json, …)."""
    from cosim.plots import write_plots
    from cosim.results import load_results

    loaded = load_results(folder)
    results = [loaded] if hasattr(loaded, "series") else list(loaded.values())
    title = results[0].summary.get("title", "") if results else ""
    for path in write_plots(results, folder, title):
        click.echo(f"plot: {path}")


@cosim.command("export")
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@output_option("The .ssp file to write.", file=True, required=True)
@click.option("--case", help="The [[case]] to export (required if the scenario has several).")
@overrides_option
def export(scenario: Path, output: Path, case: str | None, overrides: tuple[str, ...]) -> None:
    """Write SCENARIO as an SSP 1.0 system (.ssp: FMUs, parameter sets, connections) for other SSP tools."""
    from cosim.ssp import export_ssp

    done = export_ssp(scenario, output, case=case, overrides=list(overrides))
    for note in done.notes:
        click.echo(f"note: {note}")
    click.echo(f"written {done.path}")


@cosim.command()
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@overrides_option
@fmi_runtime_option
def check(scenario: Path, overrides: tuple[str, ...]) -> None:
    """Validate SCENARIO, load its FMUs and resolve every mapping, without running."""
    from cosim.run import _output_key, check_memory, check_output_folder, output_folder
    from cosim.scenario.loader import load_scenario

    # the document first: its errors come before the master, the FMU cores and numba are imported
    doc = load_scenario(scenario, overrides=list(overrides))
    folder = output_folder(doc, scenario, None)
    if folder is not None:
        check_output_folder(folder, _output_key(doc, None))
    from cosim.master import CouplingOptions, Master
    from cosim.scenario.system import plan_system

    for case in doc.cases:
        plan = plan_system(case, doc.source)
        check_memory(plan, folder)
        from cosim.contact_probe import check_rigid_contacts

        check_rigid_contacts(plan)  # a tyred wheel mapped into Eq. 21 could never converge
        instances = plan.instantiate()
        try:  # building the master checks connections, causalities and that iterated FMUs can roll back
            Master(
                instances=instances,
                connections=plan.connections,
                signals=plan.signals,
                options=CouplingOptions(**plan.coupling_options()),
            )
        finally:
            for inst in instances:
                inst.terminate()
        s = plan.scenario
        label = f"case {case.name}: " if case.name else ""
        axles = sum(len(v) for v in plan.slots.values())
        click.echo(
            f"{label}{len(plan.vehicles)} vehicle(s), {axles} contact(s), {s.n_steps} steps of "
            f"{s.simulation.dt:g} s to t = {s.stop_time:.6g} s, {len(plan.connections)} connections"
        )
        for note in plan.notes:
            click.echo(f"  note: {note}")
    click.echo("ok")


@cosim.command()
@click.argument("fmu")
@click.option("--json", "as_json", is_flag=True, help="Print the interface as JSON (for scripts).")
def info(fmu: str, as_json: bool) -> None:
    """Print the interface of FMU (a file, or builtin:bridge / builtin:vehicle)."""
    from rich.table import Table

    from cosim.scenario.ports import FmuInterface

    path = _fmu_path(fmu)
    iface = FmuInterface(path, fmu)
    md = iface.model_description
    if as_json:
        import json

        click.echo(json.dumps(_interface_dict(iface, path), indent=1))
        return
    console = _console()
    cs = md.coSimulation
    console.print(f"[bold]{md.modelName}[/bold]  FMI {md.fmiVersion}  ({path})")
    if md.description:
        console.print(md.description)
    flags = {
        "co-simulation": cs is not None,
        "model exchange": md.modelExchange is not None,
        "canGetAndSetFMUstate": bool(cs and cs.canGetAndSetFMUstate),
        "canSerializeFMUstate": bool(cs and cs.canSerializeFMUstate),
        "canHandleVariableCommunicationStepSize": bool(
            cs and getattr(cs, "canHandleVariableCommunicationStepSize", False)
        ),
    }
    for name, value in flags.items():
        console.print(f"  {name}: {'yes' if value else 'no'}")
    if cs is None:
        console.print("[red]not a co-simulation FMU: the master cannot use it[/red]")
    elif iface.can_iterate:
        console.print(
            "[green]can be iterated[/green] (state get/set: the master can roll back and repeat steps)"
        )
    else:
        console.print("[yellow]cannot be iterated[/yellow] (no canGetAndSetFMUstate): explicit coupling only")
    table = Table(show_lines=False)
    for col in ("variable", "causality", "variability", "type", "unit", "start"):
        table.add_column(col)
    for row in _variable_rows(iface):
        table.add_row(*row)
    console.print(table)


@cosim.command()
@click.argument(
    "kind",
    type=click.Choice(["bridge", "vehicle", "modal_bridge", "multibody_vehicle", "all"]),
    default="all",
)
@click.option("--force", is_flag=True, help="Rebuild even if the cached FMU is up to date.")
def build(kind: str, force: bool) -> None:
    """Build our FMUs from source (cached by a hash of the sources)."""
    from cosim.build import build_fmu

    for name in ["bridge", "vehicle", "modal_bridge", "multibody_vehicle"] if kind == "all" else [kind]:
        click.echo(f"{name}: {build_fmu(name, force=force)}")


@cosim.command()
@click.argument("folder", type=click.Path(file_okay=False, path_type=Path), default="vbi-examples")
@click.option("--force", is_flag=True, help="Overwrite files of the same name.")
def examples(folder: Path, force: bool) -> None:
    """Copy the example scenarios into FOLDER (default: ./vbi-examples) to run and edit them."""
    from cosim.examples import copy_examples

    for path in copy_examples(folder, force=force):
        click.echo(f"  {path}")
    click.echo(f"next: cosim run {folder / 'quickstart.toml'}")


def _interface_dict(iface, path: Path) -> dict:
    """`cosim info --json`: the model description's facts the master uses, one entry per variable."""
    md = iface.model_description
    cs = md.coSimulation
    return {
        "path": str(path),
        "model_name": md.modelName,
        "fmi_version": md.fmiVersion,
        "guid": md.guid,
        "description": md.description or "",
        "co_simulation": cs is not None,
        "model_exchange": md.modelExchange is not None,
        "can_get_and_set_fmu_state": bool(cs and cs.canGetAndSetFMUstate),
        "can_serialize_fmu_state": bool(cs and cs.canSerializeFMUstate),
        "can_iterate": bool(cs is not None and iface.can_iterate),
        "variables": [
            {
                "name": v.name,
                "causality": v.causality,
                "variability": v.variability,
                "type": v.type,
                "unit": iface.unit(v) or None,
                "start": v.start,
                **({"size": iface.array_size(v)} if getattr(v, "dimensions", None) else {}),
            }
            for v in md.modelVariables
        ],
    }


def _fmu_path(fmu: str) -> Path:
    from cosim.errors import FmuError
    from cosim.scenario.schema import BUILTIN_BRIDGE, BUILTIN_MODAL_BRIDGE, BUILTIN_MULTIBODY, BUILTIN_VEHICLE

    if fmu in (BUILTIN_BRIDGE, BUILTIN_VEHICLE, BUILTIN_MODAL_BRIDGE, BUILTIN_MULTIBODY):
        from cosim.build import build_fmu

        return build_fmu(fmu.split(":", 1)[1])
    path = Path(fmu)
    if not path.is_file():
        raise FmuError(
            f"FMU file not found: {fmu} (give a .fmu file, builtin:bridge, builtin:modal_bridge or builtin:vehicle)"
        )
    return path


def _variable_rows(iface) -> list[tuple[str, ...]]:
    """One row per variable; FMI 2 scalars `x[0] … x[n]` of one kind collapse into one row."""
    rows: list[list] = []
    element = re.compile(r"^(.*)\[(\d+)\]$")
    for v in iface.model_description.modelVariables:
        unit = iface.unit(v) or ""
        dims = getattr(v, "dimensions", None)
        shape = f"[{iface.array_size(v)}]" if dims else ""
        kind = (v.causality or "", v.variability or "", v.type, unit)
        match = element.match(v.name)
        start = "" if v.start is None else str(v.start)
        if (
            match
            and rows
            and rows[-1][0] == match[1]
            and rows[-1][1] == kind
            and rows[-1][3] == int(match[2]) - 1
        ):
            rows[-1][3] = int(match[2])
            if rows[-1][2] != start:
                rows[-1][2] = "(varies)"
            continue
        if match:
            rows.append([match[1], kind, start, int(match[2]), int(match[2])])
        else:
            rows.append([v.name + shape, kind, start, None, None])
    out = []
    for name, kind, start, last, first in rows:
        label = name if last is None else (f"{name}[{first}]" if first == last else f"{name}[{first}…{last}]")
        out.append((label, *kind, start))
    return out


def _print_summary(results) -> None:

    several = len(results) > 1
    table = _case_table("response (max |.| / r.m.s.)", several, ["quantity", "max |.|", "r.m.s."])
    for r in results:
        s = r.summary
        label = r.label or "-"
        for span in s.get("bridge", {}).get("spans", []):
            for q, unit in (("midspan_displacement", "m"), ("midspan_acceleration", "m/s²")):
                if q in span:
                    row = [
                        f"span {span['span'] + 1} {q.replace('_', ' ')} ({unit})",
                        f"{span[q]['max_abs']:.4e}",
                        f"{span[q]['rms']:.4e}",
                    ]
                    table.add_row(*([label] if several else []), *row)
        for name, quantities in s.get("vehicles", {}).items():
            for q, text in (
                ("body_z", "body displacement (m)"),
                ("body_zddot", "body acceleration (m/s²)"),
                ("body_pitch", "pitch (rad)"),
            ):
                if q in quantities:
                    row = [f"{name} {text}", f"{quantities[q]['max_abs']:.4e}", f"{quantities[q]['rms']:.4e}"]
                    table.add_row(*([label] if several else []), *row)
    conv = _case_table(
        "coupling",
        several,
        [
            "steps",
            "mean it.",
            "max it.",
            "max residual",
            "unconverged",
            "start-up imbalance",
            "wall time (s)",
        ],
        left=0,
    )
    for r in results:
        c = r.summary.get("convergence", {})
        res = c.get("max_residual")
        conv.add_row(
            *([r.label or "-"] if several else []),
            str(c.get("steps", 0)),
            f"{c.get('mean_iterations', 0):.2f}",
            str(c.get("max_iterations", "-")),
            "-" if res is None else f"{res:.3g}",
            str(c.get("unconverged_steps", "-")),
            _imbalance(r.summary),
            f"{r.summary.get('wall_time_s', 0):.2f}",
        )
    console = _console()
    console.print(table)
    contact = _contact_table(results, several)
    if contact is not None:
        console.print(contact)
    for r in results:
        for note in r.summary.get("contact", {}).get("notes", []):
            console.print(f"note: {note}")
        for warning in r.summary.get("contact", {}).get("warnings", []):
            click.echo(f"warning: {f'{r.label}: ' if several else ''}{warning}", err=True)
    console.print(conv)
    _print_error_estimates(results, console)
    for r in results:  # the [design] checks (cosim/design), when the scenario asks for them
        if "design_checks" in r.summary:
            from cosim.design.evaluate import print_checks

            print_checks(r.summary["design_checks"], console)
    for r in results:
        for warning in r.summary.get("warnings", []):
            click.echo(f"warning: {f'{r.label}: ' if several else ''}{warning}", err=True)


def _imbalance(summary) -> str:
    """Largest resultant start-up imbalance of a vehicle, relative to its weight (startup.py)."""
    worst = summary.get("startup", {}).get("max_relative_imbalance")
    return "-" if worst is None else f"{worst:.2%}"


def _print_error_estimates(results, console) -> None:
    """The error bar of every summary quantity (runs with an error estimate only)."""

    estimated = [r for r in results if "error_estimate" in r.summary]
    if not estimated:
        return
    table = _case_table(
        "time-discretisation error (Richardson, dt, dt/2, dt/4)",
        len(results) > 1,
        ["quantity", "value", "est. error", "relative", "observed order"],
    )
    for r in estimated:
        for name, e in r.summary["error_estimate"]["quantities"].items():
            order = "-" if e["observed_order"] is None else f"{e['observed_order']:.2f}"
            if not e["asymptotic"]:
                order += " (not asymptotic: spread)"
            error = f"{e['error']:+.2e}" if e["asymptotic"] else f"±{abs(e['error']):.2e}"  # spread: no sign
            table.add_row(
                *([r.label or "-"] if len(results) > 1 else []),
                name,
                f"{e['value']:.5e}",
                error,
                f"{e['relative']:.1e}",
                order,
            )
    console.print(table)


def _contact_table(results, several: bool):
    """Per wheel: static load Q, min/max force, unloading ratio ΔQ/Q, time out of contact."""

    rows = [(r, w) for r in results for w in r.summary.get("contact", {}).get("wheels", [])]
    if not rows:
        return None
    table = _case_table(
        "contact per wheel (* peak within a slope-jump impulse: dt-dependent, see impulses)",
        several,
        ["wheel", "Q static (N)", "min F (N)", "max F (N)", "ΔQ/Q", "out of contact (s)", "impulses (N·s)"],
    )
    for r, w in rows:
        flag = "*" if w.get("peaks_dt_dependent") else ""
        ratio = w.get("unloading_ratio")
        impulses = ", ".join(f"{i['impulse_Ns']:.4g}" for i in w.get("impulses", [])) or "-"
        q = w.get("static_load")
        table.add_row(
            *([r.label or "-"] if several else []),
            f"{w['vehicle']}[{w['axle']}]",
            "-" if q is None else f"{q:.4e}",
            f"{w['min_contact_force']:.4e}{flag}",
            f"{w['max_contact_force']:.4e}{flag}",
            "-" if ratio is None else f"{ratio:.3f}",
            f"{w['time_out_of_contact']:.4g}",
            impulses,
        )
    return table


def _case_table(title: str, several: bool, columns: list[str], left: int = 1):
    """A summary table: a "case" column first when there are several cases, then `columns`, the
    first `left` of them (names) left-aligned and the rest (numbers) right-aligned."""
    from rich.table import Table

    table = Table(title=title)
    if several:
        table.add_column("case")
    for i, col in enumerate(columns):
        table.add_column(col, justify="left" if i < left else "right")
    return table


def _console():
    from rich.console import Console

    # piped output (a file, a CI log) gets wide lines rather than rich's 80-column wrapping
    return Console() if sys.stdout.isatty() else Console(width=160)


from cosim.sweep.cli import sweep  # noqa: E402  (imports only click: `cosim --help` stays fast)

cosim.add_command(sweep)


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the click group, turning user errors into one message and exit status 2."""
    from cosim.errors import CosimError, RunInterrupted

    try:
        prog = Path(sys.argv[0]).name if argv is None and sys.argv and sys.argv[0] else "cosim"
        cosim.main(
            args=argv, prog_name="vbi-cosim" if prog == "vbi-cosim" else "cosim", standalone_mode=False
        )
    except click.exceptions.Abort as exc:  # click's wrapper of KeyboardInterrupt: keep its notes
        _echo_error("interrupted", exc.__cause__ or exc.__context__ or exc)
        sys.exit(EXIT_INTERRUPTED)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except CosimError as exc:
        _echo_error(f"error: {exc}", exc)
        sys.exit(EXIT_USER_ERROR)
    except RunInterrupted as exc:
        _echo_error(str(exc), exc)
        sys.exit(exc.exit_status)
    except KeyboardInterrupt as exc:
        _echo_error("interrupted", exc)
        sys.exit(EXIT_INTERRUPTED)


def _echo_error(text: str, exc: BaseException) -> None:
    """The message and its notes on stderr, capped at MAX_MESSAGE characters."""
    for note in getattr(exc, "__notes__", []):
        text += "\n" + note
    if len(text) > MAX_MESSAGE:
        text = text[:MAX_MESSAGE] + f" … ({len(text) - MAX_MESSAGE} more characters)"
    click.echo(text, err=True)
