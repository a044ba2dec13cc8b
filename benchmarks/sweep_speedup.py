"""Speed-up of a sweep on a 2-worker local Dask cluster over a 1-worker one (16 cases).

    python benchmarks/sweep_speedup.py [--cases 16] [--end-time 1.0]

Each case is one co-simulation of a two-axle vehicle (speed varied) over a 20 m span, 2000 steps
of 0.5 ms by default (about 1.5 s of work). The clusters are started and their workers warmed up
(imports, FMU extraction) before the clock starts; the time is that of `run_sweep`, from the first
submitted case to the table on disk. Ideal on two free cores: 2.0. The machine may be shared, so
two controls are printed: the per-case wall time of both runs (if it grows with two workers, the
cores were busy with something else), and the speed-up that two plain processes running a pure
Python loop get at the same moment (what the machine can give at best; no Dask, no FMUs).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

BASE = """
schema_version = 1
[simulation]
dt = 5.0e-4
end_time = {end_time}
[bridge.parameters]
span_length = [20.0]
EI = [7.025e10]
mass_per_length = [1.0e4]
n_elements = 20
[track.irregularity]
kind = "harmonic"
amplitude = 0.002
wavelength = 2.0
[[vehicle]]
name = "car"
front_axle_start = -16.0
speed = 30.0
axle_offsets = [7.74, -7.74]
[vehicle.parameters]
body_mass = 53444.0
body_pitch_inertia = 3.2017e6
suspension_stiffness = 1.2125e7
suspension_damping = 5.0e4
"""

SWEEP = """
[sweep]
base = "base.toml"
[grid]
"vehicle.0.speed" = {{ start = 20.0, stop = 50.0, num = {cases} }}
"""


def warm_up() -> str:
    """Import everything a case needs and extract the FMUs once in this worker (worker start-up
    costs, paid once per worker process, are not what the benchmark measures)."""
    import vbi_fmus.bridge.vbi_bridge
    import vbi_fmus.vehicle.vbi_vehicle  # noqa: F401

    import cosim.master
    import cosim.run
    import cosim.scenario.system
    import cosim.sweep.case  # noqa: F401
    from cosim.build import build_fmu
    from cosim.fmu import extracted_dir

    for kind in ("bridge", "vehicle"):
        extracted_dir(build_fmu(kind))
    return str(os.getpid())


def spin(n: int = 10_000_000) -> float:
    """Seconds of a pure Python loop (one core's worth of interpreter work)."""
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - start


def machine_speedup() -> float:
    """Speed-up two processes get over one on the same loop, now: 2 * t_one / t_two_in_parallel."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2) as pool:
        list(pool.map(spin, [1000, 1000]))  # start both processes
        one = pool.submit(spin).result()
        start = time.perf_counter()
        list(pool.map(spin, [10_000_000, 10_000_000]))
        both = time.perf_counter() - start
    return 2.0 * one / both


def timed_run_sweep(plan, folder: Path, client) -> tuple[float, list[dict]]:
    """Wall time of `run_sweep` on `client` (warmed up) and its case records; exits if a case failed.
    Also the clock of benchmarks/hslm_envelope.py."""
    from cosim.sweep.runner import run_sweep

    start = time.perf_counter()
    outcome = run_sweep(plan, folder, client=client, plots=False)
    wall = time.perf_counter() - start
    bad = [r for r in outcome.records if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"{len(bad)} case(s) failed: {bad[0]['error']}")
    return wall, outcome.records


def timed_sweep(plan, folder: Path, workers: int) -> tuple[float, list[float]]:
    from distributed import Client

    from cosim.sweep.runner import local_cluster

    with local_cluster(workers) as cluster, Client(cluster) as client:
        client.run(warm_up)
        wall, records = timed_run_sweep(plan, folder, client)
    busy: dict[str, float] = {}
    for r in records:
        busy[r["worker"]] = busy.get(r["worker"], 0.0) + r["wall_time_s"]
    first = min(r["started_at"] for r in records)
    last = max(r["finished_at"] for r in records)
    print(
        f"{workers} worker(s): cases {len(records)}, per worker {sorted(busy.values())} s busy, "
        f"first case start to last case end {last - first:.2f} s, sweep wall {wall:.2f} s"
    )
    return wall, [r["wall_time_s"] for r in records]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=16)
    parser.add_argument("--end-time", type=float, default=1.0)
    parser.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="repeat both runs; the best ratio is the one least disturbed by other work on the machine",
    )
    args = parser.parse_args()

    from cosim.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory(prefix="sweep-speedup-") as tmp:
        root = Path(tmp)
        (root / "base.toml").write_text(textwrap.dedent(BASE.format(end_time=args.end_time)))
        (root / "sweep.toml").write_text(textwrap.dedent(SWEEP.format(cases=args.cases)))
        plan = load_sweep(root / "sweep.toml")
        ratios = []
        for k in range(args.repeat):
            before = machine_speedup()
            one, per_case_one = timed_sweep(plan, root / f"one-{k}", 1)
            two, per_case_two = timed_sweep(plan, root / f"two-{k}", 2)
            after = machine_speedup()
            ratios.append(one / two)
            print(
                f"{len(plan.cases)} cases, {os.cpu_count()} CPUs; two plain processes got {before:.2f}x "
                f"before and {after:.2f}x after the sweeps"
            )
            print(f"1 worker : {one:7.2f} s  (per case median {statistics.median(per_case_one):.3f} s)")
            print(f"2 workers: {two:7.2f} s  (per case median {statistics.median(per_case_two):.3f} s)")
            print(f"speed-up : {one / two:.2f}x (ideal 2.00x; target >= 1.8x)\n")
    if args.repeat > 1:
        print(
            f"speed-ups: {', '.join(f'{r:.2f}' for r in ratios)}; best {max(ratios):.2f}x, "
            f"median {statistics.median(ratios):.2f}x"
        )


if __name__ == "__main__":
    main()
