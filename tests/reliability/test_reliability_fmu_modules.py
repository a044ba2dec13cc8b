"""Our FMUs bundle their shared modules under content-hashed names (cosim/build.py, `stage_script`).

pythonfmu runs every FMU in the host's one interpreter with one `sys.modules`. Two FMUs whose
bundled slave base differs must each run their own base, whichever is loaded first (with one fixed
module name the second silently ran the first one's); and every FMU runs from its .fmu alone, with
the source tree (`vbi_fmus`, `cosim`) not importable. Each case runs in a fresh interpreter: the
test process has loaded other FMUs' modules already. The scripts free their instances and, as
cosim does, defuse pythonfmu's exit-time use-after-free (cosim/pythonfmu_exit.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import zipfile

import pytest
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters
from vbi_fmus.modal_bridge.vbi_modal_bridge import modes_from_beam, write_modes
from vbi_fmus.multibody_vehicle.vbi_multibody.library import paper_vehicle

from cosim import build, pythonfmu_exit

MARK = "[patched base] "
# pythonfmu's exit-time use-after-free ("corrupted double-linked list", docs: cosim/pythonfmu_exit.py)
# is defused in the scripts below as in cosim, by that module, loaded from its file (stdlib only)
EXIT_GUARD = pythonfmu_exit.__file__

# loads FMUs in the given order into this one process, in initialisation mode sets one output of
# each (which every base refuses with a logged error) and prints each FMU's messages
LOAD_BOTH = """
import importlib.util, json, sys
from ctypes import byref
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.logging import addLoggerProxy

guard, pairs = json.loads(sys.argv[1])
spec = importlib.util.spec_from_file_location("pythonfmu_exit", guard)
guard = importlib.util.module_from_spec(spec)
spec.loader.exec_module(guard)
keep, messages = [], {}
for path, output in pairs:
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = extract(path)
    guard.watch(folder)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    log = messages.setdefault(path, [])
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda c, i, s, k, m, log=log: log.append(m.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[output]], [1.0])
    keep.append((fmu, callbacks))
for fmu, _ in keep:
    fmu.exitInitializationMode()
    fmu.terminate()
    fmu.freeInstance()
print(json.dumps({"messages": messages,
                  "bases": sorted(name for name in sys.modules if name.startswith("vbi_slave_base"))}))
"""


def run_python(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def patched_bridge(tmp_path_factory):
    """The bridge FMU built from a slave base whose error messages start with MARK."""
    folder = tmp_path_factory.mktemp("patched_base")
    original = build.SLAVE_BASE.read_text(encoding="utf-8")
    line = "        self.log(message, Fmi2Status.error)"
    assert line in original
    base = folder / "vbi_slave_base.py"
    base.write_text(original.replace(line, f"        self.log({MARK!r} + message, Fmi2Status.error)"))
    original_source = build.SOURCES["bridge"]
    build.SOURCES["bridge"] = dataclasses.replace(original_source, shared=(base,))
    try:
        return build.build_fmu("bridge", dest=folder / "fmu", force=True)
    finally:
        build.SOURCES["bridge"] = original_source


@pytest.mark.parametrize("patched_first", [False, True])
def test_fmus_with_different_bases_each_run_their_own_in_one_process(patched_bridge, patched_first):
    vehicle = build.build_fmu("vehicle")
    pairs = [(str(vehicle), "contact_force[0]"), (str(patched_bridge), "contact_w[0]")]
    if patched_first:
        pairs.reverse()
    proc = run_python(LOAD_BOTH, json.dumps([EXIT_GUARD, pairs]))
    assert proc.returncode == 0, proc.stderr[-3000:]
    found = json.loads(proc.stdout)
    bridge_log, vehicle_log = found["messages"][str(patched_bridge)], found["messages"][str(vehicle)]
    assert bridge_log and all(m.startswith(MARK) for m in bridge_log), bridge_log
    assert vehicle_log and not any(MARK in m for m in vehicle_log), vehicle_log
    assert "cannot be set" in bridge_log[0] and "cannot be set" in vehicle_log[0]
    assert len(found["bases"]) == 2  # two base modules, each under its own hash


def test_the_same_base_is_one_module_under_one_hashed_name():
    bases = set()
    for kind in build.SOURCES:
        names = zipfile.ZipFile(build.build_fmu(kind)).namelist()
        resources = [n.split("/", 1)[1] for n in names if n.startswith("resources/") and n.count("/") == 1]
        bases |= {n for n in resources if n.startswith("vbi_slave_base")}
        # no shared module under its fixed name: the base, or a wrapper script another FMU subclasses
        shared = {p.name for p in build.SOURCES[kind].shared}
        assert not shared & set(resources), (kind, resources)
    assert len(bases) == 1 and bases.pop() != "vbi_slave_base.py"


# runs one FMU from its .fmu with the source tree and the master hidden: initialise, step, roll
# back and step again, a serialised state in a second instance; prints the outputs of each run
RUN_ALONE = """
import importlib.util, json, sys
sys.modules["vbi_fmus"] = None  # `import vbi_fmus...` now raises ImportError
sys.modules["cosim"] = None
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

guard, path, settings, inputs, values, outputs = json.loads(sys.argv[1])
spec = importlib.util.spec_from_file_location("pythonfmu_exit", guard)
guard = importlib.util.module_from_spec(spec)
spec.loader.exec_module(guard)
md = read_model_description(path)
var = {v.name: v for v in md.modelVariables}
folder = extract(path)
guard.watch(folder)

def start():
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="alone")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in settings.items():
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "String": fmu.setString}[var[name].type]
        setter([var[name].valueReference], [value])
    fmu.exitInitializationMode()
    return fmu

def steps(fmu, k0, n):
    out = []
    for k in range(k0, k0 + n):
        fmu.setReal([var[name].valueReference for name in inputs], values[k])
        fmu.doStep(1e-3 * k, 1e-3, noSetFMUStatePriorToCurrentPoint=False)
        out.append(fmu.getReal([var[name].valueReference for name in outputs]))
    return out

fmu = start()
steps(fmu, 0, 5)
state = fmu.getFMUstate()
data = fmu.serializeFMUstate(state)
first = steps(fmu, 5, 5)
fmu.setFMUstate(state)
again = steps(fmu, 5, 5)
other = start()
other.setFMUstate(other.deSerializeFMUstate(data))
restored = steps(other, 5, 5)
for instance in (fmu, other):
    instance.terminate()
    instance.freeInstance()
loaded = [n for n, m in sys.modules.items() if m is not None and n.startswith(("vbi_", "cosim"))]
print(json.dumps({"first": first, "again": again, "restored": restored, "loaded": loaded}))
"""

# (inputs, their values at steps 0 … 9, outputs): a load crossing the span, a rising road
BRIDGE_IO = (
    ["contact_x[0]", "contact_force[0]"],
    [[10.0 + 0.3 * k, 1e5 * (1.0 + 0.1 * math.sin(k))] for k in range(10)],
    ["midspan_displacement[0]", "contact_w[0]"],
)
VEHICLE_IO = (
    ["road_w[0]"],
    [[-1e-4 * k] for k in range(10)],
    ["contact_force[0]", "wheel_z[0]", "wheel_x[0]"],
)


@pytest.fixture(scope="module")
def settings(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("alone")
    beam = BridgeParameters(n_elements=10).build().beam
    modes = write_modes(folder / "modes.npz", modes_from_beam(beam, 6))
    car = paper_vehicle(1.0e4, [0.0], 5e5, 1e4, 0.0)
    return {
        "bridge": ({"n_contacts": 1, "n_elements": 10}, BRIDGE_IO),
        "modal_bridge": ({"n_contacts": 1, "modes_file": str(modes)}, BRIDGE_IO),
        "vehicle": ({"n_axles": 1, "axle_offset[0]": 0.0}, VEHICLE_IO),
        "multibody_vehicle": ({"description": car.to_json()}, VEHICLE_IO),
    }


@pytest.mark.parametrize("kind", sorted(build.SOURCES))
def test_each_fmu_runs_from_its_fmu_alone(kind, settings):
    parameters, (inputs, values, outputs) = settings[kind]
    path = str(build.build_fmu(kind))
    proc = run_python(RUN_ALONE, json.dumps([EXIT_GUARD, path, parameters, inputs, values, outputs]))
    assert proc.returncode == 0, proc.stderr[-3000:]
    found = json.loads(proc.stdout)
    assert found["first"] == found["again"] == found["restored"]
    assert all(math.isfinite(row[0]) and row[0] != 0.0 for row in found["first"])  # the model moves
    assert any(name.startswith("vbi_slave_base_") for name in found["loaded"])
    assert not any(
        name == "vbi_slave_base" or name.startswith(("vbi_fmus", "cosim")) for name in found["loaded"]
    )
