"""Options several `cosim` commands share, defined once so they read and parse the same everywhere
(imports only click: `cosim --help` stays fast)."""

from __future__ import annotations

from pathlib import Path

import click

SET_HELP = (
    "Override a scenario key before validation, e.g. --set bridge.parameters.EI=9e9 "
    "--set vehicle[0].speed=30 (VALUE is TOML; repeatable)."
)

# click builds a new Option each time a decorator is applied, so one decorator serves every command
overrides_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
no_progress_option = click.option("--no-progress", is_flag=True, help="Do not show the progress bar.")


def _set_fmi_runtime(ctx: click.Context, param: click.Parameter, value: str | None) -> None:
    if value is not None:  # through the environment, so that sweep workers started here inherit it
        import os

        from cosim.fmu import RUNTIME_VARIABLE

        os.environ[RUNTIME_VARIABLE] = value


fmi_runtime_option = click.option(
    "--fmi-runtime",
    type=click.Choice(["auto", "binary"]),
    expose_value=False,
    callback=_set_fmi_runtime,
    help="How FMUs are called: auto (default) runs pythonfmu FMUs in-process and others through "
    "their binary; binary loads every FMU's binary with FMPy ($COSIM_FMI_RUNTIME).",
)


def output_option(help: str, *, file: bool = False, required: bool = False):
    """`-o/--output`: the folder to write into (parameter `output_dir`), or with `file` the one
    file to write (parameter `output`)."""
    if file:
        name, kind = "output", click.Path(dir_okay=False, path_type=Path)
    else:
        name, kind = "output_dir", click.Path(file_okay=False, path_type=Path)
    return click.option("-o", "--output", name, type=kind, required=required, help=help)
