"""FmuInstance and VariableGroup: loading, typed parameters, grouped raw get/set, state rollback,
FMI 3 array elements, and the master's call budget (one get and one set per FMU per iteration)."""

from __future__ import annotations

import numpy as np
import pytest
from master_fmu_builds import build_test_fmu

from cosim.connections import Connection, SignalSource
from cosim.errors import FmuError
from cosim.fmu import FmuInstance, extracted_dir
from cosim.master import CouplingOptions, Master, Tolerance


def test_instances_of_one_fmu_share_one_extraction_but_not_their_state():
    path = build_test_fmu("master_test_mass_b")
    one = FmuInstance.load(path, "one", {"x0": 0.1})
    two = FmuInstance.load(path, "two", {"x0": -0.3})
    assert one.unzip_directory == two.unzip_directory == extracted_dir(path)
    assert one.fmi_version == "2.0" and one.can_iterate and one.model_identifier == "MasterTestMassB"
    for inst in (one, two):
        inst.enter_initialization(0.0)
    assert one.group(["x"]).get()[0] == 0.1 and two.group(["x"]).get()[0] == -0.3
    one.terminate()
    two.terminate()


def test_typed_parameters_reach_the_fmu():
    f = FmuInstance.load(
        build_test_fmu("master_test_faulty", handle_state=False),
        "F",
        {"gain_count": 3, "invert": True, "label": "abcde", "fail_time": 1.0},
    )
    assert not f.can_iterate
    assert f.variable("gain_count").type == "Integer" and f.variable("label").type == "String"
    f.enter_initialization(0.0)
    f.exit_initialization(0.0)
    f.group(["u"]).set(np.array([2.0]))
    f.do_step(0.0, 0.1, rollback=False)
    assert list(f.group(["y", "y_label_length"]).get()) == [-6.0, 5.0]
    f.terminate()


def test_group_is_one_raw_call_in_the_given_order():
    a = FmuInstance.load(build_test_fmu("master_test_mass_a"), "A", {"x0": 0.2, "coupling_stiffness": 10.0})
    a.enter_initialization(0.0)
    inputs, outputs = a.group(["x_b"]), a.group(["v", "force_b", "x"])
    before = dict(a.stats.calls)
    inputs.set(np.array([0.05]))
    values = outputs.get()
    assert a.stats.calls["set"] - before["set"] == 1 and a.stats.calls["get"] - before["get"] == 1
    assert values == pytest.approx([0.0, 10.0 * (0.2 - 0.05), 0.2])
    with pytest.raises(FmuError, match="lists a variable twice"):
        a.group(["x", "x"])
    with pytest.raises(FmuError, match="coupled variables must be Real"):
        FmuInstance.load(build_test_fmu("master_test_faulty", handle_state=False), "F").group(["gain_count"])
    a.terminate()


@pytest.mark.parametrize("runtime", ["binary", "auto"])
def test_state_restore_gives_a_bit_identical_continuation(runtime):
    a = FmuInstance.load(build_test_fmu("master_test_mass_a"), "A", {"x0": 0.2}, runtime=runtime)
    a.enter_initialization(0.0)
    a.exit_initialization(0.0)
    x = a.group(["x", "v"])
    a.save_state()
    a.do_step(0.0, 0.01, rollback=True)
    first = x.get()
    a.restore_state()
    assert list(x.get()) == [0.2, 0.0]
    a.do_step(0.0, 0.01, rollback=True)
    assert np.array_equal(x.get(), first)
    a.save_state()  # through the binary: frees the previous snapshot first
    freed = 1 if runtime == "binary" else 0  # in-process the snapshot replaced is garbage-collected
    assert a.stats.calls["free_state"] == freed and a.stats.calls["get_state"] == 2
    a.terminate()
    assert a.stats.calls["free_state"] == freed + 1


def test_fmi3_array_elements_and_scalars_in_one_group():
    b = FmuInstance.load(build_test_fmu("master_test_mass_b3"), "B3", {"x0": 0.1, "v0": 0.5})
    assert b.fmi_version == "3.0" and b.can_iterate
    b.enter_initialization(0.0)
    group = b.group(["state[1]", "x", "state[0]"])
    assert list(group.get()) == [0.5, 0.1, 0.1]
    with pytest.raises(FmuError, match="outside array 'state'"):
        b.group(["state[2]"])
    with pytest.raises(FmuError, match="no variable 'velocity'"):
        b.group(["velocity"])
    b.terminate()


def test_master_makes_one_get_and_one_set_per_fmu_per_iteration():
    a = FmuInstance.load(build_test_fmu("master_test_mass_a"), "A", {"x0": 0.1})
    b = FmuInstance.load(build_test_fmu("master_test_mass_b"), "B")
    connections = [
        Connection("A", "force_b", "B", "force", quantity="force"),
        Connection("B", "x", "A", "x_b", quantity="displacement"),
    ]
    opts = CouplingOptions(tolerances={"displacement": Tolerance(atol=1e-12), "force": Tolerance(atol=1e-9)})
    with Master([a, b], connections, options=opts) as master:
        master.initialize(0.0, 0.01)
        before = {name: dict(inst.stats.calls) for name, inst in master.instances.items()}
        summary = master.run(0.2)
        iterations = round(summary["mean_iterations"] * summary["steps"])
        for name, inst in master.instances.items():
            calls = {kind: inst.stats.calls[kind] - before[name][kind] for kind in inst.stats.calls}
            assert (
                calls["get"] == iterations and calls["set"] == iterations and calls["do_step"] == iterations
            )
            assert calls["get_state"] == summary["steps"] and calls["set_state"] == summary["rollbacks"]
        assert summary["instances"]["A"]["calls"]["do_step"] == iterations
        assert summary["fmu_seconds"] > 0 and summary["master_overhead_per_iteration_us"] > 0


def test_signals_are_end_of_step_values_and_last_step_lands_on_stop_time():
    f = FmuInstance.load(build_test_fmu("master_test_faulty", handle_state=False), "F")
    signal = SignalSource("ramp", lambda t: np.array([10.0 * t, -1.0]), 2)
    seen = []
    y = f.group(["y"])
    with Master(
        [f],
        [Connection("ramp", "0", "F", "u", scale=2.0, offset=1.0)],
        [signal],
        CouplingOptions(iterative=False),
    ) as master:
        master.initialize(0.0, 0.03)
        master.run(0.1, on_step=lambda t, s: seen.append((t, master.read(y)[0])))
    times = [t for t, _ in seen]
    assert times == pytest.approx([0.03, 0.06, 0.09, 0.1])
    # y = u(t + h) = 2 * 10 (t + h) + 1: the input set before doStep(t, h) is the end-of-step value
    assert [v for _, v in seen] == pytest.approx([20.0 * t + 1.0 for t in times])
