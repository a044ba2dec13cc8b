"""Scenario documents: schema (typed, validated), loader (TOML, cases), system (the coupled FMUs)."""

from cosim.scenario.loader import ScenarioCase, ScenarioDocument, load_scenario
from cosim.scenario.schema import SCHEMA_VERSION, Scenario

__all__ = ["SCHEMA_VERSION", "Scenario", "ScenarioCase", "ScenarioDocument", "load_scenario"]
