"""The in-process array protocol gives exactly what pythonfmu's list contract gives.

`cosim_real_arrays` (fmus/vbi_slave_base.py, offered by our car, bridge and multibody vehicle) lets the in-process
runtime move a variable group's Reals through a numpy view laid out once. The reference is the
list contract (`get_real(list)` / `set_real(list, list)`) that pythonfmu's binary calls: the same
call sequence through the binary, in-process with lists and in-process with arrays must give the
same bits, statuses, errors, log lines and call counts — before initialisation (outputs that
initialise on read), during it, while stepping, after state restores, for a refused set and for a
non-finite input. Which path a group takes is checked too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from vbi_fmus.multibody_vehicle.vbi_multibody.library import coach

from cosim import pythonfmu_runtime
from cosim.build import build_fmu
from cosim.errors import FmuError
from cosim.fmu import FmuInstance
from cosim.pythonfmu_runtime import InProcessAdapter

CONFIGURATIONS = ("binary", "lists", "arrays")

# (parameters, a Real parameter, the inputs, the inputs of step i) per FMU kind
DRIVES = {
    "bridge": (
        {"n_elements": 8},
        "EI[0]",
        ["contact_x[0]", "contact_force[0]"],
        lambda i: [2.0 + 0.4 * i, 1.0e5 * (1 + 0.1 * math.sin(i))],
    ),
    "vehicle": (
        {},
        "body_mass",
        ["road_w[0]", "road_w[1]"],
        lambda i: [1e-3 * math.sin(0.7 * i), -1e-3 * math.cos(0.3 * i)],
    ),
    "multibody_vehicle": (
        {"description": coach().to_json()},
        "start_position",
        ["road_w[0]", "road_w[1]"],
        lambda i: [1e-3 * math.sin(0.7 * i), -1e-3 * math.cos(0.3 * i)],
    ),
}


def _load(kind: str, configuration: str, monkeypatch, **parameters) -> FmuInstance:
    monkeypatch.setattr(InProcessAdapter, "use_arrays", configuration == "arrays")
    runtime = "binary" if configuration == "binary" else "auto"
    return FmuInstance.load(
        build_fmu(kind), f"{kind}_{configuration}", parameters=parameters, runtime=runtime
    )


def _bits(values) -> bytes:
    return np.asarray(values, dtype=np.float64).tobytes()


def _drive(kind: str, configuration: str, monkeypatch) -> dict:
    """Every answer of one FMU to a call sequence with good and bad calls (bits, messages, logs)."""
    parameters, parameter, input_names, step_inputs = DRIVES[kind]
    inst = _load(kind, configuration, monkeypatch, **parameters)
    answers: dict = {}
    try:
        outputs = inst.group(inst.real_outputs())
        inputs = inst.group(input_names)
        mixed = inst.group([parameter, input_names[0]])  # not all inputs: never the plain path
        out = np.zeros(len(outputs))
        answers["before_setup"] = _bits(outputs.get())  # the vehicle's outputs initialise on read
        mixed.set(mixed.get() * np.array([1.25, 1.0]) + np.array([0.0, 1e-3]))
        inputs.set(np.array(step_inputs(0)))
        answers["mixed_before"] = _bits(mixed.get())
        answers["stale_before"] = _bits(outputs.get())
        inst.enter_initialization(0.0, 1.0)
        answers["initializing"] = _bits(outputs.get())  # stale outputs initialise on read here
        inst.exit_initialization(0.0)
        history = []
        for i in range(1, 25):
            inputs.set(np.array(step_inputs(i)))
            inst.do_step((i - 1) * 1e-3, 1e-3, rollback=True)
            outputs.read_into(out)
            history.append(_bits(out))
            if i in (8, 16):
                inst.save_state()  # the second one replaces the first snapshot
        for _ in range(2):  # a snapshot stays valid for further restores
            inst.restore_state()
            history.append(_bits(outputs.get()))
            inputs.set(np.array(step_inputs(40)))
            inst.do_step(0.016, 1e-3, rollback=True)
            history.append(_bits(outputs.get()))
        answers["history"] = history
        answers["inputs_after"] = _bits(inputs.get())
        # an output (and a parameter) set while stepping: logged as errors, ignored, status OK
        inst.group([inst.real_outputs()[1]]).set(np.array([1.0]))
        mixed.set(np.array([1.0, 1.5e-3]))  # the parameter refused, the input set
        answers["after_bad_sets"] = _bits(outputs.get())
        answers["mixed_after"] = _bits(mixed.get())
        answers["parameter"] = _bits(np.frombuffer(answers["mixed_before"])[:1])
        # a non-finite input: the bridge discards the step, the vehicle's outputs turn NaN
        inputs.set(np.array([float("nan"), 1.0]))
        try:
            inst.do_step(0.017, 1e-3, rollback=True)
            answers["nan_step"] = _bits(outputs.get())
        except FmuError as exc:
            answers["nan_step"] = str(exc).replace(inst.name, "NAME")
        answers["log"] = list(inst.log)
        # the same calls counted (but free_state: the binary frees a snapshot before the next save)
        answers["calls"] = {k: n for k, n in inst.stats.calls.items() if k != "free_state"}
    finally:
        inst.terminate()
    return answers


@pytest.mark.parametrize("kind", sorted(DRIVES))
def test_array_protocol_answers_every_call_as_the_list_contract(kind, monkeypatch):
    binary, lists, arrays = (_drive(kind, c, monkeypatch) for c in CONFIGURATIONS)
    assert lists == binary
    assert arrays == lists
    # the sequence reached what it is meant to reach
    assert len(set(arrays["history"])) > 20
    assert arrays["history"][-4] == arrays["history"][-2] != arrays["history"][-5]  # restored twice alike
    assert any("cannot be set after initialisation" in line for line in arrays["log"])
    assert arrays["mixed_after"] == arrays["parameter"] + _bits([1.5e-3])
    if kind == "bridge":
        assert "returned fmi2Discard" in arrays["nan_step"]
        assert arrays["stale_before"] == arrays["before_setup"]  # the bridge initialises in its mode
    else:
        assert np.isnan(np.frombuffer(arrays["nan_step"])).any()
        assert arrays["before_setup"] != arrays["initializing"]  # body_mass changed the static loads


def _transfer_path(group) -> str:
    if group._get is pythonfmu_runtime._read_array:
        assert group._set is pythonfmu_runtime._write_array
        return "arrays"
    if group._get is pythonfmu_runtime._get_reals:
        assert group._set is pythonfmu_runtime._set_reals
        return "lists"
    assert group._get is group.instance.adapter.get_reals  # the raw ctypes function
    return "binary"


@pytest.mark.parametrize(
    "kind, expected",
    [
        ("bridge", "arrays"),
        ("vehicle", "arrays"),
        ("modal_bridge", "arrays"),  # the FE bridge's wrapper with other parameters
        ("multibody_vehicle", "arrays"),
    ],
)
def test_which_fmus_take_the_array_path(kind, expected, monkeypatch):
    for configuration, path in (("arrays", expected), ("lists", "lists"), ("binary", "binary")):
        inst = _load(kind, configuration, monkeypatch)
        try:
            assert _transfer_path(inst.group(inst.real_outputs()[:3])) == path, configuration
        finally:
            inst.terminate()


def test_third_party_pythonfmu_fmus_keep_the_list_contract(monkeypatch):
    from master_fmu_builds import build_test_fmu

    inst = FmuInstance.load(build_test_fmu("master_test_mass_a"), "mass_lists")
    try:
        assert inst.runtime == "in-process"
        assert _transfer_path(inst.group(["x", "v"])) == "lists"
    finally:
        inst.terminate()


def test_the_offer_is_refused_where_the_list_path_would_differ(monkeypatch):
    """A subclass with its own get_real/set_real, a class not opted in, a value reference out of
    range and an array of the wrong size or type get no arrays (the list contract then applies)."""
    inst = _load("vehicle", "arrays", monkeypatch)
    try:
        obj = inst.adapter.slave.obj
        cls = type(obj)
        vrs = [v.valueReference for v in (inst.variable(n) for n in ("road_w[0]", "road_w[1]"))]
        assert obj.cosim_real_arrays(vrs, np.zeros(2)) is not None
        assert obj.cosim_real_arrays(vrs, np.zeros(3)) is None
        assert obj.cosim_real_arrays(vrs, np.zeros(2, dtype=np.float32)) is None
        assert obj.cosim_real_arrays([*vrs, 10**6], np.zeros(3)) is None
        not_real = inst.variable("n_axles").valueReference
        assert obj.cosim_real_arrays([vrs[0], not_real], np.zeros(2)) is None

        class OwnGetReal(cls):
            def get_real(self, vrs):
                return super().get_real(vrs)

        class NotOptedIn(cls):
            array_transfers = False

        for subclass in (OwnGetReal, NotOptedIn):
            obj.__class__ = subclass
            try:
                assert obj.cosim_real_arrays(vrs, np.zeros(2)) is None, subclass.__name__
            finally:
                obj.__class__ = cls
    finally:
        inst.terminate()


def test_in_process_instance_keeps_one_state_holder_and_restores_the_last_save(monkeypatch):
    inst = _load("vehicle", "arrays", monkeypatch)
    try:
        inst.enter_initialization(0.0, 1.0)
        inst.exit_initialization(0.0)
        road, outputs = inst.group(["road_w[0]", "road_w[1]"]), inst.group(inst.real_outputs())
        saved = []
        for i in range(6):
            road.set(np.array([1e-3 * i, 2e-3 * i]))
            inst.do_step(i * 1e-3, 1e-3, rollback=True)
            if i in (2, 4):
                inst.save_state()
                saved.append((inst._state, inst._state[0], outputs.get()))
        (holder_a, snapshot_a, at_a), (holder_b, snapshot_b, at_b) = saved
        assert holder_b is holder_a and snapshot_b is not snapshot_a  # the snapshot replaced in place
        inst.restore_state()
        assert np.array_equal(outputs.get(), at_b) and not np.array_equal(at_a, at_b)
        assert inst.stats.calls["get_state"] == 2 and inst.stats.calls["free_state"] == 0
    finally:
        inst.terminate()
    assert inst.stats.calls["free_state"] == 1
