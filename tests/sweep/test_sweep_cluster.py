"""A sweep on a real Dask cluster with a worker killed midway (issue 14).

A `dask scheduler` and two `dask worker` processes on loopback (random ports, subprocesses), the
sweep run by `python -m cosim sweep ... --scheduler ADDRESS`. The first worker holds on to its
first case: it computes the record, says so in a marker file and does not return it (a preload
module of this test's, HOLD). Once the other worker has stored some cases, the holder is killed
(SIGKILL: no clean shutdown) with its case in hand, whatever the cases cost: no race with their
speed. The scheduler gives that case to the other worker. Checked: every case stored exactly once
(the store's journal has one save per id, the case folder one file per id), the killed worker's
case run again by the other one after the kill, and every number equal to a local run.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from cosim.sweep.store import CASES_DIR, TABLE_CSV, CaseStore

BASE = """
schema_version = 1
[simulation]
dt = 1e-3
end_time = 0.6
[bridge.parameters]
span_length = [20.0]
EI = [7.025e10]
mass_per_length = [1.0e4]
n_elements = 10
damping_ratio = [0.02, 0.02]
[[vehicle]]
name = "car"
front_axle_start = 0.0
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
outputs = ["bridge.midspan_displacement[0]", "bridge.midspan_acceleration[0]", "car.body_zddot"]
[grid]
"vehicle.0.speed" = { start = 20.0, stop = 48.0, num = 8 }
"""
CASES = 8
STARTUP_S = 120.0  # scheduler and workers up (imports on a loaded machine)
SWEEP_S = 900.0


# preloaded by the worker to be killed (`dask worker --preload`): its first case is computed, then
# held (the marker names it) until the process is killed; tasks name the function by reference, so
# the worker runs this wrapper
HOLD = """
import os, time
from pathlib import Path
import cosim.sweep.case as case

run_case = case.__dict__.setdefault("unheld_execute_case", case.execute_case)  # dask may preload twice

def execute_case(task, bundle=None):
    record = run_case(task, bundle)
    marker = Path(os.environ["COSIM_TEST_HOLD_MARKER"])
    if not marker.exists():
        marker.write_text(task.id)
        while True:
            time.sleep(1.0)
    return record

case.execute_case = execute_case
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _stop(processes: list[subprocess.Popen]) -> None:
    """End the processes this test started, by their handles (terminate, then kill)."""
    for p in processes:
        if p.poll() is None:
            p.terminate()
    for p in processes:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=20)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers (no nanny: the worker is the process we kill)."""
    from distributed import Client

    processes: list[subprocess.Popen] = []
    logs = []
    scheduler_file = tmp_path / "scheduler.json"

    def start(args, name, env=None):
        log = open(tmp_path / f"{name}.log", "w")
        logs.append(log)
        processes.append(
            subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env or _env(), cwd=tmp_path)
        )
        return processes[-1]

    hold = tmp_path / "hold_first_case.py"
    hold.write_text(HOLD)
    holder_env = dict(_env(), COSIM_TEST_HOLD_MARKER=str(tmp_path / "held_case"))

    try:
        start(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            "scheduler",
        )
        deadline = time.monotonic() + STARTUP_S
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            assert processes[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [
            start(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                    "--name",
                    f"w{j}",
                ]
                + (["--preload", str(hold)] if j == 0 else []),
                f"worker{j}",
                env=holder_env if j == 0 else None,
            )
            for j in range(2)
        ]
        with Client(address, timeout=STARTUP_S) as client:
            client.wait_for_workers(2, timeout=STARTUP_S)
            yield address, workers, client
    finally:
        _stop(processes)
        for log in logs:
            log.close()


def _write_sweep(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(textwrap.dedent(BASE))
    (folder / "sweep.toml").write_text(textwrap.dedent(SWEEP))
    return folder / "sweep.toml"


def test_worker_killed_midway_loses_and_duplicates_nothing(cluster, tmp_path):
    address, workers, client = cluster
    sweep_file = _write_sweep(tmp_path / "sweep")
    out = tmp_path / "cluster-run"
    victim = workers[0]
    run = subprocess.Popen(
        [sys.executable, "-m", "cosim", "sweep", str(sweep_file), "-o", str(out)]
        + ["--scheduler", address, "--no-progress", "--no-plots"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=_env(),
        text=True,
    )
    held = tmp_path / "held_case"  # written by the first worker's HOLD, with the id of its case
    killed_at = None
    try:
        deadline = time.monotonic() + SWEEP_S
        while killed_at is None:  # the holder has its case in hand, some cases are stored: kill it
            assert time.monotonic() < deadline, "the sweep did not get far enough to kill a worker"
            assert run.poll() is None, f"the sweep ended before a worker was killed:\n{run.stdout.read()}"
            stored = len(list((out / CASES_DIR).glob("*.json"))) if (out / CASES_DIR).exists() else 0
            if held.exists() and stored >= 2:
                assert held.read_text() not in {p.stem for p in (out / CASES_DIR).glob("*.json")}
                os.kill(victim.pid, signal.SIGKILL)
                killed_at = time.time()
                victim.wait(timeout=30)
            time.sleep(0.1)
        output, _ = run.communicate(timeout=SWEEP_S)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0, output
    assert victim.returncode == -signal.SIGKILL

    records = {p.stem: json.loads(p.read_text()) for p in (out / CASES_DIR).glob("*.json")}
    assert len(records) == CASES
    assert all(r["status"] == "ok" and r["completed"] for r in records.values())
    saves = [entry["id"] for entry in CaseStore(out).journal()]
    assert sorted(saves) == sorted(records), "a case was saved twice or not at all"
    assert not list((out / CASES_DIR).glob(".*.part")), "a partial write was left behind"
    dead = f"{socket.gethostname()}:{victim.pid}"
    assert dead not in {r["worker"] for r in records.values()}  # the holder never returned a case
    rerun = records[held.read_text()]  # the killed worker's case, run again by the other one
    assert rerun["started_at"] >= killed_at - 1.0  # after the kill (clocks of one machine)

    local = tmp_path / "local-run"
    subprocess.run(
        [sys.executable, "-m", "cosim", "sweep", str(sweep_file), "-o", str(local), "-n", "1"]
        + ["--no-progress", "--no-plots"],
        check=True,
        env=_env(),
        capture_output=True,
    )
    numbers = [c for c in pd.read_csv(local / TABLE_CSV).columns if c.endswith((":max", ":rms"))] + ["daf"]
    a = pd.read_csv(out / TABLE_CSV).set_index("case_id")[numbers]
    b = pd.read_csv(local / TABLE_CSV).set_index("case_id")[numbers]
    pd.testing.assert_frame_equal(a.sort_index(), b.sort_index(), check_exact=True)
