"""A run stopped mid-chunk (Ctrl-C, a crash) keeps what a run of the same steps gives: the rows,
the step records, the summary's extrema, convergence and contact figures (the recorder and the
contact monitor process their last partial chunk in the run's `finally`)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from test_results_streaming import SCENARIO, read_rows

import cosim

STOP = 50  # steps done before the interruption: not a multiple of the chunk (512) or of 16


def scenario():
    doc = copy.deepcopy(SCENARIO)
    # a rigid moving mass entering the bridge: a support crossing (an impulse) within the window
    doc["vehicle"][0].update(front_axle_start=-0.5, parameters={"model": "moving_mass", "body_mass": 5750.0})
    return doc


def test_interrupted_run_summarises_every_step_it_computed(tmp_path, monkeypatch):
    from cosim.master import Master

    short = scenario()
    short["simulation"]["end_time"] = STOP * short["simulation"]["dt"]
    done = cosim.run(short, output_dir=tmp_path / "short")
    assert done.completed and len(done.time) == STOP + 1

    original = Master.step

    def step_then_interrupt(self, *args, **kwargs):
        if self.steps == STOP:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Master, "step", step_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        cosim.run(scenario(), output_dir=tmp_path / "stopped")
    stopped = json.loads((tmp_path / "stopped" / "summary.json").read_text())
    assert stopped["status"] == "interrupted" and stopped["time"]["steps_done"] == STOP
    for name in ("results.csv", "steps.csv"):
        a, b = (read_rows(tmp_path / folder / name)[1] for folder in ("short", "stopped"))
        assert np.array_equal(a, b, equal_nan=True), name
    full = done.summary
    assert full["contact"]["wheels"][0]["impulses"], "the window must hold an impulse"
    assert json.dumps(stopped["contact"]) == json.dumps(json.loads(json.dumps(full["contact"])))
    assert stopped["bridge"]["spans"] == json.loads(json.dumps(full["bridge"]["spans"]))
    assert stopped["vehicles"] == json.loads(json.dumps(full["vehicles"]))
    for key in ("steps", "mean_iterations", "max_iterations", "max_residual", "rollbacks"):
        assert stopped["convergence"][key] == full["convergence"][key], key
