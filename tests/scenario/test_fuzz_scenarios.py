"""Property: any scenario document either passes `cosim check` or gives exit 2 with a message.

Hypothesis builds documents from the bundled quickstart and Yang & Yau scenarios by setting,
deleting and adding keys (the schema's own keys and arbitrary ones) to arbitrary TOML values
(every float including inf/nan and subnormals, 64-bit integers, strings, booleans, nested arrays
and tables). 1000 documents go through the in-process check path (`cosim.cli.main`), a seeded
mutation run of every bundled scenario through it too, and a few through a real subprocess.
"""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import tomllib
from fuzz_scenarios import (
    KNOWN_KEYS,
    SCENARIOS,
    SPECIAL_NUMBERS,
    bases,
    documents,
    leaves,
    outcome,
    toml_dumps,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]
BASES = dict(bases(("quickstart.toml", "yang_yau_1997.toml")))
EXTRA_KEYS = [
    ("simulation", "end"),
    ("coupling", "scheme"),
    ("coupling", "acceleration"),
    ("vehicle", 0, "parameters", "model"),
    ("bridge", "fmu"),
    ("vehicle", 0, "fmu"),
    ("bridge", "parameters", "mesh_file"),
    ("track",),
    ("output", "folder"),
    ("case",),
    ("schema_version",),
    ("vehicle",),
    ("bridge",),
    ("simulation",),
]

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from(SPECIAL_NUMBERS),
    st.booleans(),
    st.text(max_size=30),
    st.sampled_from(
        [
            "builtin:bridge",
            "builtin:vehicle",
            "last_axle_off_bridge",
            "jacobi",
            "iqn_ils",
            "moving_force",
            "table",
            "/dev/null",
            "/proc/self",
        ]
    ),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=10,
)


@st.composite
def scenario_documents(draw) -> dict:
    name = draw(st.sampled_from(sorted(BASES)))
    doc = copy.deepcopy(BASES[name])
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        action = draw(st.sampled_from(["set_known", "set_any", "delete", "add"]))
        if action == "set_known":
            path = draw(st.sampled_from(KNOWN_KEYS + EXTRA_KEYS))
        else:
            paths = leaves(doc)
            if not paths:
                break
            path = draw(st.sampled_from(paths))
        parent = doc
        try:
            for key in path[:-1]:
                parent = parent[key]
        except (KeyError, IndexError, TypeError):
            continue
        key = path[-1]
        if isinstance(parent, list) and not (isinstance(key, int) and key < len(parent)):
            continue
        if not isinstance(parent, (dict, list)):
            continue
        if action == "delete" and isinstance(parent, dict):
            parent.pop(key, None)
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=12))] = draw(values)
        else:
            parent[key] = draw(values)
    return doc


# COSIM_FUZZ_EXAMPLES lowers the count for a quick local run; CI runs the full 1000
@settings(
    max_examples=int(os.environ.get("COSIM_FUZZ_EXAMPLES", 1000)),
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(scenario_documents())
def test_any_document_validates_or_gives_one_message(doc):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(toml_dumps(doc), encoding="utf-8")
        kind, text = outcome(["check", str(path)])
    assert kind != "traceback", text
    if kind == "error":
        assert text.startswith("error: ") and str(path) in text and len(text) < 2500, text


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a numpy warning on screen is not one clear message
def test_seeded_mutations_of_every_bundled_scenario_give_no_traceback(tmp_path):
    failures = []
    for base, path, what in documents(seed=13, n=120, workdir=tmp_path):
        kind, text = outcome(["check", str(path)])
        if kind == "traceback":
            failures.append(f"{base}: {what}: {text.strip().splitlines()[-1]}")
    assert failures == []


def test_mutants_never_write_into_the_source_tree(tmp_path):
    """A mutated relative output folder resolves in the work folder, not beside the bundled scenarios."""
    folders = []
    for _, path, _ in documents(seed=13, n=400, workdir=tmp_path):
        output = tomllib.loads(path.read_text(encoding="utf-8")).get("output")
        folder = output.get("folder") if isinstance(output, dict) else None
        if (
            isinstance(folder, str)
            and folder
            and not folder.startswith("/dev")
            and not folder.startswith("/proc")
        ):
            folders.append(Path(folder))
    relative = [f for f in folders if f.is_relative_to(tmp_path)]
    assert relative, "the seed should produce relative output folders"
    inside = [f for f in folders if f.is_relative_to(SCENARIOS.parent)]
    assert inside == []


def nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


def test_subprocess_check_of_unrunnable_documents_exits_2_without_traceback(tmp_path):
    doc = copy.deepcopy(BASES["quickstart.toml"])
    cases = {
        "inf.toml": dict(doc, simulation={"dt": 1e-3, "end_time": math.inf}),
        "tiny_dt.toml": dict(doc, simulation={"dt": 5e-324, "end_time": 1.0}),
        "deep.toml": dict(doc, x=nested(40)),
    }
    for name, variant in cases.items():
        path = tmp_path / name
        path.write_text(toml_dumps(variant), encoding="utf-8")
        proc = subprocess.run(
            [sys.executable, "-m", "cosim", "check", str(path)],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=300,
        )
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr and str(path) in proc.stderr, proc.stderr
