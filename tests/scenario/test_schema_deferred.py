"""Document models build their validators when first used, not at import (cosim/documents.py).

Building every table's validator at import cost ~0.1 s of each process; a run validates through
the root model only. Checked in a fresh interpreter: after import only the tables whose default is
an instance (`coupling: Coupling = Coupling()`, made at import) are built, not the documents' root
models nor most tables; validating a scenario still rejects what the schema rejects.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CHECK = """
import sys
import pydantic
from cosim.documents import Strict
from cosim.scenario import schema
from cosim.sweep import spec

def models(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from models(sub)

every = sorted({m.__name__ for m in models(Strict)})
built = sorted({m.__name__ for m in models(Strict) if m.__pydantic_complete__})
print("built at import:", built)
assert not {"Scenario", "Case", "SweepFile", "BuiltinBridge", "BuiltinVehicle"} & set(built), built
assert len(built) < len(every) / 3, (built, every)
from cosim.errors import ScenarioError
from cosim.scenario.loader import load_scenario
doc = load_scenario(sys.argv[1])
assert doc.cases[0].scenario.simulation.dt == 1.0e-3
try:
    load_scenario({"schema_version": 1, "simulation": {"dt": "fast"}})
except ScenarioError as exc:
    assert "simulation.dt" in str(exc), exc
else:
    raise AssertionError("an invalid dt was accepted")
print("ok")
"""


def test_no_document_model_is_built_at_import_and_validation_still_rejects():
    proc = subprocess.run(
        [sys.executable, "-c", CHECK, str(ROOT / "scenarios" / "quickstart.toml")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    assert proc.stdout.strip().endswith("ok")
