"""The vehicle's per-step fast paths against the steps they replace, bit for bit, over crossings
where wheels lift off and land again:

- `AffineStep.try_step` (commits only compressive forces) against the step it replaced: save the
  state, take the affine step, restore it if a force pulls, then the contact step;
- `ndarray.dot(..., out=)` against `@` on the identified maps (the same dgemv);
- `all_in_contact`, kept beside `in_contact`, against `in_contact.all()`, and snapshots that no
  later step changes (in_contact is kept by reference now);
- the vehicle FMU's one-gather publishing against the core's outputs published by hand
  (contact_z = wheel_z in contact, road_w airborne) for the car, the moving mass and force.
"""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from vbi_fmus.multibody_vehicle.vbi_multibody.library import coach
from vbi_fmus.multibody_vehicle.vbi_multibody.model import MultibodyModel
from vbi_fmus.vehicle.vbi_vehicle import AffineStep, PathMotion, VehicleParameters, build_model
from vbi_fmus.vehicle.vbi_vehicle.road import backward_second_derivative_weights

from cosim.build import build_fmu

H = 1e-3
CAR = dict(  # the Example 2 car, unilateral (the default), damped, with wheel masses on one axle
    body_mass=53444.0,
    body_pitch_inertia=3.2017e6,
    axle_offset=(7.74, -7.74),
    suspension_stiffness=(1.2125e7, 1.2125e7),
    suspension_damping=(2e4, 2e4),
    wheel_mass=(0.0, 800.0),
)
CASES = {
    "car": CAR,
    "car with a tyre": dict(CAR, tyre_stiffness=(0.0, 4e6), tyre_damping=(0.0, 1e3)),
    "one axle": dict(
        body_mass=2e4,
        body_pitch_inertia=0.0,
        axle_offset=(0.0,),
        suspension_stiffness=(8e5,),
        suspension_damping=(1e4,),
        wheel_mass=(300.0,),
    ),
    "four axles": dict(
        body_mass=4e4,
        body_pitch_inertia=2e6,
        axle_offset=(9.0, 6.5, -6.5, -9.0),
        suspension_stiffness=(1e6,) * 4,
        suspension_damping=(2e4,) * 4,
        wheel_mass=(500.0,) * 4,
    ),
}


def bump_road(k: int, n: int) -> np.ndarray:
    """A smooth road with a 4 cm drop and a 4 cm step up that each wheel meets in turn: the
    drop is faster than gravity can follow (lift-off), the step up lands the wheel."""
    t = k * H - 0.015 * np.arange(n)
    w = 2e-3 * np.sin(9.0 * t)
    w -= 0.04 * ((t > 0.05) & (t < 0.12))
    return w


def step_as_before(model, h, w, wdot):
    """MovingVehicle.step as it was: a saved state around the affine step, restored if a force
    pulls, then the contact step."""
    if model.road.start_pending:
        model._restart(h, w)
    if model._contact is None:
        model._affine.step(h, w, wdot)
        return
    if model._linear_law and model.in_contact.all():
        saved = model.get_state()
        model._affine.step(h, w, wdot)
        if model.contact_force.min() >= 0.0:
            return
        model.set_state(saved)
    model._contact_step(h, w, wdot)


@pytest.mark.parametrize("name", CASES)
def test_try_step_is_the_step_it_replaced(name):
    p = VehicleParameters(**CASES[name])
    n = p.n_axles
    new, old = build_model(p), build_model(p)
    for model in (new, old):
        model.place(np.zeros(n), np.zeros(n))
        model._affine = AffineStep(model)
    airborne = landed = 0
    previous = True
    for k in range(1, 400):
        w = bump_road(k, n)
        new.step(H, w, None)
        step_as_before(old, H, w, None)
        assert np.array_equal(new._buffer, old._buffer), k
        assert np.array_equal(new.in_contact, old.in_contact) and new.road._steps == old.road._steps
        assert new.all_in_contact == bool(new.in_contact.all())
        airborne += not new.all_in_contact
        landed += bool(new.all_in_contact and not previous)
        previous = new.all_in_contact
    assert airborne > 10 and landed >= 1  # the crossing did lift the wheels and land them


def test_a_refused_try_step_changes_nothing():
    model = build_model(VehicleParameters(**CAR))
    model.place(np.zeros(2), np.zeros(2))
    affine = model._affine = AffineStep(model)
    assert affine.try_step(H, np.array([0.0, 1e-4]), None, True)
    buffer, steps = model._buffer.copy(), model.road._steps
    assert not affine.try_step(H, np.array([-0.05, 0.0]), None, True)  # the front wheel would pull
    assert np.array_equal(model._buffer, buffer) and model.road._steps == steps


def test_dot_with_out_is_the_product_of_at():
    """The identified maps of every case, times states of every scale: the same bits."""
    rng = np.random.default_rng(3)
    for name, fields in CASES.items():
        model = build_model(VehicleParameters(**fields))
        model.place(np.zeros(model.params.n_axles), np.zeros(model.params.n_axles))
        affine = AffineStep(model)
        for matrix in affine._identify(H):
            for _ in range(50):
                x = rng.normal(size=matrix.shape[1]) * 10.0 ** rng.integers(-12, 6, size=matrix.shape[1])
                out = np.empty(matrix.shape[0])
                matrix.dot(x, out=out)
                assert np.array_equal(out.view(np.int64), (matrix @ x).view(np.int64)), name


def test_multibody_contact_flag_and_snapshots():
    """A coach (4 axles, multibody core) over the bump: all_in_contact is in_contact.all() after
    every step and restore, and a snapshot's contact states never change afterwards."""
    model = MultibodyModel(coach())
    n = len(model.in_contact)
    model.place(np.zeros(n), np.zeros(n))
    snapshots = []
    airborne = 0
    for k in range(1, 300):
        model.step(H, bump_road(k, n), None)
        assert model.all_in_contact == bool(model.in_contact.all())
        airborne += not model.all_in_contact
        if k % 25 == 0:
            state = model.get_state()
            snapshots.append((state, state[3].copy()))
    assert airborne > 0
    for state, touch in snapshots:
        assert np.array_equal(state[3], touch)  # not written in place by a later step
        model.set_state(state)
        assert model.all_in_contact == bool(model.in_contact.all())
        assert np.array_equal(model.in_contact, touch)


# the FMU: its published outputs against the core's, published by hand


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    path = build_fmu("vehicle")
    return read_model_description(str(path)), extract(str(path), str(tmp_path_factory.mktemp("fast")))


FMU_CASES = {
    "car, unilateral": dict(CAR, model="moving_vehicle"),
    "car, bilateral": dict(CAR, model="moving_vehicle", contact="bilateral"),
    "one axle": dict(CASES["one axle"], model="moving_vehicle"),
    "moving mass": dict(CAR, model="moving_mass"),
    "moving force": dict(CAR, model="moving_force"),
}
BODY = ("body_z", "body_zdot", "body_zddot", "body_pitch", "body_pitch_rate", "body_pitch_acc")


@pytest.mark.parametrize("name", FMU_CASES)
def test_fmu_publishes_what_the_core_computes(unpacked, name):
    md, folder = unpacked
    fields = FMU_CASES[name]
    n = len(fields["axle_offset"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name.replace(" ", "_").replace(",", ""))  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["n_axles"]], [n])
    for key, value in fields.items():
        if isinstance(value, str):
            fmu.setString([vr[key]], [value])
        elif isinstance(value, tuple):
            fmu.setReal([vr[f"{key}[{i}]"] for i in range(n)], list(value))
        else:
            fmu.setReal([vr[key]], [value])
    speed, start = 20.0, -10.0
    fmu.setReal([vr["speed"], vr["start_position"]], [speed, start])
    fmu.exitInitializationMode()
    core = build_model(VehicleParameters(**{k: v for k, v in fields.items()}))
    core.place(np.zeros(n), np.zeros(n))
    motion = PathMotion(start, speed)
    refs = {name: [vr[f"{name}[{i}]"] for i in range(n)] for name in
            ("road_w", "contact_force", "wheel_z", "contact_z", "in_contact", "wheel_x")}  # fmt: skip
    body = [vr[b] for b in BODY]
    airborne = 0
    for k in range(1, 300):
        w = bump_road(k, n)
        state = fmu.getFMUstate()  # as an iterating master: a first try, restored, then the step
        fmu.setReal(refs["road_w"], (w + 1e-3).tolist())
        fmu.doStep(currentCommunicationPoint=(k - 1) * H, communicationStepSize=H,
                   noSetFMUStatePriorToCurrentPoint=False)  # fmt: skip
        fmu.setFMUstate(state)
        fmu.freeFMUstate(state)
        fmu.setReal(refs["road_w"], w.tolist())
        fmu.doStep(currentCommunicationPoint=(k - 1) * H, communicationStepSize=H,
                   noSetFMUStatePriorToCurrentPoint=False)  # fmt: skip
        core.step(H, w, None)
        touch = np.asarray(core.in_contact, dtype=bool)
        airborne += not touch.all()
        z = np.asarray(core.wheel_z)
        expected = {
            "contact_force": np.asarray(core.contact_force),
            "wheel_z": z,
            "contact_z": np.where(touch, z, w),
            "in_contact": touch.astype(float),
            "wheel_x": np.asarray(fields["axle_offset"])
            + motion.centroid((k - 1) * H + H),  # the FMU time: t + h
        }
        for key, values in expected.items():
            assert np.array_equal(fmu.getReal(refs[key]), values), (key, k)
        assert np.array_equal(fmu.getReal(body), np.asarray(core.body, dtype=float)), k
    if fields.get("contact", "unilateral") == "unilateral" and fields["model"] != "moving_force":
        assert airborne > 0
    fmu.terminate()
    fmu.freeInstance()


def test_road_weights_dot_is_the_product_of_at():
    """RoadSequence.advance: the w'' weights (a view c[1:]) times the history rows of a (5, n)
    block, by `dot` as by `@`, for every axle count up to a long train."""
    rng = np.random.default_rng(4)
    for n in (1, 2, 3, 4, 7, 16, 40, 80, 128):
        for h1, h2, h3 in ((1e-3, 1e-3, 1e-3), (5e-4, 1e-3, 1e-3), (1e-4, 3e-4, 2e-4)):
            c_rest = backward_second_derivative_weights(h1, h2, h3)[1:]
            data = rng.normal(size=(5, n)) * 10.0 ** rng.integers(-9, 0, size=(5, n))
            history = data[:3]
            assert np.array_equal(c_rest.dot(history).view(np.int64), (c_rest @ history).view(np.int64))
