"""`cosim run` reads and validates its scenario once (cosim/cli.py -> cosim.run.run_document).

The CLI loads the document to name the output folder it reports; the run used to load and
validate the file a second time.
"""

from __future__ import annotations

from pathlib import Path

from cosim.cli import main
from cosim.scenario import loader

ROOT = Path(__file__).resolve().parents[2]


def test_cosim_run_loads_the_scenario_once(tmp_path, monkeypatch, capsys):
    calls = []
    original = loader.load_scenario

    def counted(*args, **kwargs):
        calls.append(args[0])
        return original(*args, **kwargs)

    monkeypatch.setattr(loader, "load_scenario", counted)
    scenario = ROOT / "scenarios" / "paper_example2.toml"
    main(
        # not -q: that would leave the `cosim` logger quiet for the tests after this one
        [
            "run",
            str(scenario),
            "--case",
            "moving_vehicle_ballast",
            "--no-plots",
            "--no-progress",
            "-o",
            str(tmp_path),
        ]
        + ["--set", "simulation.end_time=0.002", "--set", "vehicle[0].front_axle_start=0.5"]
    )
    assert calls == [scenario]
    assert (tmp_path / "moving_vehicle_ballast" / "results.csv").is_file()
    assert f"results written to {tmp_path}" in capsys.readouterr().out
