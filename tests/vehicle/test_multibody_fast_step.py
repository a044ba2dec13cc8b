"""The multibody vehicle's buffered step against the step it replaced, bit for bit:

- `MultibodyModel.step` (products into buffers, a snapshot buffer undone when a force would pull)
  against `reference_step` (plain `@` products, get_state/set_state around the linear step) over
  a road whose drop lifts wheels off and whose step up lands them, with master-like rollbacks
  (a trial step restored) and a state pickled mid-run and restored into a fresh model;
- `RowProduct.into` / `columns_into` against `A @ x` / `A @ X` on the model's own matrices;
- the FMU's one-gather publishing against the core's outputs (every contact and body output).
"""

import pickle

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from vbi_fmus.multibody_vehicle.vbi_multibody import build_model, library
from vbi_fmus.multibody_vehicle.vbi_multibody.products import RowProduct

from cosim.build import build_fmu

H = 1e-3
CASES = {
    "coach": (library.coach(), "unilateral"),
    "20-coach train": (library.train(20), "unilateral"),
    "20-coach train, bilateral": (library.train(20), "bilateral"),
    "tractor-semitrailer (tyres)": (library.tractor_semitrailer(), "unilateral"),
    "articulated train (joints)": (library.articulated_train(5), "unilateral"),
}


def drop_road(k: int, x: np.ndarray) -> np.ndarray:
    """A 1 cm ripple with a 4 cm drop 5 m long, met by each axle in turn at 20 m/s: the drop is
    faster than gravity can follow (lift-off), its far edge lands the wheel; between, every wheel
    is in contact and the linear step runs."""
    s = 20.0 * k * H - (x.max() - x)  # path position of each axle after the front one
    w = 1e-2 * np.sin(0.7 * s)
    w -= 0.04 * ((s > 3.0) & (s < 8.0))
    return w


def outputs(model) -> np.ndarray:
    """Everything a step leaves behind, as one float vector (compared as bits)."""
    return np.concatenate(
        (
            model._dofs.ravel(),
            model.road._data.ravel(),
            model.contact_force,
            model.wheel_z,
            model.body_motion().ravel(),
            [model.max_carbody_acceleration],
            model.in_contact.astype(float),
            np.array(model.road._steps or (np.nan, np.nan)),
        )
    )


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("name", CASES)
def test_step_is_the_reference_step(name):
    description, contact = CASES[name]
    x = np.asarray(description.axle_offsets)
    n = len(x)
    fast, plain = build_model(description, contact=contact), build_model(description, contact=contact)
    for model in (fast, plain):
        model.place(np.zeros(n), np.zeros(n))
    airborne = landed = refused = 0
    for k in range(1, 700):
        w = drop_road(k, x)
        if k % 5 == 0:  # as an iterating master: a trial step with other inputs, restored
            for model, step in ((fast, fast.step), (plain, plain.reference_step)):
                state = model.get_state()
                step(H, w + 3e-3, None)
                model.set_state(state)
        if k == 350:  # a state serialised and restored into a fresh model: the rest is the same
            state = pickle.loads(pickle.dumps(fast.get_state()))
            fast = build_model(description, contact=contact)
            fast.set_state(state)
        before = fast.all_in_contact
        fast.step(H, w, None)
        plain.reference_step(H, w, None)
        assert same_bits(outputs(fast), outputs(plain)), k
        assert fast.all_in_contact == bool(fast.in_contact.all())
        airborne += not fast.all_in_contact
        landed += fast.all_in_contact and not before
        refused += before and not fast.all_in_contact  # the linear step undone: a force would pull
    if contact == "unilateral":
        assert airborne > 20 and landed >= 1 and refused >= 1, (airborne, landed, refused)
    else:
        assert airborne == 0


def test_products_into_buffers_are_the_products():
    """The model's step, reaction, carbody and body matrices (dense for a coach, CSR for a train)
    times states of every scale: `into` and `columns_into` give the bits of `@`."""
    rng = np.random.default_rng(7)
    for description in (library.coach(), library.train(20), library.tractor_semitrailer()):
        model = build_model(description)
        n = description.n_axles
        model.place(np.zeros(n), np.zeros(n))
        Phi, _ = model.step_matrices(H)
        for A in (Phi, model._reaction_rows, model._carbody_rows):
            product = RowProduct(A)
            out = np.empty(A.shape[0])
            for _ in range(20):
                v = rng.normal(size=A.shape[1]) * 10.0 ** rng.integers(-12, 4, size=A.shape[1])
                if isinstance(A, np.ndarray):
                    assert same_bits(A.dot(v, out=np.empty(A.shape[0])), A @ v)
                assert same_bits(product.into(v, out), A @ v)
        body = RowProduct(model._body_rows)
        flat, Y = np.empty(3 * model._dofs.shape[1]), np.empty((model._body_rows.shape[0], 3))
        for _ in range(20):
            X = rng.normal(size=model._dofs.shape) * 10.0 ** rng.integers(-12, 4, size=model._dofs.shape)
            assert same_bits(body.columns_into(X.T, flat, Y), np.asarray(model._body_rows @ X.T))


# the FMU: one gather from the model's state buffer against the core's outputs


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    path = build_fmu("multibody_vehicle")
    return read_model_description(str(path)), extract(str(path), str(tmp_path_factory.mktemp("mbfast")))


@pytest.mark.parametrize("name", ["coach", "20-coach train", "tractor-semitrailer (tyres)"])
def test_fmu_publishes_what_the_core_computes(unpacked, name):
    md, folder = unpacked
    description, contact = CASES[name]
    x = np.asarray(description.axle_offsets)
    n, nb = len(x), len(description.bodies)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name.split(" ")[0].replace("-", "_"))  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setString([vr["description"], vr["contact"]], [description.to_json(), contact])
    start, speed = -10.0, 20.0
    fmu.setReal([vr["start_position"], vr["speed"]], [start, speed])
    fmu.exitInitializationMode()
    core = build_model(description, contact=contact)
    core.place(np.zeros(n), np.zeros(n))
    refs = {key: [vr[f"{key}[{i}]"] for i in range(n)] for key in
            ("road_w", "contact_force", "wheel_z", "contact_z", "in_contact", "wheel_x")}  # fmt: skip
    refs["bodies_z"] = [vr[f"bodies_z[{j}]"] for j in range(nb)]
    refs["bodies_zddot"] = [vr[f"bodies_zddot[{j}]"] for j in range(nb)]
    body = [
        vr[b]
        for b in ("body_z", "body_zdot", "body_zddot", "body_pitch", "body_pitch_rate", "body_pitch_acc")
    ]
    first = int(np.flatnonzero(core.carbody)[0])
    airborne = 0
    for k in range(1, 500):
        w = drop_road(k, x)
        state = fmu.getFMUstate()  # a first try, restored, then the step
        fmu.setReal(refs["road_w"], (w + 3e-3).tolist())
        fmu.doStep(currentCommunicationPoint=(k - 1) * H, communicationStepSize=H,
                   noSetFMUStatePriorToCurrentPoint=False)  # fmt: skip
        fmu.setFMUstate(state)
        fmu.freeFMUstate(state)
        fmu.setReal(refs["road_w"], w.tolist())
        fmu.doStep(currentCommunicationPoint=(k - 1) * H, communicationStepSize=H,
                   noSetFMUStatePriorToCurrentPoint=False)  # fmt: skip
        core.reference_step(H, w, None)
        touch = core.in_contact
        airborne += not touch.all()
        motion = core.body_motion()
        expected = {
            "contact_force": core.contact_force,
            "wheel_z": core.wheel_z,
            "contact_z": np.where(touch, core.wheel_z, w),
            "in_contact": touch.astype(float),
            "wheel_x": x + (start + speed * ((k - 1) * H + H)),  # the FMU time: t + h
            "bodies_z": motion[0],
            "bodies_zddot": motion[2],
        }
        for key, values in expected.items():
            assert same_bits(np.array(fmu.getReal(refs[key])), np.asarray(values, dtype=float)), (key, k)
        assert same_bits(np.array(fmu.getReal(body)), motion[:, first]), k
        peak = fmu.getReal([vr["max_carbody_acceleration"]])[0]
        assert peak == core.max_carbody_acceleration, k
    assert airborne > 5  # wheels lifted off (the truck's tyres hold most of the drop)
    fmu.terminate()
    fmu.freeInstance()
