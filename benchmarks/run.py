"""Benchmarks of the co-simulation: `python benchmarks/run.py [--quick] [--only STUDY ...]`.

Prints one table per study and writes them all to benchmarks/results/latest.json (see
benchmarks/README.md for what each number means). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import studies  # noqa: E402
from report import print_table, write_json  # noqa: E402

STUDIES = ("monolithic", "schemes", "shares", "scaling", "accuracy")
# the columns of each study's table, in order
COLUMNS = {
    "monolithic": (
        "what steps cosim_s monolithic_s ratio mean_iterations agreement_midspan_displacement "
        "agreement_contact_force agreement_midspan_acceleration agrees_1e-6"
    ).split(),
    "schemes": (
        "system tolerance scheme acceleration mean_iterations max_iterations wall_s per_step_us failure"
    ).split(),
    "shares": "part share seconds calls_per_step us_per_call".split(),
    "scaling": "study size contacts mean_iterations per_step_us per_iteration_us per_contact_us slope".split(),
    "accuracy": "system coupling dt steps mean_iterations wall_s peak_error summary failure".split(),
}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short windows, one repeat (about a minute)")
    parser.add_argument("--only", nargs="+", choices=STUDIES, help="run only these studies")
    parser.add_argument("--repeats", type=int, help="runs per figure (median); default 3, --quick 1")
    parser.add_argument("--output", type=Path, default=HERE / "results" / "latest.json")
    args = parser.parse_args(argv)
    settings = studies.QUICK if args.quick else studies.Settings()
    if args.repeats:
        settings = studies.Settings(**{**settings.__dict__, "repeats": args.repeats})
    chosen = args.only or STUDIES
    out: dict = {
        "settings": settings.__dict__,
        "quick": args.quick,
        "machine": platform.platform(),
        "python": platform.python_version(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    start = time.perf_counter()
    run_studies(settings, chosen, out)
    out["total_seconds"] = time.perf_counter() - start
    write_json(args.output, out)
    print(f"\nwrote {args.output} ({out['total_seconds']:.0f} s)")
    return out


def run_studies(settings: studies.Settings, chosen, out: dict) -> None:
    """Run the `chosen` studies with `settings`, printing each table and storing its rows in `out`."""
    best = None
    if "monolithic" in chosen or "shares" in chosen:
        rows, best = studies.versus_monolithic(settings)
        report(
            out,
            "monolithic",
            "1. Example 2: co-simulation vs monolithic solve (same mesh, dt; median wall time)",
            rows,
        )
    if "schemes" in chosen:
        report(
            out,
            "schemes",
            "2. Iterations per step and wall time, scheme x acceleration x tolerance",
            studies.scheme_matrix(settings),
        )
    if "shares" in chosen and best is not None:
        report(
            out,
            "shares",
            f"3. Where the time goes ({best.label}, {best.steps} steps)",
            studies.time_shares(best),
        )
    if "scaling" in chosen:
        report(
            out,
            "scaling",
            "4. Scaling: time per step over bridge elements and contacts (GS + IQN-ILS, tol 1e-10)",
            studies.scaling(settings),
        )
    if "accuracy" in chosen:
        report(
            out,
            "accuracy",
            f"5. Accuracy per cost: peak error of mid-span displacement vs monolithic at dt = "
            f"{settings.reference_dt:g} s (Example 2), {settings.heavy_reference_dt:g} s (heavy)",
            studies.accuracy_per_cost(settings),
        )


def report(out: dict, study: str, title: str, rows: list[dict]) -> None:
    """Print a study's table and store its rows in `out`."""
    out[study] = rows
    print_table(title, rows, COLUMNS[study])


if __name__ == "__main__":
    main()
