"""Our FMUs carry hash-checked bytecode of their Python modules (cosim/build.py, `add_bytecode`).

Every process unpacks an FMU into a new folder with new modification times, so timestamp-checked
bytecode is never reusable and each run would compile the FMU's modules again. The checks: every
bundled module has a .pyc for this interpreter that is hash-checked (PEP 552 flags) against that
very source; a fresh interpreter loading the FMU through the master compiles none of the FMU's
modules from source; and an edited source is compiled (the stale bytecode is not used).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import zipfile

import pytest

from cosim import build

CHECKED_HASH_FLAGS = 0b11  # PEP 552: hash-based (bit 0) and checked against the source (bit 1)


@pytest.mark.parametrize("kind", ["bridge", "vehicle"])
def test_every_bundled_module_has_hash_checked_bytecode_of_its_source(kind):
    tag = sys.implementation.cache_tag
    with zipfile.ZipFile(build.build_fmu(kind)) as archive:
        names = set(archive.namelist())
        modules = sorted(n for n in names if n.startswith("resources/") and n.endswith(".py"))
        assert len(modules) > 10, modules  # the script, the physics package and pythonfmu
        for name in modules:
            folder, stem = name.rsplit("/", 1)
            pyc = f"{folder}/__pycache__/{stem[:-3]}.{tag}.pyc"
            assert pyc in names, (kind, name)
            data = archive.read(pyc)
            assert data[:4] == importlib.util.MAGIC_NUMBER, name
            assert int.from_bytes(data[4:8], "little") == CHECKED_HASH_FLAGS, name
            assert data[8:16] == importlib.util.source_hash(archive.read(name)), name


# loads and steps both FMUs through the master's FmuInstance in a fresh interpreter, recording every
# module compiled from source; prints those under the FMUs' extraction folders (and after editing
# one unpacked source, whether that one is compiled again)
LOAD = """
import importlib._bootstrap_external as be, json, sys
compiled = []
original = be.SourceLoader.source_to_code
def source_to_code(self, data, path, **kw):
    compiled.append(path)
    return original(self, data, path, **kw)
be.SourceLoader.source_to_code = source_to_code
from cosim.build import build_fmu
from cosim.fmu import FmuInstance, extracted_dir
paths = {kind: build_fmu(kind) for kind in ("bridge", "vehicle")}
folders = {kind: extracted_dir(path) for kind, path in paths.items()}
edited = None
if sys.argv[1] == "edit":  # a source changed after unpacking: its bytecode no longer matches
    edited = folders["vehicle"] + "/resources/vbi_vehicle/road.py"
    with open(edited, "a") as f:
        f.write("\\nEDITED = True\\n")
for kind, path in paths.items():
    inst = FmuInstance.load(path, kind, {})
    inst.enter_initialization(0.0)
    inst.exit_initialization(0.0)
    inst.do_step(0.0, 1e-3, True)
    inst.terminate()
print(json.dumps({"from_source": [p for p in compiled if p.startswith(tuple(folders.values()))],
                  "edited": edited}))
"""


def _load(mode: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", LOAD, mode], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_fresh_process_compiles_none_of_the_fmus_modules():
    found = _load("plain")
    assert found["from_source"] == []


def test_an_edited_source_is_compiled_not_its_stale_bytecode():
    found = _load("edit")
    assert found["from_source"] == [found["edited"]]
