"""The multibody vehicle FMU in co-simulation: the paper's vehicle through it equals the builtin
vehicle on the same scenario; a 16-coach train (64 contacts) as one FMU converges at every step;
scenario errors name the key."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import cosim
from cosim.errors import ScenarioError
from cosim.scenario.loader import load_scenario

BASE = {
    "simulation": {"dt": 2e-3, "end": "last_axle_off_bridge", "free_vibration": 0.1},
    "bridge": {
        "parameters": {
            "span_length": [25.0],
            "EI": [8.323e9],
            "mass_per_length": [2303.0],
            "n_elements": 20,
            "damping_ratio": [0.02, 0.02],
        }
    },
    "track": {
        "approach_length": 30.0,
        "exit_length": 30.0,
        "irregularity": {"kind": "harmonic", "amplitude": 0.002, "wavelength": 5.0},
    },
    "coupling": {"acceleration": "aitken", "compatibility_tol": 1e-10},
    "output": {"plots": False},
}
TRUCK = dict(
    body_mass=2.0e4,
    body_pitch_inertia=1.6e5,
    suspension_stiffness=[1.6e6, 1.9e6],
    suspension_damping=[2.0e4, 3.0e4],
    wheel_mass=[600.0, 800.0],
)


def scenario(vehicle: dict) -> dict:
    doc = copy.deepcopy(BASE)
    doc["vehicle"] = [dict({"name": "car", "front_axle_start": -3.0, "speed": 25.0}, **vehicle)]
    return doc


def test_paper_vehicle_through_the_multibody_fmu_equals_the_builtin_vehicle():
    # both FMUs take the wheel rate by the backward difference (their default, shared code)
    old = cosim.run(
        scenario({"fmu": "builtin:vehicle", "axle_offsets": [2.8, -2.8], "parameters": dict(TRUCK)})
    )
    options = dict(TRUCK, axle_offsets=[2.8, -2.8])
    new = cosim.run(
        scenario(
            {
                "fmu": "builtin:multibody_vehicle",
                "description": {"library": "paper_vehicle", "options": options},
            }
        )
    )
    for column in (
        "bridge.midspan_displacement[0]",
        "bridge.midspan_acceleration[0]",
        "car.body_zddot",
        "car.force[0]",
        "car.force[1]",
    ):
        a, b = old[column], new[column]
        # the same discrete equations on both sides, converged to the coupling tolerances
        # (1e-10 m, 1e-4 N): differences are at that level, far below the responses
        assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max(), column
    assert new.summary["convergence"]["unconverged_steps"] == 0


def test_sixteen_coach_train_as_one_fmu_converges():
    doc = scenario(
        {
            "name": "train",
            "fmu": "builtin:multibody_vehicle",
            "speed": 40.0,
            "description": {"library": "train", "options": {"n_coaches": 16}},
        }
    )
    doc["vehicle"][0]["name"] = "train"
    doc["simulation"]["end_time"] = 1.0  # the first coaches on the bridge: enough to couple 64 contacts
    del doc["simulation"]["end"], doc["simulation"]["free_vibration"]
    doc["track"]["approach_length"] = 400.0
    doc["vehicle"][0]["front_axle_start"] = 0.0
    res = cosim.run(doc)
    conv = res.summary["convergence"]
    assert conv["unconverged_steps"] == 0 and conv["max_compatibility"] < 1e-10
    forces = np.column_stack([res[f"train.force[{i}]"] for i in range(64)])
    # at the start the train stands in static equilibrium on the rough approach: the wheel loads
    # redistribute, but their sum is the train's weight (vertical equilibrium of the whole block)
    d = 40_000.0 + 2 * 3_000.0 + 4 * 1_800.0
    assert forces[0].sum() == pytest.approx(16 * d * 9.81, rel=1e-6)
    assert "train.max_carbody_acceleration" in res


def test_multibody_scenario_errors_name_the_key():
    bad = scenario(
        {"fmu": "builtin:multibody_vehicle", "description": {"library": "coach", "options": {"mass": 1}}}
    )
    with pytest.raises(ScenarioError, match=r"vehicle\[0\]\.description"):
        load_scenario(bad)
    both = scenario(
        {"fmu": "builtin:multibody_vehicle", "axle_offsets": [0.0], "description": {"library": "coach"}}
    )
    with pytest.raises(ScenarioError, match="axle_offsets"):
        load_scenario(both)
    damping = scenario({"fmu": "builtin:multibody_vehicle", "description": {"library": "coach"}})
    damping["design"] = {"structural_damping": "steel"}
    with pytest.raises(ScenarioError, match="structural_damping"):
        load_scenario(damping)


def test_reverse_travel_equals_forward_travel_over_the_mirrored_bridge():
    """A coach crossing spans (20 m, 30 m) from the right equals it crossing (30 m, 20 m) from the
    left: span 1 of one is span 2 of the other (uniform mesh and a harmonic profile with a whole
    number of wavelengths on the bridge are mirror-symmetric)."""

    def doc(spans, direction):
        d = scenario(
            {
                "fmu": "builtin:multibody_vehicle",
                "speed": 30.0,
                "direction": direction,
                "description": {"library": "coach"},
            }
        )
        d["bridge"]["parameters"].update(span_length=spans, n_elements=20)
        d["vehicle"][0]["front_axle_start"] = -1.0
        return d

    reverse = cosim.run(doc([20.0, 30.0], "reverse"))
    mirrored = cosim.run(doc([30.0, 20.0], "forward"))
    for a, b in ((0, 1), (1, 0)):
        x = reverse[f"bridge.midspan_displacement[{a}]"]
        y = mirrored[f"bridge.midspan_displacement[{b}]"]
        assert np.abs(x - y).max() <= 1e-6 * np.abs(y).max()
    np.testing.assert_allclose(reverse["car.force[0]"], mirrored["car.force[0]"], rtol=1e-7)
    # and it is not the forward crossing of the same bridge
    forward = cosim.run(doc([20.0, 30.0], "forward"))
    x, y = forward["bridge.midspan_displacement[0]"], reverse["bridge.midspan_displacement[0]"]
    assert np.abs(x - y).max() > 1e-2 * np.abs(x).max()


def test_speed_profile_in_the_scenario_places_axles_as_the_fmu():
    """The scenario's kinematics under a speed profile (used for the reach checks, the static
    reference and the replay) follow the FMU's SpeedProfile arithmetic, and braking to a stop on
    the bridge is refused with end = last_axle_off_bridge."""
    from vbi_fmus.multibody_vehicle.vbi_multibody import SpeedProfile

    doc = scenario(
        {
            "fmu": "builtin:multibody_vehicle",
            "speed": 20.0,
            "speed_profile": [[0.0, 0.0], [0.5, -2.0]],
            "description": {"library": "tractor_semitrailer"},
        }
    )
    s = load_scenario(doc).cases[0].scenario
    kin = s.vehicles[0].kinematics(0.0)
    profile = SpeedProfile(20.0, ((0.0, 0.0), (0.5, -2.0)))
    for t in (0.0, 0.3, 1.0, 2.0):
        np.testing.assert_allclose(
            kin.positions(t),
            -3.0 + profile.distance(t) + np.array(s.vehicles[0].axle_offsets) - s.vehicles[0].axle_offsets[0],
            rtol=1e-12,
        )
    t_front = kin.time_axle_at(0, 0.0)
    assert profile.distance(t_front) == pytest.approx(3.0, rel=1e-9)
    stop = scenario(
        {
            "fmu": "builtin:multibody_vehicle",
            "speed": 10.0,
            "speed_profile": [[0.0, -4.0]],
            "description": {"library": "tractor_semitrailer"},
        }
    )
    with pytest.raises(ScenarioError, match="stops on the bridge"):
        load_scenario(stop)


def test_paper_vehicle_per_axle_options_are_one_per_axle_or_one_for_all():
    options = dict(TRUCK, axle_offsets=[2.8, -2.8], suspension_stiffness=[1.6e6, 1.9e6, 2e6])
    with pytest.raises(
        ScenarioError, match=r"options\.suspension_stiffness: expected one entry per axle \(2"
    ):
        load_scenario(
            scenario(
                {
                    "fmu": "builtin:multibody_vehicle",
                    "description": {"library": "paper_vehicle", "options": options},
                }
            )
        )
    one = dict(options, suspension_stiffness=[1.6e6])
    axles = (
        load_scenario(
            scenario(
                {
                    "fmu": "builtin:multibody_vehicle",
                    "description": {"library": "paper_vehicle", "options": one},
                }
            )
        )
        .cases[0]
        .scenario.vehicles[0]
        .vehicle_description()
        .axles
    )
    assert [a.stiffness for a in axles] == [1.6e6, 1.6e6]
