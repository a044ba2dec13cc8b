"""The scenario's axle kinematics are a view over the FMU cores' travel: the same positions, to the bit."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from vbi_fmus.multibody_vehicle.vbi_multibody import SpeedProfile
from vbi_fmus.multibody_vehicle.vbi_multibody.parameters import MultibodyFmuParameters
from vbi_fmus.vehicle.vbi_vehicle import PathMotion

import cosim
from cosim.scenario.kinematics import profile_kinematics
from cosim.scenario.loader import load_scenario

T0, DT = 0.1, 1e-2
# brakes from 10 m/s at 8 m/s²: stands after 1.25 s, 6.25 m on, on the bridge; the run's second
# half is the stopped phase
BRAKING = {
    "simulation": {"dt": DT, "start_time": T0, "end_time": T0 + 2.5},
    "bridge": {
        "parameters": {"span_length": [25.0], "EI": [8.323e9], "mass_per_length": [2303.0], "n_elements": 10}
    },
    "track": {"approach_length": 10.0, "exit_length": 10.0},
    "output": {"plots": False, "variables": ["car.wheel_x[0]", "car.wheel_x[1]"]},
}
TRUCK = {
    "body_mass": 2.0e4,
    "body_pitch_inertia": 1.6e5,
    "suspension_stiffness": [1.6e6, 1.9e6],
    "suspension_damping": [2.0e4, 3.0e4],
    "wheel_mass": [600.0, 800.0],
}


def braking(vehicle: dict) -> dict:
    doc = copy.deepcopy(BRAKING)
    doc["vehicle"] = [
        dict({"name": "car", "front_axle_start": 2.0, "speed": 10.0, "acceleration": -8.0}, **vehicle)
    ]
    return doc


BUILTIN = {"fmu": "builtin:vehicle", "axle_offsets": [2.8, -2.8], "parameters": TRUCK}
MULTIBODY = {
    "fmu": "builtin:multibody_vehicle",
    "description": {"library": "paper_vehicle", "options": dict(TRUCK, axle_offsets=[2.8, -2.8])},
}


def fmu_clock(master_times: np.ndarray) -> np.ndarray:
    """The time at which the FMU places its wheels after each step: the master's t_k = t0 + k h,
    the FMU's `current_time + step_size` (vbi_vehicle_fmu.do_step), so t_k + h, not t_{k+1}."""
    return np.concatenate([master_times[:1], master_times[:-1] + DT])


def step_times(n: int) -> np.ndarray:
    return fmu_clock(T0 + DT * np.arange(n + 1))


def test_axle_positions_are_the_vehicle_fmu_cores_to_the_bit_through_braking_and_standing():
    vehicle = load_scenario(braking(BUILTIN)).cases[0].scenario.vehicles[0]
    kin = vehicle.kinematics(T0)
    p = vehicle.fmu_parameters()
    # what the vehicle FMU computes for wheel_x: offsets + PathMotion(...).centroid(t)
    motion = PathMotion(p["start_position"], p["speed"], p["acceleration"], T0)
    offsets = np.array([p["axle_offset[0]"], p["axle_offset[1]"]])
    times = step_times(250)
    assert np.sum(times > motion.stop_time) > 100  # the stopped phase is tested
    fmu = np.array([np.add(offsets, motion.centroid(t)) for t in times])
    np.testing.assert_array_equal(np.array([kin.positions(t) for t in times]), fmu)
    np.testing.assert_array_equal(kin.positions_at(times), fmu)


def test_axle_positions_are_the_multibody_fmu_cores_to_the_bit_without_a_speed_profile():
    vehicle = load_scenario(braking(MULTIBODY)).cases[0].scenario.vehicles[0]
    kin = vehicle.kinematics(T0)
    p = MultibodyFmuParameters(
        **{k: vehicle.fmu_parameters()[k] for k in ("start_position", "speed", "acceleration")}
    )
    profile, offsets = p.profile(), np.asarray(vehicle.axle_offsets)
    times = step_times(250)
    # the multibody FMU's wheel_x: offsets + (start_position + profile.distance(t - t0))
    fmu = np.array([np.add(offsets, p.start_position + profile.distance(t - T0)) for t in times])
    np.testing.assert_array_equal(kin.positions_at(times), fmu)


@pytest.mark.parametrize("vehicle", [BUILTIN, MULTIBODY], ids=["vehicle", "multibody"])
def test_a_braking_run_records_the_wheel_positions_the_scenario_computes(vehicle):
    res = cosim.run(braking(vehicle))
    kin = load_scenario(braking(vehicle)).cases[0].scenario.vehicles[0].kinematics(T0)
    recorded = np.column_stack([res[f"car.wheel_x[{i}]"] for i in range(2)])
    assert recorded[-1, 0] == pytest.approx(2.0 + 6.25, rel=1e-12)  # stopped v²/2|a| = 6.25 m on
    np.testing.assert_array_equal(kin.positions_at(fmu_clock(res.time)), recorded)


def test_profile_time_to_travel_inverts_each_segment_in_closed_form():
    # 20 m/s for 0.5 s (10 m), then braking at 2 m/s²: stands at 10.5 s after 10 + 100 m
    kin = profile_kinematics(0.0, [0.0], 20.0, [[0.0, 0.0], [0.5, -2.0]], start_time=1.0)
    assert kin.max_distance == 110.0 and kin.stop_time == 11.5
    assert kin.time_to_travel(4.0) == 1.0 + 0.2
    # in the braking segment: 20 τ − τ² = 50 → τ = 10 − sqrt(50)
    assert kin.time_to_travel(60.0) == pytest.approx(1.5 + 10.0 - math.sqrt(50.0), rel=1e-15)
    assert math.isinf(kin.time_to_travel(110.0 + 1e-9)) and kin.time_to_travel(0.0) == 1.0
    for d in (4.0, 10.0, 37.0, 60.0, 109.9):  # the inverse of the core's distance
        tau = kin.time_to_travel(d) - 1.0
        assert SpeedProfile(20.0, ((0.0, 0.0), (0.5, -2.0))).distance(tau) == pytest.approx(d, rel=1e-13)
    # a stop and a restart: 10 m/s braking at 10 m/s² (5 m in 1 s), standing until 3 s, then +1 m/s²
    restart = profile_kinematics(0.0, [0.0], 10.0, [[0.0, -10.0], [3.0, 1.0]])
    assert restart.time_to_travel(5.0) == 1.0 and restart.time_to_travel(5.5) == pytest.approx(4.0, rel=1e-15)
    assert math.isinf(restart.stop_time) and math.isinf(restart.max_distance)
