"""The benchmark harness (benchmarks/run.py) on a tiny configuration: every study runs and its table
has the expected rows and sane values. No timing assertions (speed belongs to the benchmark itself)."""

from __future__ import annotations

import json
import math

import pytest
import run as bench
import studies
from report import write_json

# Example 2 started 1 m before the bridge: 0.03 s covers the front axle's entry (300 steps at 1e-4 s).
TINY = studies.Settings(
    repeats=1,
    front_axle_start=-1.0,
    example2_end=0.03,
    matrix_front=-1.0,
    matrix_end=0.02,
    heavy_end=0.02,
    tolerances=(1e-8,),
    elements=(20, 40),
    cars=((1, 2), (2, 4)),
    scaling_steps=5,
    accuracy_end=0.04,
    accuracy_dts=(4e-4, 2e-4),
    reference_dt=1e-4,
    heavy_accuracy_dts=(4e-3, 2e-3),
    heavy_reference_dt=1e-3,
)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out: dict = {}
    bench.run_studies(TINY, bench.STUDIES, out)
    path = tmp_path_factory.mktemp("bench") / "latest.json"
    write_json(path, out)
    return json.loads(path.read_text())


def test_cosimulation_agrees_with_the_monolithic_solve(results):
    rows = results["monolithic"]
    assert [r["what"].split()[0] for r in rows] == ["monolithic", "scenario", "GS"]
    for row in rows[1:]:
        assert row["cosim_s"] > 0 and row["ratio"] > 0 and row["mean_iterations"] >= 1
        # tolerances 1e-12 m and 1e-10 m on a response of ~1e-4 m: the same discrete solution
        assert row["agreement_midspan_displacement"] <= studies.AGREEMENT
        assert row["agreement_contact_force"] <= studies.AGREEMENT
        assert row["agrees_1e-6"] is True


def test_scheme_matrix_has_every_combination(results):
    rows = results["schemes"]
    combos = 1 + len(studies.SCHEMES) * len(studies.ACCELERATIONS)
    assert len(rows) == 2 * len(TINY.tolerances) * combos
    assert {r["system"] for r in rows} == {"Example 2", "heavy on light"}
    by = {(r["system"], r["scheme"], r["acceleration"]): r for r in rows}
    # heavy wheels on the light span: the Gauss–Seidel slope is about -2.2 (benchmarks/systems.py),
    # so the plain fixed point diverges and the quasi-Newton iteration does not
    assert not by[("heavy on light", "gauss_seidel", "none")]["converged"]
    iqn = by[("heavy on light", "gauss_seidel", "iqn_ils")]
    assert iqn["converged"] and iqn["steps"] == 20 and 1 <= iqn["mean_iterations"] <= iqn["max_iterations"]
    assert by[("Example 2", "gauss_seidel", "aitken")]["converged"]


def test_time_shares_add_up(results):
    shares = [r for r in results["shares"] if "share" in r]
    assert {r["part"] for r in shares} == {"fmu_calls", "state", "master", "output", "loop"}
    assert all(r["share"] >= 0 for r in shares)
    assert math.isclose(sum(r["share"] for r in shares), 1.0, rel_tol=1e-9)
    calls = {r["part"]: r for r in results["shares"] if "calls_per_step" in r}
    assert calls["bridge.do_step"]["calls_per_step"] >= 1 and calls["car.do_step"]["us_per_call"] > 0


def test_scaling_rows(results):
    rows = results["scaling"]
    assert [(r["study"], r["size"]) for r in rows] == [
        ("elements", 20),
        ("elements", 40),
        ("contacts", 2),
        ("contacts", 8),
    ]
    assert all(r["per_step_us"] > 0 and r["mean_iterations"] >= 1 for r in rows)
    assert "slope" in rows[1] and "slope" in rows[3] and "per_contact_us" in rows[2]


def test_accuracy_per_cost_rows(results):
    rows = [r for r in results["accuracy"] if "summary" not in r and r["system"] == "Example 2"]
    assert [(r["coupling"].split()[0], r["dt"]) for r in rows] == [
        ("explicit", 4e-4),
        ("iterative", 4e-4),
        ("explicit", 2e-4),
        ("iterative", 2e-4),
    ]
    iterative = [r["peak_error"] for r in rows if r["coupling"].startswith("iterative")]
    assert all(0 < e < 1 for e in iterative)
    assert iterative[1] < iterative[0]  # Newmark on both sides: the error falls with dt
    heavy = [r for r in results["accuracy"] if r["system"] == "heavy on light"]
    assert len(heavy) == 2 * 2 + 2 and len(results["accuracy"]) == len(rows) + 2 + len(heavy)
    assert all(
        isinstance(r["peak_error"], float) or r["peak_error"] == "inf" for r in heavy if "summary" not in r
    )


def test_vbi2d_cases_run_and_the_missing_octave_is_said(capsys, monkeypatch):
    import vbi2d

    monkeypatch.setattr(vbi2d.shutil, "which", lambda name: None)  # as on a machine without Octave
    rows = vbi2d.main(
        [
            "--elements",
            "4",
            "--dt",
            "2e-3",
            "--repeats",
            "1",
            "--cases",
            "A_sprung",
            "D_ramp_damped_accelerating",
        ]
    )
    assert "VBI-2D comparison skipped: octave is not on the PATH" in capsys.readouterr().out
    assert [r["case"] for r in rows] == ["A_sprung", "D_ramp_damped_accelerating"]
    # A: 25 m at 25 m/s is 1 s (500 steps and t = 0); D starts at the bridge (VBI-2D's acceleration
    # begins there, its 1 m approach is at constant speed) and accelerates at 10 m/s² over the 25 m:
    # 25 m = 25 t + 5 t², t = 0.8541 s
    assert rows[0]["steps"] == 501 and rows[1]["steps"] == pytest.approx(0.8541 / 2e-3 + 1, abs=1.5)
    assert all(r["ours_s"] > 0 and "ratio" not in r for r in rows)


def test_vbi2d_comparison_aligns_times_at_the_bridge_entry():
    import numpy as np
    import vbi2d

    # VBI-2D's clock of case D starts 1 m before the bridge (0.04 s at 25 m/s), ours at the bridge;
    # the same response sampled on both clocks (VBI-2D's dt slightly off ours) must compare as equal
    t_ours = np.arange(0.0, 0.8, 1e-3)
    t_theirs = np.arange(0.0, 0.84, 0.9999e-3)
    response = lambda t: -1e-3 * np.sin(np.pi * t / 0.8)
    ours = np.column_stack([t_ours, response(t_ours)])
    assert vbi2d.vbi2d_entry_time("D_ramp_damped_accelerating") == pytest.approx(0.04)
    raw = np.column_stack([t_theirs, response(t_theirs - 0.04)])
    theirs = np.column_stack([raw[:, 0] - vbi2d.vbi2d_entry_time("D_ramp_damped_accelerating"), raw[:, 1]])
    assert vbi2d.compare(ours, theirs) < 1e-6  # linear interpolation of a smooth curve at 1e-3 s
    # a 1 % offset of ours shows as 1 % of the peak; a sign flip as 200 %
    assert vbi2d.compare(np.column_stack([t_ours, 1.01 * response(t_ours)]), theirs) == pytest.approx(
        0.01, rel=1e-3
    )
    assert vbi2d.compare(np.column_stack([t_ours, -response(t_ours)]), theirs) == pytest.approx(2.0, rel=1e-3)


def test_vbi2d_driver_sets_the_inputs_of_its_v02_script(tmp_path):
    import vbi2d

    script = vbi2d.octave_driver(
        "D_ramp_damped_accelerating", 40, 1e-4, tmp_path / "VBI-2D", tmp_path / "shims", tmp_path / "o.txt"
    )
    for line in (
        "Veh(1).Pos.x0 = -1.0;",
        "Veh(1).Pos.a = 10;",
        "Veh(1).Prop.cTk = 400000.0;",
        "Calc.Profile.type = 4;",
        "Beam.Mesh.Ele.num = 40;",
        "Calc.Solver.t_steps_per_second = 10000;",
        "Calc.Opt.show_progress_every_s = Inf;",
    ):
        assert line in script
    smooth = vbi2d.octave_driver("A_sprung", 40, 1e-4, tmp_path, tmp_path, tmp_path / "o.txt")
    assert "Calc.Profile.type = 0;" in smooth and "Pos.a" not in smooth and "Veh(1).Prop.cTk = 0.0;" in smooth
