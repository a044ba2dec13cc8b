"""A plain `cosim run` imports only what it uses (start-up time of every run, issue 14).

Plots, the design checks, SSP, the sweep machinery, pandas, dask and openseespy are imported only
by the features that need them; `import cosim` and `import cosim.run` stay standard library only.
Each check runs in a fresh interpreter (this one has imported everything already).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# what a run without [design], plots, SSP, sweeps or --plot does not need
NOT_IN_A_PLAIN_RUN = (
    "cosim.design",
    "cosim.plots",
    "cosim.plots_engineering",
    "cosim.ssp",
    "cosim.ssp_system",
    "cosim.osp",
    "cosim.one_way",
    "cosim.error_estimate",
    "cosim.sweep.runner",
    "cosim.sweep.case",
    "cosim.sweep.spec",
    "cosim.sweep.plots",
    "cosim.sweep.statics",
    "matplotlib",
    "pandas",
    "dask",
    "distributed",
    "openseespy",
)

# Example 2 on ballast, cut to 20 steps with the vehicle already on the bridge
RUN = """
import json, sys
from cosim.cli import main
try:
    main(["run", sys.argv[1], "--case", "moving_vehicle_ballast", "--no-plots", "-q", "-o", sys.argv[2],
          "--set", "simulation.end_time=0.002", "--set", "vehicle[0].front_axle_start=0.5"])
finally:
    print(json.dumps(sorted(sys.modules)))
"""


def _modules(code: str, *args: str) -> set[str]:
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


def _loaded(modules: set[str], prefixes) -> list[str]:
    return sorted(m for m in modules if any(m == p or m.startswith(p + ".") for p in prefixes))


def test_a_plain_run_imports_none_of_the_optional_features(tmp_path):
    modules = _modules(RUN, str(ROOT / "scenarios" / "paper_example2.toml"), str(tmp_path / "out"))
    assert "cosim.master" in modules and "cosim.results" in modules  # it did run
    assert (tmp_path / "out" / "moving_vehicle_ballast" / "results.csv").is_file()
    assert _loaded(modules, NOT_IN_A_PLAIN_RUN) == []


def test_import_cosim_run_is_standard_library_only():
    modules = _modules("import json, sys; import cosim.run; print(json.dumps(sorted(sys.modules)))")
    assert _loaded(modules, ("numpy", "scipy", "pydantic", "click", "fmpy", "numba", "rich")) == []
    assert sorted(m for m in modules if m.startswith("cosim")) == ["cosim", "cosim.errors", "cosim.run"]
