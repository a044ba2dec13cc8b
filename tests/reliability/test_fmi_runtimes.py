"""pythonfmu FMUs run in-process exactly as through their binary (cosim.pythonfmu_runtime).

The binary runtime (FMPy → libpythonfmu-export → the slave's Python methods) is the reference:
the in-process runtime must pick the same slave class, return the same statuses, values and log
lines for the same calls, and give bit-identical results in whole runs. Which runtime loads an
FMU is checked too: only FMI 2 pythonfmu FMUs run in-process; C and FMI 3 FMUs keep their binary.
"""

from __future__ import annotations

import gc
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from master_fmu_builds import build_test_fmu

from cosim.build import build_fmu
from cosim.errors import FmuError
from cosim.fmu import RUNTIME_VARIABLE, FmuInstance, fmi_runtime

TESTS = Path(__file__).resolve().parents[1]
ROOT = TESTS.parent
RUNTIMES = ("binary", "auto")


def _load_module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def thirdparty() -> dict[str, Path]:
    builder = _load_module(
        "thirdparty_example_build_runtimes", TESTS / "fmus" / "thirdparty_example" / "build.py"
    )
    return {stem: builder.build_example(stem) for stem in builder.EXAMPLES}


def _slave_object(name: str):
    """The Python slave object pythonfmu's binary instantiated for instance `name`."""
    from pythonfmu import Fmi2Slave

    found = [o for o in gc.get_objects() if isinstance(o, Fmi2Slave) and o.instance_name == name]
    assert len(found) == 1, f"{len(found)} slave objects named {name!r}"
    return found[0]


# ------------------------------------------------------------------ which runtime, which class


@pytest.mark.parametrize("kind", ["bridge", "vehicle", "multibody_vehicle", "modal_bridge"])
def test_in_process_instantiates_the_class_the_binary_does(kind):
    path = build_fmu(kind)
    binary = FmuInstance.load(path, f"{kind}_by_binary", runtime="binary")
    inside = FmuInstance.load(path, f"{kind}_in_process", runtime="auto")
    try:
        assert (binary.runtime, inside.runtime) == ("binary", "in-process")
        chosen = type(_slave_object(f"{kind}_by_binary"))
        assert inside.adapter.slave.cls is chosen
        assert type(inside.adapter.slave.obj) is chosen
    finally:
        binary.terminate()
        inside.terminate()


def test_test_fmus_and_worked_examples_pick_the_same_class(thirdparty):
    paths = {"faulty": build_test_fmu("master_test_faulty", handle_state=False), **thirdparty}
    for label, path in paths.items():
        binary = FmuInstance.load(path, f"{label}_b", runtime="binary")
        inside = FmuInstance.load(path, f"{label}_i")
        try:
            assert inside.runtime == "in-process"
            assert inside.adapter.slave.cls is type(_slave_object(f"{label}_b")), label
        finally:
            binary.terminate()
            inside.terminate()


def test_only_fmi2_fmus_of_pythonfmu_07_run_in_process(tmp_path):
    c_builder = _load_module("c_quarter_car_build_runtimes", TESTS / "fmus" / "c_quarter_car" / "build.py")
    fmi3_builder = _load_module(
        "fmi3_quarter_car_build_runtimes", TESTS / "fmus" / "fmi3_quarter_car" / "build.py"
    )
    c_fmu = c_builder.build_fmu(tmp_path / "c")
    fmi3_fmu = fmi3_builder.build_fmu(tmp_path / "fmi3")
    other_version = tmp_path / "other_version.fmu"  # a wrapper whose semantics are not reproduced
    with zipfile.ZipFile(build_fmu("vehicle")) as src, zipfile.ZipFile(other_version, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                assert b'generationTool="PythonFMU 0.7.0"' in data
                data = data.replace(b'generationTool="PythonFMU 0.7.0"', b'generationTool="PythonFMU 0.6.5"')
            dst.writestr(item, data)
    for path in (c_fmu, fmi3_fmu, other_version):
        inst = FmuInstance.load(path, f"{path.stem}_auto", runtime="auto")
        try:
            assert inst.runtime == "binary"
        finally:
            inst.terminate()


def test_runtime_comes_from_the_environment_and_is_checked(monkeypatch):
    monkeypatch.delenv(RUNTIME_VARIABLE, raising=False)
    assert fmi_runtime() == "auto"
    monkeypatch.setenv(RUNTIME_VARIABLE, "binary")
    inst = FmuInstance.load(build_fmu("vehicle"), "vehicle_env_binary")
    try:
        assert inst.runtime == "binary"
    finally:
        inst.terminate()
    with pytest.raises(FmuError, match=r"unknown FMI runtime 'ctypes'.*auto, binary"):
        FmuInstance.load(build_fmu("vehicle"), "vehicle_bad_runtime", runtime="ctypes")


# ------------------------------------------------------------------ same calls, same answers


def _drive_bridge(runtime: str) -> dict:
    """A call sequence with good and bad calls on our bridge FMU: everything it answers."""
    inst = FmuInstance.load(
        build_fmu("bridge"), f"bridge_{runtime}", parameters={"n_elements": 8}, runtime=runtime
    )
    answers: dict = {}
    try:
        inst.enter_initialization(0.0, 1.0)
        inst.exit_initialization(0.0)
        outputs = inst.group(inst.real_outputs())
        inputs = inst.group(["contact_x[0]", "contact_force[0]"])
        history = []
        for i in range(30):
            inputs.set(np.array([2.0 + 0.4 * i, 1.0e5 * (1 + 0.1 * math.sin(i))]))
            inst.do_step(i * 1e-3, 1e-3, rollback=True)
            if i == 10:
                inst.save_state()
            history.append(outputs.get())
        inst.restore_state()
        inputs.set(np.array([6.4, 1.0e5]))
        inst.do_step(0.011, 1e-3, rollback=True)
        history.append(outputs.get())
        answers["values"] = np.array(history)
        # an output set while stepping: logged as an error, the call itself is fmi2OK
        inst.group([inst.real_outputs()[0]]).set(np.array([1.0]))
        answers["log_after_bad_set"] = list(inst.log)  # forwarded by the call that logged it
        answers["after_bad_set"] = outputs.get()
        # a non-finite input: the step is discarded
        inputs.set(np.array([3.0, float("nan")]))
        try:
            inst.do_step(0.012, 1e-3, rollback=True)
        except FmuError as exc:
            answers["nan_step"] = str(exc).replace(f"bridge_{runtime}", "NAME")
        answers["log"] = list(inst.log)
    finally:
        inst.terminate()
    return answers


def test_bridge_answers_every_call_alike_in_both_runtimes():
    binary, inside = (_drive_bridge(r) for r in RUNTIMES)
    assert np.array_equal(binary["values"], inside["values"])
    assert np.array_equal(binary["after_bad_set"], inside["after_bad_set"], equal_nan=True)
    assert "fmi2Discard" in binary["nan_step"]
    assert binary["nan_step"] == inside["nan_step"]
    assert binary["log_after_bad_set"] == inside["log_after_bad_set"]
    assert "cannot be set" in binary["log_after_bad_set"][-1]
    assert binary["log"] == inside["log"]


def _drive_faulty(runtime: str, **parameters) -> tuple[list, str]:
    inst = FmuInstance.load(
        build_test_fmu("master_test_faulty", handle_state=False),
        f"faulty_{runtime}",
        parameters=parameters,
        runtime=runtime,
    )
    values = []
    try:
        inst.enter_initialization(0.0, 1.0)
        inst.exit_initialization(0.0)
        u, y = inst.group(["u"]), inst.group(["y", "y_label_length"])
        for i in range(10):
            u.set(np.array([float(i)]))
            inst.do_step(0.1 * i, 0.1, rollback=False)
            values.append(y.get())
    except FmuError as exc:
        return values, str(exc).replace(f"faulty_{runtime}", "NAME")
    finally:
        inst.terminate()
    return values, ""


@pytest.mark.parametrize(
    "parameters",
    [
        {"gain_count": 3, "invert": True, "label": "abc"},
        {"discard_time": 0.45},
        {"fail_time": 0.55, "label": "boom"},
    ],
    ids=["typed parameters", "discard", "exception"],
)
def test_faulty_fmu_fails_alike_in_both_runtimes(parameters):
    (v_binary, e_binary), (v_inside, e_inside) = (_drive_faulty(r, **parameters) for r in RUNTIMES)
    assert np.array_equal(np.array(v_binary), np.array(v_inside))
    assert e_binary == e_inside
    if "discard_time" in parameters:
        assert "returned fmi2Discard" in e_binary and len(v_binary) == 4
    if "fail_time" in parameters:
        assert "returned fmi2Fatal" in e_binary
        assert "deliberate failure of boom at t=0.6" in e_binary
    if "gain_count" in parameters:
        assert e_binary == "" and v_binary[-1].tolist() == [-27.0, 3.0]


def test_serialised_states_round_trip_in_process():
    inst = FmuInstance.load(build_fmu("vehicle"), "vehicle_serialise")
    try:
        inst.enter_initialization(0.0, 1.0)
        inst.exit_initialization(0.0)
        outputs = inst.group(inst.real_outputs())
        road = inst.group(["road_w[0]", "road_w[1]"])
        for i in range(5):
            road.set(np.array([1e-3 * i, -1e-3 * i]))
            inst.do_step(i * 1e-3, 1e-3, rollback=True)
        inst.save_state()
        blob = inst.serialize_state()
        trajectory = []
        for i in range(5, 10):
            road.set(np.array([1e-3 * i, 2e-3]))
            inst.do_step(i * 1e-3, 1e-3, rollback=True)
            trajectory.append(outputs.get())
        inst.restore_serialized(blob)
        again = []
        for i in range(5, 10):
            road.set(np.array([1e-3 * i, 2e-3]))
            inst.do_step(i * 1e-3, 1e-3, rollback=True)
            again.append(outputs.get())
        assert np.array_equal(np.array(trajectory), np.array(again))
        assert not np.array_equal(trajectory[0], trajectory[-1])
    finally:
        inst.terminate()


# ------------------------------------------------------------------ whole runs, bit for bit


def _run(scenario: Path, out: Path, runtime: str, *args: str) -> bytes:
    """`cosim run --fmi-runtime RUNTIME`: its results and steps files, after checking that the
    summary names the runtime each instance ran in."""
    env = {k: v for k, v in os.environ.items() if k != RUNTIME_VARIABLE}
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(scenario), "--no-plots", "-q", "-o", str(out)]
        + ["--fmi-runtime", runtime, *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    expected = "binary" if runtime == "binary" else "in-process"
    for summary in out.rglob("summary.json"):
        instances = json.loads(summary.read_text())["master"]["instances"]
        assert {i["runtime"] for i in instances.values()} == {expected}, summary
    files = sorted(out.rglob("results.csv")) + sorted(out.rglob("steps.csv"))
    assert files, f"no results in {out}"
    return b"".join(f.read_bytes() for f in files)


@pytest.mark.parametrize(
    "scenario, args",
    [
        ("quickstart.toml", ()),
        ("paper_example2.toml", ("--case", "moving_vehicle_ballast", "--set", "simulation.end_time=0.4")),
        ("road_truck_iso8608.toml", ()),
    ],
    ids=["quickstart", "example2 ballast", "multibody truck"],
)
def test_bundled_runs_are_bit_identical_in_both_runtimes(scenario, args, tmp_path):
    runs = [_run(ROOT / "scenarios" / scenario, tmp_path / r, r, *args) for r in RUNTIMES]
    assert runs[0] == runs[1]


@pytest.mark.parametrize("scenario", ["thirdparty_example_bridge.toml", "thirdparty_example_vehicle.toml"])
def test_third_party_pythonfmu_runs_are_bit_identical_in_both_runtimes(scenario, thirdparty, tmp_path):
    folder = tmp_path / "scenario"
    folder.mkdir()
    shutil.copy(TESTS / "scenarios" / scenario, folder / scenario)
    for path in thirdparty.values():
        shutil.copy(path, folder / path.name)
    runs = [_run(folder / scenario, tmp_path / r, r) for r in RUNTIMES]
    assert runs[0] == runs[1]
