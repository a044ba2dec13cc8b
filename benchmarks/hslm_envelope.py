"""Wall time of the HSLM-A envelope (scenarios/sweep_railway_hslm_envelope.toml) on 2 Dask workers.

    python benchmarks/hslm_envelope.py [--subset K] [--master-cases N] [--interaction]

The envelope: the ten HSLM-A trains as moving forces on the bundled 15 m span, 140 … 360 km/h in
5 km/h steps refined to 1 km/h near the resonances (648 cases). The sweep runs through the
one-way path (`cosim.one_way`, one bridge evaluation per step); `--subset K` runs every K-th case
and scales the time to the full envelope. For the before/after ratio in the same run,
`--master-cases N` runs N of the cases (spread over the envelope) through the iterative master on
the same cluster; `--interaction` times one crossing of an interaction-model train of the same
length class (articulated train, 20 car bodies on 21 bogies, 42 wheelsets) and gives the figure
for the envelope as interaction models (that time × cases / 2 workers). Workers are warmed up
(imports, FMUs) before the clock starts. The machine may be shared: the per-case times are printed
with the totals.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

from sweep_speedup import timed_run_sweep  # this script's folder is on sys.path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "scenarios" / "sweep_railway_hslm_envelope.toml"
WORKERS = 2


def warm_up() -> int:
    import os

    import cosim.one_way
    import cosim.run
    import cosim.sweep.case  # noqa: F401
    from cosim.build import build_fmu
    from cosim.fmu import extracted_dir

    for kind in ("bridge", "vehicle", "multibody_vehicle"):
        extracted_dir(build_fmu(kind))
    import scipy.signal  # noqa: F401  (the deck-acceleration filter)

    return os.getpid()


def with_path(plan, one_way: bool, cases):
    spec = plan.spec.model_copy(update={"sweep": plan.spec.sweep.model_copy(update={"one_way": one_way})})
    return dataclasses.replace(plan, spec=spec, cases=tuple(cases))


def interaction_case_seconds() -> float:
    """One crossing of a 20-body articulated train (interaction model) through the master."""
    import tomllib

    from cosim.run import run_case
    from cosim.scenario.loader import load_scenario

    base = tomllib.loads((ROOT / "scenarios" / "railway_hslm_simply_supported.toml").read_text())
    base["vehicle"][0]["description"] = {"library": "articulated_train", "options": {"n_bodies": 20}}
    base["coupling"] = {"scheme": "gauss_seidel", "acceleration": "aitken", "max_iterations": 50}
    base.pop("design", None)
    doc = load_scenario(base, base_dir=ROOT / "scenarios")
    start, cpu = time.perf_counter(), time.process_time()
    results = run_case(doc, doc.cases[0], None)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    c = results.summary["convergence"]
    print(
        f"interaction model (articulated train, 20 bodies): {seconds:.1f} s ({cpu:.1f} s CPU) for "
        f"{c['steps']} steps, {c['mean_iterations']:.2f} iterations per step",
        flush=True,
    )
    return cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subset", type=int, default=1, help="run every K-th case (scaled to all)")
    parser.add_argument("--master-cases", type=int, default=4)
    parser.add_argument("--interaction", action="store_true")
    args = parser.parse_args()

    from distributed import Client

    from cosim.sweep.runner import local_cluster
    from cosim.sweep.spec import load_sweep

    plan = load_sweep(SWEEP)
    n = len(plan.cases)
    subset = plan.cases[:: args.subset]
    with tempfile.TemporaryDirectory(prefix="hslm-envelope-") as tmp, local_cluster(WORKERS) as cluster:
        with Client(cluster) as client:
            client.run(warm_up)
            wall, records = timed_run_sweep(with_path(plan, True, subset), Path(tmp) / "one-way", client)
            per_case = [r["wall_time_s"] for r in records]
            cpu = [r.get("cpu_time_s", float("nan")) for r in records]
            full = wall * n / len(subset)
            print(
                f"one-way: {len(subset)} of {n} cases in {wall:.1f} s on {WORKERS} workers "
                f"(per case median {statistics.median(per_case):.2f} s); full envelope "
                f"{'measured' if args.subset == 1 else 'scaled'}: {full:.0f} s; CPU per case median "
                f"{statistics.median(cpu):.2f} s, full envelope on {WORKERS} free cores "
                f"{sum(cpu) * n / len(subset) / WORKERS:.0f} s",
                flush=True,
            )
            if args.master_cases:
                step = max(1, n // args.master_cases)
                some = plan.cases[::step][: args.master_cases]
                mwall, mrecords = timed_run_sweep(with_path(plan, False, some), Path(tmp) / "master", client)
                m_case = statistics.mean(r["wall_time_s"] for r in mrecords)
                m_cpu = statistics.mean(r.get("cpu_time_s", float("nan")) for r in mrecords)
                o_case = (
                    statistics.mean(r["wall_time_s"] for r in records if r["id"] in {c.id for c in some})
                    if any(r["id"] in {c.id for c in some} for r in records)
                    else statistics.mean(per_case)
                )
                print(
                    f"master : {len(some)} cases in {mwall:.1f} s (per case mean {m_case:.2f} s; "
                    f"one-way per case mean {o_case:.2f} s: {m_case / o_case:.1f}x); full envelope "
                    f"through the master, estimated: {m_case * n / WORKERS:.0f} s; CPU per case mean "
                    f"{m_cpu:.2f} s: {m_cpu * n / WORKERS:.0f} s on {WORKERS} free cores",
                    flush=True,
                )
    if args.interaction:
        seconds = interaction_case_seconds()
        print(
            f"as interaction models: {seconds:.0f} s x {n} cases / {WORKERS} workers = {seconds * n / WORKERS:.0f} s"
        )


if __name__ == "__main__":
    main()
