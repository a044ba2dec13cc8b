"""Scenario validation: every bad input ends in one ScenarioError naming file, key and expectation."""

from __future__ import annotations

import copy
import math
import textwrap
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.scenario.kinematics import constant_acceleration
from cosim.scenario.loader import load_scenario

# The quickstart's sprung mass on a 25 m span, as a dict (each test changes one thing).
BASE = {
    "simulation": {"dt": 1e-3, "end": "last_axle_off_bridge", "free_vibration": 0.1},
    "bridge": {"parameters": {"span_length": [25.0], "EI": [8.323e9], "mass_per_length": [2303.0]}},
    "vehicle": [
        {
            "name": "car",
            "front_axle_start": 0.0,
            "speed": 25.0,
            "axle_offsets": [0.0],
            "parameters": {"body_mass": 5750.0, "suspension_stiffness": 1.595e6},
        }
    ],
}


def scenario(**changes):
    doc = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        *path, last = dotted.split("__")
        table = doc
        for key in path:
            table = table[int(key)] if key.isdigit() else table.setdefault(key, {})
        if value is DELETE:
            del table[last]
        else:
            table[last] = value
    return doc


DELETE = object()


def error_of(doc) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(doc)
    return str(info.value)


BAD = [
    # (changes, key named in the message, what it expects)
    (
        {"vehicle__0__parameters__body_mass": -5750.0},
        "vehicle[0].parameters.body_mass",
        "expected a number > 0",
    ),
    (
        {"vehicle__0__parameters__wheel_mass": -1.0},
        "vehicle[0].parameters.wheel_mass[0]",
        "expected a number >= 0",
    ),
    ({"bridge__parameters__mass_per_length": [-2303.0]}, "bridge.parameters.mass_per_length[0]", "> 0"),
    ({"simulation__dt": 0.0}, "simulation.dt", "expected a number > 0"),
    ({"simulation__dt": -1e-3}, "simulation.dt", "expected a number > 0"),
    ({"simulation__dt": "1e-3"}, "simulation.dt", "expected a number, got '1e-3'"),
    ({"simulation__n_steps": 10}, "simulation.n_steps", "unknown key; expected one of: dt, start_time"),
    (
        {"vehicle__0__colour": "red"},
        "vehicle[0].colour",
        "unknown key; expected one of: name, front_axle_start",
    ),
    ({"vehicle__0__parameters__axle_offset": [0.0]}, "vehicle[0].parameters.axle_offset", "unknown key"),
    ({"bridge__parameters__n_spans": 1}, "bridge.parameters.n_spans", "unknown key"),
    ({"outputs": {}}, "outputs", "unknown key; expected one of: schema_version"),
    ({"schema_version": 2}, "schema_version", "expected 1"),
    ({"bridge__parameters__n_elements": 21}, "bridge.parameters.n_elements", "expected an even number"),
    ({"vehicle__0__speed": "fast"}, "vehicle[0].speed", "expected a number"),
    ({"vehicle__0__axle_offsets": [0.0, 2.0]}, "vehicle[0].axle_offsets", "strictly decreasing"),
    ({"vehicle__0__front_axle_start": DELETE}, "vehicle[0].front_axle_start", "required key missing"),
    ({"simulation__end_time": 1.0}, "simulation", "exactly one of 'end_time' and 'end"),
    (
        {"simulation__end": DELETE, "simulation__free_vibration": DELETE, "simulation__end_time": 1.00005},
        "simulation.end_time",
        "not a whole number of steps",
    ),
    (
        {"bridge__parameters__EI": [1e9, 2e9]},
        "bridge.parameters.EI",
        "expected one entry per span (1, as span_length)",
    ),
    ({"bridge__parameters__span_length": [10.0] * 6}, "bridge.parameters.span_length", "at most 5"),
    (
        {"vehicle__0__parameters__model": "moving_train"},
        "vehicle[0].parameters.model",
        "expected 'moving_vehicle', 'moving_mass' or 'moving_force'",
    ),
    (
        {"vehicle__0__parameters__suspension_stiffness": DELETE},
        "vehicle[0].parameters.suspension_stiffness",
        "required for model = 'moving_vehicle'",
    ),
    ({"vehicle__0__axle_offsets": [1.0, -1.0]}, "vehicle[0].parameters.body_pitch_inertia", "required"),
    (
        {"track": {"irregularity": {"kind": "harmonic", "amplitude": 0.005}}},
        "track.irregularity.wavelength",
        "required for kind = 'harmonic'",
    ),
    (
        {"track": {"ballast": {"kind": "rigid", "stiffness": 1e8}}},
        "track.ballast.stiffness",
        "not used by kind = 'rigid'",
    ),
    (
        {"track": {"ballast": {"kind": "gravel"}}},
        "track.ballast.kind",
        "expected 'rigid', 'constant' or 'table'",
    ),
    ({"coupling": {"max_iterations": 0}}, "coupling.max_iterations", "expected a number >= 1"),
    (
        {"coupling": {"min_iterations": 5, "max_iterations": 3}},
        "coupling.min_iterations",
        "exceeds max_iterations",
    ),
    ({"coupling": {"order": ["car"]}}, "coupling.order", "expected each of ['bridge', 'car'] once"),
    ({"coupling": {"tolerances": {"force": {"atol": 0.0}}}}, "coupling.tolerances.force.atol", "both 0"),
    ({"output": {"variables": ["train.speed"]}}, "output.variables[0]", "names no instance"),
    ({"output": {"decimation": 0}}, "output.decimation", ">= 1"),
    ({"vehicle__0__name": "bridge"}, "vehicle[0].name", "the bridge's instance name"),
    (
        {"vehicle__0__ports": {"force": {"variable": "F", "scale": 0.0}}},
        "vehicle[0].ports.force.scale",
        "non-zero",
    ),
    (
        {"vehicle__0__ports": {"tyre_force": "F"}},
        "vehicle[0].ports.tyre_force",
        "unknown key; expected one of: position, force",
    ),
    ({"bridge__fmu": "other.fmu"}, "bridge.length", "required key missing"),
    (
        {"bridge__fmu": "other.fmu", "bridge__length": 25.0, "track": {}},
        "track",
        "the track is modelled inside our bridge FMU; with a third-party bridge it must be part of that FMU",
    ),
    ({"bridge__length": 20.0}, "bridge.length", "differs from sum(parameters.span_length) = 25.0 m"),
    ({"vehicle__0__fmu": "missing_vehicle.fmu"}, "vehicle[0].fmu", "file not found"),
]


@pytest.mark.parametrize("changes, key, expected", BAD, ids=[b[1] + ":" + b[2][:20] for b in BAD])
def test_bad_input_names_key_and_expectation(changes, key, expected):
    message = error_of(scenario(**changes))
    assert f"{key}:" in message
    assert expected in message
    assert "Traceback" not in message and "pydantic" not in message


def test_message_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        textwrap.dedent("""
        [simulation]
        dt = -0.001
        end_time = 1.0
        [bridge.parameters]
        span_length = [25.0]
        EI = 8.3e9
        mass_per_length = 2303.0
        [[vehicle]]
        front_axle_start = 0.0
        speed = 25.0
        axle_offsets = [0.0]
        [vehicle.parameters]
        body_mass = 5750.0
        suspension_stiffness = 1.6e6
    """)
    )
    message = error_of(path)
    assert message.startswith(f"{path}: simulation.dt: expected a number > 0")


def test_invalid_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[simulation\ndt = 1")
    assert error_of(path).startswith(f"{path}: not valid TOML")
    assert error_of(tmp_path / "absent.toml").endswith("scenario file not found")


def test_vehicle_that_stops_before_the_bridge():
    # 12.5 m braking distance (v²/2|a| = 25/2) from 40 m before the bridge
    message = error_of(
        scenario(vehicle__0__front_axle_start=-40.0, vehicle__0__speed=5.0, vehicle__0__acceleration=-1.0)
    )
    assert "vehicle[0]: the vehicle never reaches the bridge" in message
    assert "stops after 12.5 m" in message


def test_vehicle_that_arrives_after_end_time():
    message = error_of(
        scenario(
            simulation__end=DELETE,
            simulation__free_vibration=DELETE,
            simulation__end_time=0.5,
            vehicle__0__front_axle_start=-30.0,
        )
    )
    # arrival at 30 m / 25 m/s = 1.2 s
    assert (
        "vehicle[0]: the front axle reaches the bridge at t = 1.2 s, after simulation.end_time = 0.5 s"
        in message
    )


def test_vehicle_that_never_moves_or_starts_beyond_the_bridge():
    assert "vehicle[0].speed: the vehicle never moves" in error_of(scenario(vehicle__0__speed=0.0))
    assert "vehicle[0].front_axle_start: the vehicle starts beyond the bridge" in error_of(
        scenario(vehicle__0__front_axle_start=30.0)
    )
    assert "before the track begins at x = -50.0 m" in error_of(scenario(vehicle__0__front_axle_start=-60.0))


def test_vehicle_that_stops_on_the_bridge_cannot_end_off_bridge():
    # from the left support at 5 m/s braking at 1 m/s²: stops after 12.5 m, inside the 25 m span
    message = error_of(scenario(vehicle__0__speed=5.0, vehicle__0__acceleration=-1.0))
    assert "vehicle[0]: the vehicle stops on the bridge" in message


def test_more_axles_than_the_builtin_bridge_has_contacts():
    vehicles = [
        dict(
            copy.deepcopy(BASE["vehicle"][0]),
            name=f"car{k}",
            front_axle_start=-0.5 * k,
            axle_offsets=[0.0, -0.1, -0.2, -0.3, -0.4, -0.45, -0.47, -0.49],
            parameters={"body_mass": 5750.0, "body_pitch_inertia": 1e4, "suspension_stiffness": 1.6e6},
        )
        for k in range(17)
    ]
    doc = scenario(vehicle=vehicles, track={"approach_length": 50.0})
    assert "vehicle: 136 axles in total, the builtin bridge has 128 contacts" in error_of(doc)


def test_several_problems_are_listed_in_one_message():
    message = error_of(scenario(simulation__dt=0.0, vehicle__0__parameters__body_mass=-1.0))
    assert "2 problems:" in message
    assert "simulation.dt:" in message and "vehicle[0].parameters.body_mass:" in message


def test_valid_scenario_derives_stop_time_and_fmu_parameters():
    doc = load_scenario(scenario())
    (case,) = doc.cases
    s = case.scenario
    # the single axle leaves the 25 m bridge at 25/25 = 1.0 s, plus 0.1 s free vibration
    assert s.off_bridge_time == pytest.approx(1.0)
    assert s.n_steps == 1100 and s.stop_time == pytest.approx(1.1)
    assert s.bridge.parameters.fmu_parameters() == {
        "n_spans": 1,
        "span_length[0]": 25.0,
        "EI[0]": 8.323e9,
        "mass_per_length[0]": 2303.0,
        "n_elements": 20,
        "damping_ratio[0]": 0.0,
        "damping_ratio[1]": 0.0,
        "damping_mode[0]": 1,
        "damping_mode[1]": 2,
        "initial_state": "rest",
    }
    v = s.vehicles[0].fmu_parameters()
    assert v["n_axles"] == 1 and v["start_position"] == 0.0 and v["suspension_stiffness[0]"] == 1.595e6
    # stated defaults are always passed, whatever the FMU's own start values are
    assert (v["suspension_damping[0]"], v["wheel_mass[0]"], v["tyre_stiffness[0]"], v["gravity"]) == (
        0,
        0,
        0,
        9.81,
    )


def test_scalars_broadcast_per_span_and_per_axle():
    doc = load_scenario(
        scenario(
            bridge__parameters__span_length=[20.0, 30.0],
            bridge__parameters__EI=7e10,
            vehicle__0__axle_offsets=[7.74, -7.74],
            vehicle__0__parameters__body_pitch_inertia=3.2e6,
        )
    )
    s = doc.cases[0].scenario
    p = s.bridge.parameters.fmu_parameters()
    assert (p["n_spans"], p["EI[0]"], p["EI[1]"], p["mass_per_length[1]"]) == (2, 7e10, 7e10, 2303.0)
    v = s.vehicles[0].fmu_parameters()
    assert v["suspension_stiffness[1]"] == 1.595e6 and v["axle_offset[1]"] == -7.74
    # the front axle starts at the support, so the centroid is 7.74 m behind it
    assert v["start_position"] == -7.74


def test_cases_merge_tables_and_vehicle_overrides():
    doc = load_scenario(
        scenario(
            case=[
                {
                    "name": "moving_force",
                    "label": "Moving force",
                    "vehicle": {"parameters": {"model": "moving_force"}},
                },
                {"name": "slow", "vehicle": [{"speed": 12.5}], "simulation": {"dt": 2e-3}},
            ]
        )
    )
    force, slow = doc.cases
    assert force.label == "Moving force" and force.scenario.vehicles[0].parameters.model == "moving_force"
    assert force.scenario.vehicles[0].parameters.body_mass == 5750.0  # merged, not replaced
    assert slow.label == "slow" and slow.scenario.vehicles[0].speed == 12.5
    assert slow.scenario.simulation.dt == 2e-3 and slow.scenario.simulation.end == "last_axle_off_bridge"
    assert slow.scenario.n_steps == 1050  # 25 m at 12.5 m/s = 2 s, + 0.1 s, at 2 ms


def test_case_errors_name_the_case():
    message = error_of(
        scenario(case=[{"name": "a"}, {"name": "b", "vehicle": {"parameters": {"body_mass": 0.0}}}])
    )
    assert "case[1] (b): vehicle[0].parameters.body_mass: expected a number > 0" in message
    assert "case[0].bogus: unknown key" in error_of(scenario(case=[{"name": "a", "bogus": 1}]))
    assert "case[1].name: 'a' is used by another case" in error_of(
        scenario(case=[{"name": "a"}, {"name": "a"}])
    )
    assert "expected 1 [[case.vehicle]] entries" in error_of(
        scenario(case=[{"name": "a", "vehicle": [{}, {}]}])
    )


def test_relative_paths_resolve_against_the_scenario_folder(tmp_path):
    (tmp_path / "profile.csv").write_text("0,0\n1,0\n")
    doc = load_scenario(
        scenario(track={"irregularity": {"kind": "table", "file": "profile.csv"}}), base_dir=tmp_path
    )
    assert doc.cases[0].scenario.track.irregularity.file == str(tmp_path / "profile.csv")


def test_kinematics_closed_form():
    kin = constant_acceleration(centroid_start=-10.0, axle_offsets=[2.0, -2.0], speed=10.0, acceleration=-2.0)
    # stops after v/|a| = 5 s having covered v²/(2|a|) = 25 m
    assert kin.stop_time == 5.0 and kin.max_distance == 25.0
    assert kin.positions(1.0) == pytest.approx([-8.0 + 9.0, -12.0 + 9.0])
    assert kin.positions(100.0) == pytest.approx([17.0, 13.0])
    # front axle reaches x = 0 after 8 m: 10 t − t² = 8 → t = 5 − sqrt(17)
    assert kin.time_axle_at(0, 0.0) == pytest.approx(5.0 - math.sqrt(17.0), rel=1e-14)
    assert math.isinf(kin.time_axle_at(1, 20.0))
    accelerating = constant_acceleration(0.0, [0.0], speed=0.0, acceleration=2.0, start_time=1.0)
    assert accelerating.time_to_travel(4.0) == pytest.approx(3.0)


def test_a_sweep_document_is_pointed_to_cosim_sweep():
    sweep = Path(__file__).resolve().parents[2] / "scenarios" / "sweep_example2_speeds.toml"
    assert error_of(sweep).endswith(f"run it with `cosim sweep {sweep}`")
