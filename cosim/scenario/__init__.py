"""Scenario documents: schema (typed, validated), loader (TOML, cases), system (the coupled FMUs).

Names are bound when first used (PEP 562): `import cosim.scenario.loader` does not build the schema.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["SCHEMA_VERSION", "Scenario", "ScenarioCase", "ScenarioDocument", "load_scenario"]
_HOMES = {
    "SCHEMA_VERSION": "cosim.scenario.schema",
    "Scenario": "cosim.scenario.schema",
    "ScenarioCase": "cosim.scenario.loader",
    "ScenarioDocument": "cosim.scenario.loader",
    "load_scenario": "cosim.scenario.loader",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)
