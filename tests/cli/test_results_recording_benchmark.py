"""benchmarks/recording_cost.py keeps working (a tiny run of each system; no timing is asserted)."""

from __future__ import annotations

import recording_cost


def test_recording_cost_benchmark_runs_both_systems(capsys):
    assert recording_cost.main(["--rounds", "1", "--scale", "0.02"]) == 0
    out = capsys.readouterr().out
    assert "example2: 160 steps, 16 columns, 2 wheels" in out
    assert "train: 40 steps" in out and "80 wheels" in out
