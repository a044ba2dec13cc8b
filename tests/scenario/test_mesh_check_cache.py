"""The planner's mesh self-check (cosim/scenario/system.py, `check_bridge_mesh`) remembers passes.

Every run of a builtin-bridge scenario checked its mesh for round-off before anything ran (one
first-mode period of a static equilibrium, ~40 ms for Example 2). A pass is now remembered by the
core's `check_model_once` (in the process and on disk, under a hash of the model's matrices, mesh,
integrator, dt and the check's sources): the same model at the same dt is not checked again, a
different one is, and a failure is never remembered (refused every time).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from vbi_fmus.bridge.vbi_bridge import conditioning

from cosim.errors import ScenarioError
from cosim.scenario.cores import bridge_parameters
from cosim.scenario.loader import load_scenario
from cosim.scenario.system import check_bridge_mesh

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def checks(monkeypatch, tmp_path):
    """Models the core's check_model was run on, with an empty memo and its markers in tmp_path."""
    monkeypatch.setattr(conditioning, "_marker", lambda key: tmp_path / "roundoff-checks" / key)
    monkeypatch.setattr(conditioning, "_PASSED", set(), raising=False)
    seen = []
    original = conditioning.check_model

    def counted(model, h):
        seen.append((model.beam.mesh.n_elements, h))
        return original(model, h)

    monkeypatch.setattr(conditioning, "check_model", counted)
    return seen


def _parameters():
    doc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    return bridge_parameters(doc.cases[0].scenario)


def test_a_pass_is_remembered_for_the_same_model_and_dt(checks):
    p = _parameters()
    check_bridge_mesh(p, 1e-3, "here:")
    check_bridge_mesh(p, 1e-3, "here:")
    assert checks == [(p.n_elements, 1e-3)]


def test_another_dt_or_mesh_is_checked_again(checks):
    p = _parameters()
    check_bridge_mesh(p, 1e-3, "here:")
    check_bridge_mesh(p, 5e-4, "here:")
    finer = replace(p, n_elements=2 * p.n_elements)
    check_bridge_mesh(finer, 1e-3, "here:")
    assert checks == [(p.n_elements, 1e-3), (p.n_elements, 5e-4), (finer.n_elements, 1e-3)]


def test_an_unsound_mesh_is_refused_every_time(checks, monkeypatch):
    def unsound(model, h):
        checks.append((model.beam.mesh.n_elements, h))
        raise conditioning.MeshRoundoffError("mesh of 20 elements is not sound for dt = 0.001 s")

    monkeypatch.setattr(conditioning, "check_model", unsound)
    p = _parameters()
    for _ in range(2):
        with pytest.raises(ScenarioError, match=r"here: bridge.parameters.n_elements: mesh of 20 elements"):
            check_bridge_mesh(p, 1e-3, "here:")
    assert len(checks) == 2
