"""The built vehicle FMU through FMPy: validation, initialisation, core agreement, rollback, instances."""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vbi_fmus.vehicle.vbi_vehicle import PathMotion, VehicleParameters, build_model, static_axle_loads

from cosim.build import build_fmu

TRUCK = {
    "n_axles": 3,
    "body_mass": 2.0e4,
    "body_pitch_inertia": 3.0e5,
    "axle_offset": [3.0, -1.0, -2.4],
    "suspension_stiffness": [6e5, 8e5, 8e5],
    "suspension_damping": [2e4, 3e4, 3e4],
    "wheel_mass": [400.0, 700.0, 0.0],
    "tyre_stiffness": [0.0, 3e6, 0.0],
    "tyre_damping": [0.0, 800.0, 0.0],
    "start_position": -20.0,
    "speed": 15.0,
}


@pytest.fixture(scope="module")
def fmu_path():
    return build_fmu("vehicle")


@pytest.fixture(scope="module")
def unpacked(fmu_path, tmp_path_factory):
    return read_model_description(str(fmu_path)), extract(
        str(fmu_path), str(tmp_path_factory.mktemp("vehicle"))
    )


class Vehicle:
    """One FMU instance with value references resolved by name."""

    def __init__(self, unpacked, name, settings, start_time=0.0):
        md, folder = unpacked
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=folder,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for key, value in settings.items():
            if isinstance(value, str):
                self.fmu.setString([self.vr[key]], [value])
            elif isinstance(value, int):
                self.fmu.setInteger([self.vr[key]], [value])
            elif isinstance(value, list):
                self.fmu.setReal([self.vr[f"{key}[{i}]"] for i in range(len(value))], value)
            else:
                self.fmu.setReal([self.vr[key]], [value])
        self.n = settings.get("n_axles", 2)
        self.time = start_time

    def refs(self, name):
        return [self.vr[f"{name}[{i}]"] for i in range(self.n)]

    def set_road(self, w, wdot=None):
        self.fmu.setReal(self.refs("road_w"), list(w))
        if wdot is not None:
            self.fmu.setReal(self.refs("road_wdot"), list(wdot))

    def get(self, name):
        return np.array(self.fmu.getReal(self.refs(name)))

    def outputs(self):
        body = ["body_z", "body_zdot", "body_zddot", "body_pitch", "body_pitch_rate", "body_pitch_acc"]
        return np.concatenate(
            [
                self.get("contact_force"),
                self.get("wheel_z"),
                self.get("wheel_x"),
                self.fmu.getReal([self.vr[b] for b in body]),
            ]
        )

    def step(self, h, w):
        self.set_road(w)
        self.fmu.doStep(self.time, h, noSetFMUStatePriorToCurrentPoint=False)
        self.time += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def road(i, n=3):
    return [0.01 * np.sin(0.04 * i - k) for k in range(n)]


def core_params(settings):
    """The core's parameters of `settings`. The per-axle names are listed here, not taken from
    vbi_vehicle's AXLE_FIELDS (duplicates pairs the two): the test maps them on its own."""
    n = settings["n_axles"]
    return VehicleParameters(
        body_mass=settings["body_mass"],
        body_pitch_inertia=settings["body_pitch_inertia"],
        **{
            k: tuple(settings[k][:n])
            for k in (
                "axle_offset",
                "suspension_stiffness",
                "suspension_damping",
                "wheel_mass",
                "tyre_stiffness",
                "tyre_damping",
            )
        },
    )


def test_fmpy_validate_is_clean(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_initialisation_outputs_follow_inputs(unpacked):
    v = Vehicle(unpacked, "init", TRUCK)
    loads = static_axle_loads(core_params(TRUCK))
    np.testing.assert_allclose(v.get("contact_force"), loads, rtol=1e-13)
    np.testing.assert_allclose(v.get("wheel_x"), np.array([-17.0, -21.0, -22.4]), rtol=1e-15)
    # A master iterating the initial loop changes the road under the wheels: outputs follow at once.
    core = build_model(core_params(TRUCK))
    for w in ([0.0, -0.004, 0.0], [0.001, -0.006, 0.002]):
        v.set_road(w)
        core.place(np.array(w), np.zeros(3))
        np.testing.assert_allclose(v.get("contact_force"), core.contact_force, rtol=1e-13)
        np.testing.assert_allclose(v.get("wheel_z"), core.wheel_z, rtol=1e-13)
    assert v.get("contact_force").sum() == pytest.approx(loads.sum(), rel=1e-13)
    v.fmu.exitInitializationMode()
    np.testing.assert_allclose(v.get("contact_force"), core.contact_force, rtol=1e-13)
    v.close()


def test_fmu_matches_core_and_kinematics(unpacked):
    v = Vehicle(unpacked, "match", TRUCK)
    v.fmu.exitInitializationMode()
    core = build_model(core_params(TRUCK))
    core.place(np.zeros(3), np.zeros(3))
    motion = PathMotion(-20.0, 15.0)
    h = 2e-3
    for i in range(1, 60):
        v.step(h, road(i))
        core.step(h, np.array(road(i)), None)
        np.testing.assert_array_equal(v.get("contact_force"), core.contact_force)
        np.testing.assert_array_equal(v.get("wheel_z"), core.wheel_z)
    np.testing.assert_allclose(
        v.get("wheel_x"), motion.centroid(v.time) + np.array(TRUCK["axle_offset"]), rtol=1e-15
    )
    v.close()


def test_rollback_is_bit_identical(unpacked):
    v = Vehicle(unpacked, "rollback", TRUCK)
    v.fmu.exitInitializationMode()
    h = 2e-3
    for i in range(1, 10):
        v.step(h, road(i))
    state = v.fmu.getFMUstate()
    t_saved = v.time

    def run():
        v.time = t_saved
        out = []
        for i in range(10, 30):
            v.step(h, road(i))
            out.append(v.outputs())
        return np.array(out)

    first = run()
    v.fmu.setFMUstate(state)
    second = run()
    v.fmu.setFMUstate(state)
    third = run()
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)

    # Serialise and restore into a second instance that was set up with default parameters:
    # the state carries the parameters, so it continues exactly as the first.
    blob = v.fmu.serializeFMUstate(state)
    other = Vehicle(unpacked, "restored", {"n_axles": 3})
    other.fmu.exitInitializationMode()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    v.fmu.freeFMUstate(state)
    out = []
    other.time = t_saved
    for i in range(10, 30):
        other.step(h, road(i))
        out.append(other.outputs())
    np.testing.assert_array_equal(np.array(out), first)
    v.close()
    other.close()


def test_instances_keep_their_own_parameters(unpacked):
    cars = [
        dict(
            TRUCK,
            n_axles=1,
            body_mass=1000.0 * (k + 1),
            axle_offset=[0.0],
            suspension_stiffness=[4e4],
            suspension_damping=[2e3],
            wheel_mass=[50.0],
            tyre_stiffness=[0.0],
            tyre_damping=[0.0],
            start_position=-10.0 * k,
        )
        for k in range(3)
    ]
    together = [Vehicle(unpacked, f"car{k}", s) for k, s in enumerate(cars)]
    for v in together:
        v.fmu.exitInitializationMode()
    h = 5e-3
    histories = [[] for _ in cars]
    for i in range(1, 40):
        for v, hist in zip(together, histories):
            v.step(h, road(i, 1))
            hist.append(v.outputs())
    for v in together:
        v.close()
    for k, s in enumerate(cars):
        alone = Vehicle(unpacked, f"alone{k}", s)
        alone.fmu.exitInitializationMode()
        out = []
        for i in range(1, 40):
            alone.step(h, road(i, 1))
            out.append(alone.outputs())
        alone.close()
        np.testing.assert_array_equal(np.array(out), np.array(histories[k]))
    assert histories[0][-1][0] != histories[1][-1][0]


def test_parameters_are_fixed_after_initialisation(unpacked):
    v = Vehicle(unpacked, "fixed", TRUCK)
    v.fmu.exitInitializationMode()
    v.fmu.setReal([v.vr["body_mass"]], [1.0])
    assert v.fmu.getReal([v.vr["body_mass"]]) == [TRUCK["body_mass"]]
    v.step(1e-3, road(1))
    v.close()


def test_invalid_parameters_give_nan_and_discard(unpacked):
    # No exception may escape an FMI call (it corrupts the pythonfmu instance), so invalid
    # parameters show as NaN outputs and a discarded step, and the instance can still be freed.
    v = Vehicle(unpacked, "invalid", dict(TRUCK, body_mass=-1.0))
    assert np.all(np.isnan(v.get("contact_force")))
    v.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        v.fmu.doStep(0.0, 1e-3)
    v.fmu.freeInstance()


def test_serialised_state_before_initialisation(unpacked):
    v = Vehicle(unpacked, "early", TRUCK)
    blob = v.fmu.serializeFMUstate(v.fmu.getFMUstate())
    other = Vehicle(unpacked, "early-copy", {"n_axles": 3})
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(other.get("contact_force"), v.get("contact_force"))
    other.fmu.exitInitializationMode()
    v.fmu.exitInitializationMode()
    v.step(1e-3, road(1))
    other.step(1e-3, road(1))
    np.testing.assert_array_equal(other.outputs(), v.outputs())
    v.close()
    other.close()


def test_wheel_positions_from_the_start_time_with_braking(unpacked):
    settings = dict(TRUCK, speed=10.0, acceleration=-50.0)  # stops after 0.2 s, 1 m further on
    v = Vehicle(unpacked, "brake", settings, start_time=2.0)
    offsets = np.array(TRUCK["axle_offset"])
    np.testing.assert_allclose(v.get("wheel_x"), -20.0 + offsets, rtol=1e-15)
    v.fmu.exitInitializationMode()
    motion = PathMotion(-20.0, 10.0, -50.0, start_time=2.0)
    for _i in range(1, 40):
        v.step(1e-2, [0.0, 0.0, 0.0])
        np.testing.assert_allclose(v.get("wheel_x"), motion.centroid(v.time) + offsets, rtol=1e-14)
    np.testing.assert_allclose(v.get("wheel_x"), -19.0 + offsets, rtol=1e-14)
    v.close()
