"""A small sweep on a two-worker local Dask cluster: same numbers as `cosim.run` case by case,
a failing case recorded without stopping the others, and a rerun that computes only what is
missing or failed. One cluster is shared by the module (starting one costs about 2 s)."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import cosim
from cosim.errors import ConvergenceError
from cosim.sweep.cli import sweep as sweep_command
from cosim.sweep.runner import local_cluster, run_sweep
from cosim.sweep.spec import load_sweep
from cosim.sweep.statics import static_reference
from cosim.sweep.store import CASES_DIR, TABLE_CSV, TABLE_PARQUET

BASE = """
schema_version = 1
title = "two-axle vehicle on a 20 m span, 0.2 s"
[simulation]
dt = 1.0e-3
end_time = 0.2
[bridge.parameters]
span_length = [20.0]
EI = [7.025e10]
mass_per_length = [1.0e4]
n_elements = 10
damping_ratio = [0.02, 0.02]
[track.irregularity]
kind = "harmonic"
amplitude = 0.002
wavelength = 2.0
[[vehicle]]
name = "car"
front_axle_start = 0.0
speed = 40.0
axle_offsets = [7.74, -7.74]
[vehicle.parameters]
body_mass = 53444.0
body_pitch_inertia = 3.2017e6
suspension_stiffness = 1.2125e7
suspension_damping = 5.0e4
"""

# the third case cannot converge in one iteration and its coupling stops with an error at run time
SWEEP = """
[sweep]
base = "base.toml"
outputs = ["bridge.midspan_displacement[0]", "bridge.midspan_acceleration[0]", "car.body_zddot",
           "car.force[0]"]
[[zip]]
"vehicle.0.speed" = [30.0, 45.0, 50.0, 60.0]
"coupling.max_iterations" = [50, 50, 1, 50]
"""
OUTPUTS = (
    "bridge.midspan_displacement[0]",
    "bridge.midspan_acceleration[0]",
    "car.body_zddot",
    "car.force[0]",
)


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    cluster = local_cluster(2)
    dask_client = Client(cluster)
    yield dask_client
    dask_client.close()
    cluster.close()


@pytest.fixture(scope="module")
def first_run(client, tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "base.toml").write_text(textwrap.dedent(BASE))
    (folder / "sweep.toml").write_text(textwrap.dedent(SWEEP))
    plan = load_sweep(folder / "sweep.toml")
    outcome = run_sweep(plan, folder / "out", client=client)
    return plan, outcome


def test_cluster_results_equal_the_cases_run_one_by_one(first_run):
    plan, outcome = first_run
    assert len(plan.cases) == 4
    assert outcome.counts() == {"ok": 3, "unconverged": 1}
    table = outcome.table.set_index("case_id")
    workers = {r["worker"] for r in outcome.records}
    assert len(workers) == 2  # both worker processes took cases
    for case in plan.cases:
        row = table.loc[case.id]
        assert row["vehicle.0.speed"] == case.parameters["vehicle.0.speed"]
        if case.parameters["coupling.max_iterations"] == 1:
            with pytest.raises(ConvergenceError):
                cosim.run(case.document)
            assert row["status"] == "unconverged" and "did not converge in 1 iterations" in row["error"]
            assert np.isnan(row["daf"])
            continue
        single = cosim.run(case.document)
        span = single.summary["bridge"]["spans"][0]
        # same code, same inputs, another process: the numbers agree to the last bit (measured);
        # 1e-12 leaves room only for a different BLAS thread count in the worker processes
        expected = {
            "bridge.midspan_displacement[0]:max": span["midspan_displacement"]["max_abs"],
            "bridge.midspan_displacement[0]:rms": span["midspan_displacement"]["rms"],
            "bridge.midspan_acceleration[0]:max": np.abs(single["bridge.midspan_acceleration[0]"]).max(),
            "car.body_zddot:rms": single.summary["vehicles"]["car"]["body_zddot"]["rms"],
            "car.force[0]:max": np.abs(single["car.force[0]"]).max(),
            "car.force[0]:rms": np.sqrt(np.mean(single["car.force[0]"] ** 2)),
            "mean_iterations": single.summary["convergence"]["mean_iterations"],
            "max_iterations": single.summary["convergence"]["max_iterations"],
        }
        for column, value in expected.items():
            assert row[column] == pytest.approx(value, rel=1e-12, abs=0.0), column
        static = static_reference(load_scenario_of(case, plan), span=0).max_deflection
        assert row["daf"] == pytest.approx(span["midspan_displacement"]["max_abs"] / static, rel=1e-12)
        assert row["status"] == "ok" and pd.isna(row["error"])


def load_scenario_of(case, plan):
    from cosim.scenario.loader import load_scenario

    return load_scenario(case.document, base_dir=plan.base_dir).cases[0].scenario


def test_table_files_and_case_records_are_written(first_run):
    plan, outcome = first_run
    folder = outcome.folder
    pd.testing.assert_frame_equal(pd.read_parquet(folder / TABLE_PARQUET), outcome.table)
    csv = pd.read_csv(folder / TABLE_CSV)
    assert list(csv["case_id"]) == [c.id for c in plan.cases]
    assert np.allclose(csv["daf"], outcome.table["daf"], rtol=1e-15, equal_nan=True)
    stored = sorted(p.stem for p in (folder / CASES_DIR).glob("*.json"))
    assert stored == sorted(c.id for c in plan.cases)
    failed = json.loads((folder / CASES_DIR / f"{plan.cases[2].id}.json").read_text())
    assert failed["completed"] is False and failed["parameters"]["coupling.max_iterations"] == 1
    assert outcome.plots and outcome.plots[0].stat().st_size > 10_000


def test_a_rerun_computes_only_missing_and_failed_cases(first_run, client):
    plan, outcome = first_run
    cases = outcome.folder / CASES_DIR
    failed_id, removed_id = plan.cases[2].id, plan.cases[1].id
    kept = [plan.cases[0].id, plan.cases[3].id]
    before = {cid: (cases / f"{cid}.json").stat().st_mtime_ns for cid in kept}
    (cases / f"{removed_id}.json").unlink()
    ran: list[str] = []
    again = run_sweep(
        plan, outcome.folder, client=client, plots=False, on_record=lambda r: ran.append(r["id"])
    )
    assert sorted(ran) == sorted(again.executed) == sorted([failed_id, removed_id])
    assert sorted(again.reused) == sorted(kept)
    assert {cid: (cases / f"{cid}.json").stat().st_mtime_ns for cid in kept} == before
    # the recomputed case gives the same row; the failed one fails again, the same way
    pd.testing.assert_frame_equal(
        again.table.drop(columns="wall_time_s"), outcome.table.drop(columns="wall_time_s")
    )


def test_command_line_on_an_existing_scheduler(first_run, client):
    plan, outcome = first_run
    # a stored case computed by FMUs of other sources is reused, with a warning
    path = outcome.folder / CASES_DIR / f"{plan.cases[0].id}.json"
    stored = json.loads(path.read_text())
    assert set(stored["fmus"]) == {"bridge", "vehicle"}
    path.write_text(json.dumps(dict(stored, fmus=dict(stored["fmus"], bridge="0" * 16))))
    result = CliRunner().invoke(
        sweep_command,
        [
            str(plan.source),
            "-o",
            str(outcome.folder),
            "--scheduler",
            client.scheduler.address,
            "--no-progress",
            "--no-plots",
        ],
    )
    # the failed case is retried (and fails again): exit status 1, everything else found stored
    assert result.exit_code == 1, result.output
    assert "4 cases: 3 ok, 1 unconverged; run now: 1, found stored: 3" in result.output
    assert "warning: 1 stored case(s) were computed with FMUs built from other sources" in result.output
    listing = CliRunner().invoke(sweep_command, [str(plan.source), "--list"])
    assert listing.exit_code == 0 and all(c.id in listing.output for c in plan.cases)


def test_the_fmi_runtime_the_sweep_was_started_with_reaches_every_worker(first_run, client, monkeypatch):
    plan, _ = first_run
    records = {}
    for runtime in ("binary", "auto"):
        monkeypatch.setenv("COSIM_FMI_RUNTIME", runtime)  # as `cosim sweep --fmi-runtime` sets it
        outcome = run_sweep(plan, plan.source.parent / f"out-{runtime}", client=client)
        records[runtime] = outcome.table
        stored = [json.loads(p.read_text()) for p in (outcome.folder / CASES_DIR).glob("*.json")]
        assert len(stored) == len(plan.cases)
        assert {r["fmi_runtime"] for r in stored} == {runtime}
    pd.testing.assert_frame_equal(
        records["binary"].drop(columns="wall_time_s"), records["auto"].drop(columns="wall_time_s")
    )
