"""Parameter studies: a base scenario and parameters to vary, run case by case on Dask."""

from cosim.sweep.runner import SweepOutcome, run_sweep
from cosim.sweep.spec import SweepCase, SweepPlan, load_sweep

__all__ = ["SweepCase", "SweepOutcome", "SweepPlan", "load_sweep", "run_sweep"]
