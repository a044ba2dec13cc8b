"""The built bridge FMU driven through FMPy: model description, agreement with the numpy core,
initialisation, rollback (get/set/serialise FMU state) and several instances in one process."""

import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

from cosim.build import build_fmu
from cosim.fmi_adapters import LogSink, fmi2_callbacks

INTERFACE = Path(__file__).resolve().parents[2] / "docs" / "interface.md"
SPEED, P, H = 27.78, 1.0e5, 1e-3
L_HALF = 12.5  # mid-span of the default 25 m bridge


@pytest.fixture(scope="module")
def fmu_path():
    return build_fmu("bridge")


@pytest.fixture(scope="module")
def unpacked(fmu_path, tmp_path_factory):
    description = read_model_description(fmu_path)
    return description, extract(fmu_path, unzipdir=tmp_path_factory.mktemp("bridge_fmu"))


class Bridge:
    """A started FMU instance with value references looked up by name; log messages collected."""

    def __init__(self, unpacked, name="bridge", **parameters):
        description, folder = unpacked
        self.vr = {v.name: v.valueReference for v in description.modelVariables}
        self.fmu = FMU2Slave(
            guid=description.guid,
            unzipDirectory=folder,
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        # the master's callbacks: one process-long logger behind FMPy's one native proxy target (a
        # per-instance logger there dangles once its instance is gone: a segfault in the next FMU
        # to log, in whichever test runs next)
        self.messages = LogSink()
        self.callbacks = fmi2_callbacks(self.messages, formats=False)  # pythonfmu passes raw text
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**parameters)
        self.time = 0.0

    def set(self, **values):
        for name, value in values.items():
            names = (
                [f"{name}[{i}]" for i in range(len(value))] if isinstance(value, (tuple, list)) else [name]
            )
            items = value if isinstance(value, (tuple, list)) else [value]
            refs = [self.vr[n] for n in names]
            if isinstance(items[0], str):
                self.fmu.setString(refs, list(items))
            elif isinstance(items[0], int):
                self.fmu.setInteger(refs, list(items))
            else:
                self.fmu.setReal(refs, [float(v) for v in items])

    def get(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def start(self, x=(0.0,), force=(P,)):
        self.fmu.enterInitializationMode()
        self.set(contact_x=list(x), contact_force=list(force))
        self.fmu.exitInitializationMode()

    def step(self, x, force):
        self.set(contact_x=list(x), contact_force=list(force))
        self.fmu.doStep(self.time, H, noSetFMUStatePriorToCurrentPoint=False)
        self.time += H
        return self.outputs()

    def outputs(self):
        names = [
            "contact_w[0]",
            "contact_wdot[0]",
            "midspan_displacement[0]",
            "midspan_velocity[0]",
            "midspan_acceleration[0]",
            "midspan_moment[0]",
            "max_midspan_displacement[0]",
        ]
        return self.get(*names)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def crossing(bridge, k):
    """Inputs of step k of one force crossing at constant speed."""
    return bridge.step([SPEED * k * H], [P])


def test_fmpy_validation_is_clean(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_variables_are_those_of_the_interface(unpacked):
    """Every variable of the bridge table in docs/interface.md exists with its causality."""
    description, _ = unpacked
    by_name = {v.name: v for v in description.modelVariables}
    text = INTERFACE.read_text().split("## Bridge FMU")[1].split("## Vehicle FMU")[0]
    sizes = {"[s]": 5, "[i]": 128, "[j]": 8, "[k]": 16, "[p]": 101}
    checked = 0
    for first, second in re.findall(r"^\| (`[^|]+`) \| ([a-z]+)", text, re.M):
        for name in re.findall(r"`([^`]+)`", first):
            stem, index = re.match(r"([A-Za-z_0-9]+)(\[.\])?$", name).groups()
            names = [f"{stem}[{k}]" for k in range(sizes[index])] if index in sizes else [name]
            for full in names:
                assert full in by_name, full
                assert by_name[full].causality == second, full
                checked += 1
    assert checked == len(by_name)  # and nothing else
    assert by_name["contact_force[0]"].unit == "N" and by_name["EI[0]"].unit == "N.m2"
    assert description.coSimulation.canGetAndSetFMUstate and description.coSimulation.canSerializeFMUstate


def test_fmu_reproduces_the_numpy_core(unpacked):
    """Same code, same inputs: the FMU's outputs equal the core model's to the last bit."""
    bridge = Bridge(unpacked, n_contacts=1)
    bridge.start()
    core = BridgeParameters(n_contacts=1).build()
    core.initialize(np.array([0.0]), np.array([P]))
    for k in range(1, 200):
        fmu_out = crossing(bridge, k)
        out = core.step(H, np.array([SPEED * k * H]), np.array([P]))
        expected = [
            out.contact_w[0],
            out.contact_wdot[0],
            out.midspan_displacement[0],
            out.midspan_velocity[0],
            out.midspan_acceleration[0],
            out.midspan_moment[0],
            core.max_displacement[0],
        ]
        assert np.array_equal(fmu_out, expected)
    bridge.close()


def test_outputs_in_initialisation_mode_follow_the_inputs(unpacked):
    """With initial_state = "static" the master may iterate force ↔ w before exitInitializationMode."""
    bridge = Bridge(unpacked, initial_state="static", n_contacts=1, ballast="constant")
    bridge.fmu.enterInitializationMode()
    bridge.set(contact_x=[L_HALF], contact_force=[P])
    first = bridge.get("contact_w[0]")[0]
    bridge.set(contact_force=[2 * P])
    second = bridge.get("contact_w[0]")[0]
    bridge.fmu.exitInitializationMode()
    assert first < 0 and second == pytest.approx(2 * first, rel=1e-12)  # linear, static
    assert bridge.get("midspan_displacement[0]")[0] == pytest.approx(
        -2 * P * 25.0**3 / (48 * 2.87e9 * 2.9), rel=1e-3
    )
    bridge.close()


def test_parameters_in_any_order(unpacked):
    bridge = Bridge(unpacked, initial_state="static")
    bridge.set(span_length=[30.0, 20.0], n_elements=40, n_spans=2, n_contacts=1)
    bridge.start(x=[15.0], force=[P])
    crossing(bridge, 1)
    assert bridge.get("midspan_displacement[1]")[0] > 0  # the load on span 1 lifts span 2
    bridge.close()


ERROR = "[Error] "  # how the master's log lines mark fmi2Error


def errors(bridge):
    return [line.removeprefix(ERROR) for line in bridge.messages if line.startswith(ERROR)]


@pytest.mark.parametrize("parameter", [{"n_elements": 40}, {"EI": [1.0]}, {"irregularity": "harmonic"}])
def test_parameters_are_fixed_after_initialisation(unpacked, parameter):
    """A set after initialisation is refused with a logged error and ignored (no exception may
    leave a pythonfmu call, docs/interface.md); the instance keeps working."""
    bridge = Bridge(unpacked, n_contacts=1)
    bridge.start()
    before = crossing(bridge, 1)
    bridge.set(**parameter)
    assert any("cannot be set after initialisation" in m for m in errors(bridge))
    reference = Bridge(unpacked, name="reference", n_contacts=1)
    reference.start()
    crossing(reference, 1)
    assert np.array_equal(crossing(bridge, 2), crossing(reference, 2))
    assert before[2] != 0
    bridge.close()
    reference.close()


def test_invalid_parameters_give_nan_outputs_and_discarded_steps(unpacked):
    bridge = Bridge(unpacked, n_elements=7)
    bridge.start()
    assert any("n_elements must be even" in m for m in errors(bridge))
    assert np.isnan(bridge.get("midspan_displacement[0]")[0])
    with pytest.raises(FMICallException, match="fmi2Discard|status 2"):
        bridge.fmu.doStep(0.0, H)
    bridge.close()  # still a sound instance


def test_non_finite_inputs_discard_the_step_and_leave_the_state(unpacked):
    bridge = Bridge(unpacked, n_contacts=1)
    bridge.start()
    crossing(bridge, 1)
    state = bridge.fmu.getFMUstate()
    expected = crossing(bridge, 2)
    bridge.fmu.setFMUstate(state)
    bridge.time = H
    bridge.set(contact_force=[float("nan")])
    with pytest.raises(FMICallException):
        bridge.fmu.doStep(bridge.time, H, noSetFMUStatePriorToCurrentPoint=False)
    bridge.fmu.setFMUstate(state)
    assert np.array_equal(crossing(bridge, 2), expected)
    bridge.close()


def test_rollback_is_bit_identical(unpacked):
    bridge = Bridge(unpacked, n_contacts=1, damping_ratio=[0.02, 0.02])
    bridge.start()
    for k in range(1, 50):
        crossing(bridge, k)
    state = bridge.fmu.getFMUstate()
    time = bridge.time
    first = [crossing(bridge, k) for k in range(50, 55)]
    for _ in range(2):  # restoring twice gives the same continuation
        bridge.fmu.setFMUstate(state)
        bridge.time = time
        assert np.array_equal([crossing(bridge, k) for k in range(50, 55)], first)
    # an iteration with other inputs in between does not leak into the restored state
    bridge.fmu.setFMUstate(state)
    bridge.time = time
    bridge.step([SPEED * 50 * H], [2 * P])
    bridge.fmu.setFMUstate(state)
    bridge.time = time
    assert np.array_equal(crossing(bridge, 50), first[0])
    bridge.fmu.freeFMUstate(state)
    bridge.close()


def test_serialised_state_continues_in_a_second_instance(unpacked):
    one = Bridge(unpacked, name="one", n_contacts=1, irregularity="harmonic", ballast="constant")
    one.start()
    for k in range(1, 30):
        crossing(one, k)
    data = one.fmu.serializeFMUstate(one.fmu.getFMUstate())
    expected = [crossing(one, k) for k in range(30, 35)]
    two = Bridge(unpacked, name="two")  # default parameters: the state carries its own
    two.fmu.enterInitializationMode()
    two.fmu.exitInitializationMode()
    two.fmu.setFMUstate(two.fmu.deSerializeFMUstate(data))
    two.time = 29 * H
    assert np.array_equal([crossing(two, k) for k in range(30, 35)], expected)
    one.close()
    two.close()


def test_two_instances_in_one_process_are_independent(unpacked):
    soft = Bridge(unpacked, name="soft", n_contacts=1)
    stiff = Bridge(unpacked, name="stiff", n_contacts=1, EI=[2 * 2.87e9 * 2.9])
    soft.start()
    stiff.start()
    for k in range(1, 300):
        a, b = crossing(soft, k), crossing(stiff, k)
    alone = Bridge(unpacked, name="alone", n_contacts=1)
    alone.start()
    for k in range(1, 300):
        c = crossing(alone, k)
    assert np.array_equal(a, c)
    assert abs(b[2]) < 0.7 * abs(a[2])  # stiffer bridge, smaller deflection
    for bridge in (soft, stiff, alone):
        bridge.close()


def test_unused_contacts_stay_zero(unpacked):
    bridge = Bridge(unpacked, n_contacts=2)
    bridge.start(x=[5.0, 10.0, 12.0], force=[P, P, 1e9])  # contact 2 is not used
    out = bridge.step([5.0, 10.0, 12.0], [P, P, 1e9])
    assert bridge.get("contact_w[2]")[0] == 0.0
    assert out[2] == pytest.approx(bridge.get("midspan_displacement[0]")[0])
    assert -1e-2 < out[2] < 0  # two 100 kN forces only
    bridge.close()


def test_sensors_reactions_and_envelope_reproduce_the_core(unpacked):
    """Supports, sensors, reactions and the envelope through the FMU equal the core's to the bit."""
    supports = dict(
        n_supports=3,
        support_x=[0.0, 15.0, 25.0] + [0.0] * 5,
        support_kind=["fixed", "elastic", "pinned"] + ["pinned"] * 5,
        support_kv=[0.0, 5e7] + [0.0] * 6,
        support_kr=[0.0] * 8,
    )
    response = dict(n_sensors=2, sensor_x=[5.0, 20.3] + [0.0] * 14, support_reactions=1, n_envelope=6)
    bridge = Bridge(unpacked, n_contacts=1, **supports, **response)
    bridge.start()
    core = BridgeParameters(
        n_contacts=1,
        **{k: tuple(v) if isinstance(v, list) else v for k, v in {**supports, **response}.items()},
    ).build()
    core.initialize(np.array([0.0]), np.array([P]))
    names = (
        [
            f"sensor_{q}[{k}]"
            for q in ("displacement", "velocity", "acceleration", "moment", "shear")
            for k in range(2)
        ]
        + [f"support_reaction[{j}]" for j in range(3)]
        + [
            f"envelope_{q}[{j}]"
            for q in ("max_displacement", "min_displacement", "max_moment", "min_moment")
            for j in range(6)
        ]
    )
    assert np.array_equal(bridge.get(*[f"envelope_x[{j}]" for j in range(6)]), np.linspace(0, 25, 6))
    for k in range(1, 100):
        crossing(bridge, k)
        core.step(H, np.array([SPEED * k * H]), np.array([P]))
        r = core.response
        expected = np.concatenate((r.sensors.ravel(), r.reactions, r.envelope.ravel()))
        assert np.array_equal(bridge.get(*names), expected)
    assert np.all(bridge.get("support_reaction[3]", "sensor_moment[2]", "envelope_x[6]") == 0.0)
    bridge.close()


def test_rollback_with_many_contacts_is_bit_identical(unpacked):
    """100 contacts with sensors, reactions and envelope: getFMUstate/setFMUstate and a serialised
    state continue bit for bit (the state is the Real vector and the model's flat state vector)."""
    n = 100
    parameters = dict(
        n_contacts=n,
        n_spans=3,
        span_length=[30.0] * 5,
        n_elements=60,
        damping_ratio=[0.02, 0.02],
        irregularity="harmonic",
        ballast="constant",
        support_reactions=1,
        n_sensors=2,
        sensor_x=[10.0, 45.0] + [0.0] * 14,
        n_envelope=5,
    )
    names = [f"{q}[{i}]" for q in ("contact_w", "contact_wdot") for i in range(n)]
    names += [f"{q}[{s}]" for q in ("midspan_displacement", "max_midspan_moment") for s in range(3)]
    names += [f"support_reaction[{j}]" for j in range(4)] + ["envelope_max_moment[2]", "sensor_shear[1]"]

    def step(bridge, k, scale=1.0):
        x = 1.0 + 0.8 * np.arange(n) + SPEED * k * H
        force = scale * P * (1.0 + 0.1 * np.sin(np.arange(n) + k * H * 30.0))
        bridge.set(contact_x=list(x), contact_force=list(force))
        bridge.fmu.doStep(bridge.time, H, noSetFMUStatePriorToCurrentPoint=False)
        bridge.time += H
        return bridge.get(*names)

    one = Bridge(unpacked, name="many", **parameters)
    one.start(x=list(1.0 + 0.8 * np.arange(n)), force=[P] * n)
    for k in range(1, 40):
        step(one, k)
    state = one.fmu.getFMUstate()
    data = one.fmu.serializeFMUstate(state)
    first = [step(one, k) for k in range(40, 46)]
    one.fmu.setFMUstate(state)
    one.time = 39 * H
    step(one, 40, scale=1.7)  # another iterate in between
    one.fmu.setFMUstate(state)
    one.time = 39 * H
    assert np.array_equal([step(one, k) for k in range(40, 46)], first)
    assert np.abs(first[-1][:n]).max() > 0 and np.abs(first[-1][-6:]).max() > 0
    two = Bridge(unpacked, name="many_two")  # default parameters: the state carries its own
    two.fmu.enterInitializationMode()
    two.fmu.exitInitializationMode()
    two.fmu.setFMUstate(two.fmu.deSerializeFMUstate(data))
    two.time = 39 * H
    assert np.array_equal([step(two, k) for k in range(40, 46)], first)
    one.fmu.freeFMUstate(state)
    one.close()
    two.close()
