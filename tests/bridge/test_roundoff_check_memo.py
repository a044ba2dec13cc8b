"""The bridge's round-off self-check (conditioning.py) runs once per model and step size, not once
per instance and process: a pass is remembered in the process and on disk (`check_model_once`).

Every process ran the check (one first-mode period: ~70 ms for a 40-element span at 1e-4 s) for
each bridge it made, the capability probe's throwaway instance included. The same matrices at the
same h are not checked again; another h or mesh is; a failure is raised every time; and skipping
the check changes no bit of the motion.
"""

from __future__ import annotations

import numpy as np
import pytest
from vbi_fmus.bridge.vbi_bridge import BridgeModel, conditioning
from vbi_fmus.bridge.vbi_bridge.beam import Beam
from vbi_fmus.bridge.vbi_bridge.mesh import uniform_mesh

SPAN, EI, MASS = 25.0, 2.87e9, 2303.0


def _model(n_elements: int = 10) -> BridgeModel:
    return BridgeModel(Beam(uniform_mesh([SPAN], n_elements), [EI], [MASS]))


def _crossing(model: BridgeModel, h: float, steps: int = 20) -> np.ndarray:
    model.initialize(np.array([2.0]), np.array([1e5]))
    for k in range(steps):
        model.step(h, np.array([2.0 + 0.03 * k]), np.array([1e5]))
    return model.u.copy()


@pytest.fixture
def checks(monkeypatch, tmp_path):
    """(elements, h) of every check run, with an empty memo and the disk cache in tmp_path."""
    monkeypatch.setattr(conditioning, "_marker", lambda key: tmp_path / "roundoff-checks" / key)
    monkeypatch.setattr(conditioning, "_PASSED", set(), raising=False)
    seen = []
    original = conditioning.check_model

    def counted(model, h):
        seen.append((model.beam.mesh.n_elements, h))
        return original(model, h)

    monkeypatch.setattr(conditioning, "check_model", counted)
    return seen


def test_a_second_instance_of_the_same_model_is_not_checked_again(checks):
    _crossing(_model(), 1e-3)
    _crossing(_model(), 1e-3)
    assert checks == [(10, 1e-3)]


def test_another_step_size_or_mesh_is_checked(checks):
    _crossing(_model(), 1e-3)
    _crossing(_model(), 5e-4)
    _crossing(_model(12), 1e-3)
    assert checks == [(10, 1e-3), (10, 5e-4), (12, 1e-3)]


def test_a_pass_is_remembered_by_the_next_process(checks, monkeypatch, tmp_path):
    _crossing(_model(), 1e-3)
    monkeypatch.setattr(
        conditioning, "_PASSED", set(), raising=False
    )  # a new process: only the disk remembers
    _crossing(_model(), 1e-3)
    assert checks == [(10, 1e-3)]
    for marker in (tmp_path / "roundoff-checks").iterdir():
        marker.unlink()
    monkeypatch.setattr(conditioning, "_PASSED", set(), raising=False)
    _crossing(_model(), 1e-3)
    assert checks == [(10, 1e-3), (10, 1e-3)]


def test_a_failure_is_raised_every_time(checks, monkeypatch):
    def unsound(model, h):
        checks.append((model.beam.mesh.n_elements, h))
        raise conditioning.MeshRoundoffError("not sound")

    monkeypatch.setattr(conditioning, "check_model", unsound)
    for _ in range(2):
        with pytest.raises(conditioning.MeshRoundoffError):
            _crossing(_model(), 1e-3)
    assert len(checks) == 2


def test_skipping_the_check_changes_no_bit_of_the_motion(checks):
    checked = _crossing(_model(), 1e-3)
    skipped = _crossing(_model(), 1e-3)
    assert checks == [(10, 1e-3)]
    assert checked.tobytes() == skipped.tobytes()
