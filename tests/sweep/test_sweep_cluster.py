"""A sweep on a real Dask cluster with a worker killed midway (issue 14).

A `dask scheduler` and two `dask worker` processes on loopback (random ports, subprocesses), the
sweep run by `python -m cosim sweep ... --scheduler ADDRESS`. Once some cases are stored and the
first worker is running one, that worker is killed (SIGKILL: no clean shutdown). The scheduler
gives its case to the other worker. Checked: every case stored exactly once (the store's journal
has one save per id, the case folder one file per id), the killed worker's running case stored by
the other one, and every number equal to a local run of the same sweep.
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

from cosim.sweep.runner import CASE_KEY
from cosim.sweep.store import CASES_DIR, TABLE_CSV, CaseStore

# ~1-3 s of work per case: long enough to be killed in the middle of one (dt 1e-3 made cases of
# the in-process runtime and the chunked recorder too short to catch one running)
BASE = """
schema_version = 1
[simulation]
dt = 2.5e-4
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

    def start(args, name):
        log = open(tmp_path / f"{name}.log", "w")
        logs.append(log)
        processes.append(
            subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=_env(), cwd=tmp_path)
        )
        return processes[-1]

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
                ],
                f"worker{j}",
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


def _processing(client, pid: int) -> list[str]:
    """Case ids the worker process `pid` is running now (from the scheduler's view)."""
    pids = client.run(os.getpid)
    [address] = [a for a, p in pids.items() if p == pid] or [None]
    if address is None:
        return []
    keys = client.processing(workers=[address]).get(address, [])
    return [str(k)[len(CASE_KEY) :].rsplit("-", 1)[0] for k in keys if str(k).startswith(CASE_KEY)]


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
    killed_cases: list[str] = []
    killed_at = None
    try:
        deadline = time.monotonic() + SWEEP_S
        while not killed_cases:  # some cases done, the victim busy with another: kill it
            assert time.monotonic() < deadline, "the sweep did not get far enough to kill a worker"
            assert run.poll() is None, f"the sweep ended before a worker was killed:\n{run.stdout.read()}"
            stored = len(list((out / CASES_DIR).glob("*.json"))) if (out / CASES_DIR).exists() else 0
            if stored >= 2:
                running = _processing(client, victim.pid)
                if running and stored < CASES - 2:
                    time.sleep(0.3)  # into the case's run, past its start
                    if _processing(client, victim.pid) == running:
                        os.kill(victim.pid, signal.SIGKILL)
                        killed_at = time.time()
                        victim.wait(timeout=30)
                        killed_cases = running
                        break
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
    workers_seen = {r["worker"] for r in records.values()}
    assert dead in workers_seen and len(workers_seen) == 2  # both worked before the kill
    rerun = []
    for case_id in killed_cases:  # what the killed worker held: finished before it died, or rerun
        r = records[case_id]
        if r["worker"] == dead:
            assert r["finished_at"] <= killed_at
        else:
            assert r["started_at"] >= killed_at - 1.0  # clocks of one machine
            rerun.append(case_id)
    assert rerun, f"none of the killed worker's cases {killed_cases} was rerun elsewhere"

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
