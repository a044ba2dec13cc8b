"""FMI 2 log messages reach the instance's log intact, and no logger outlives the process's reach.

FMPy formats an FMI 2 FMU's variadic messages through a native proxy that forwards to ONE
process-wide target, the logger of the last callbacks given to it. Two hazards follow, each a
segfault of the whole process rather than an error, so each case runs in a fresh interpreter:
- a message passed as raw text (pythonfmu's wrapper does) with a '%' in it, read by the proxy as a
  conversion whose argument is missing;
- a proxied logger that is freed (a test driver's, anyone's): the next FMU to log calls freed memory.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.build import build_fmu

TESTS = Path(__file__).resolve().parents[1]
C_BUILD = TESTS / "fmus" / "c_quarter_car" / "build.py"
PERCENT_TEXT = "no%such%sfile%d%n%x.csv"  # a name a user may well give (URL-quoted), with conversions

# sets a bridge's mesh file to a missing path whose name holds printf conversions: the FMU refuses it
# at exitInitializationMode with a logged error that quotes the name; prints the instance's log
PERCENT_IN_MESSAGE = """
import json, sys
from pathlib import Path
from cosim.errors import CosimError
from cosim.fmu import FmuInstance
path, runtime, text = sys.argv[1:]
instance = FmuInstance.load(Path(path), "bridge", runtime=runtime)
instance.set_parameters({"mesh_file": text})
instance.enter_initialization(0.0)
try:
    instance.exit_initialization(0.0)
except CosimError:
    pass
print(json.dumps({"runtime": instance.adapter.runtime, "log": list(instance.log)}))
"""


def run_python(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("runtime", ["binary", "auto"])
def test_a_percent_sign_in_a_pythonfmu_message_arrives_verbatim(runtime):
    proc = run_python(PERCENT_IN_MESSAGE, str(build_fmu("bridge")), runtime, PERCENT_TEXT)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    found = json.loads(proc.stdout)
    assert found["runtime"] == ("binary" if runtime == "binary" else "in-process")
    assert any(line.startswith("[Error] ") and PERCENT_TEXT in line for line in found["log"]), found["log"]


# a C FMU that follows FMI 2 (its logger gets "%s" and the text as the argument) is still formatted
C_MESSAGE = """
import importlib.util, json, sys
from pathlib import Path
from cosim.fmu import FmuInstance
spec = importlib.util.spec_from_file_location("log_test_c_quarter_car_build", sys.argv[1])
builder = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = builder
spec.loader.exec_module(builder)
instance = FmuInstance.load(Path(builder.build_fmu(Path(sys.argv[2]))), "car")
output = next(v for v in instance.model_description.modelVariables if v.causality == "output")
try:
    instance.adapter.slave.setReal([output.valueReference], [1.0])  # refused: logged with "%u"
except Exception:
    pass
print(json.dumps(list(instance.log)))
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot compile the C FMU")
def test_a_c_fmus_variadic_message_is_still_formatted(tmp_path):
    proc = run_python(C_MESSAGE, str(C_BUILD), str(tmp_path))
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    log = json.loads(proc.stdout)
    assert any(line.startswith("[Error] fmi2SetReal: value reference ") for line in log), log
    assert not any("%" in line for line in log), log  # "%u" was substituted by the proxy


# the bridge test driver of tests/bridge started, logged and dropped; then an FMU on FMPy's default
# callbacks (whose logger is the proxy, forwarding to its one target) logs a message
DRIVER_DROPPED = """
import gc, sys
sys.path[:0] = sys.argv[1:3]
from ctypes import CFUNCTYPE, c_int
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from test_bridge_fmu import Bridge, errors
path = sys.argv[3]
description = read_model_description(path)
unpacked = (description, extract(path))
bridge = Bridge(unpacked, n_elements=7)
try:
    bridge.start()
except Exception:
    pass
assert any("n_elements must be even" in m for m in errors(bridge)), list(bridge.messages)
bridge.fmu.freeInstance()
del bridge
gc.collect()
junk = [CFUNCTYPE(c_int)(lambda: 0) for _ in range(2000)]  # reuse what was freed
del junk
gc.collect()
fmu = FMU2Slave(guid=description.guid, unzipDirectory=unpacked[1],
                modelIdentifier=description.coSimulation.modelIdentifier, instanceName="next")
fmu.instantiate(loggingOn=True)
fmu.setupExperiment(startTime=0.0)
fmu.setInteger([next(v.valueReference for v in description.modelVariables if v.name == "n_elements")], [7])
fmu.enterInitializationMode()
try:
    fmu.exitInitializationMode()  # logs the refusal through the proxy
except Exception:
    pass
fmu.freeInstance()
print("alive")
"""


def test_a_dropped_test_driver_leaves_the_log_proxy_a_live_target():
    proc = run_python(DRIVER_DROPPED, str(TESTS / "bridge"), str(TESTS), str(build_fmu("bridge")))
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert proc.stdout.strip().endswith("alive")
