"""`cosim run` does not garbage-collect its start-up heap (cosim/garbage_collection.py).

Full collections over the ~170k objects start-up leaves (numpy, scipy, numba, pydantic, the FMUs)
cost about a second of each Example 2 process, during start-up and again at interpreter exit. The
command now runs start-up with the collector off, freezes that heap before the first step and
collects again in the loop, and freezes the heap at exit. Checked: the state machine itself (and
that it restores the caller's collector, also after an error), and in a fresh interpreter that a
run makes no full collection, collects in its stepping loop, and leaves its heap frozen for exit.
"""

from __future__ import annotations

import gc
import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import garbage_collection as collection

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def collector():
    """Restore the collector of this test process whatever a test does."""
    enabled = gc.isenabled()
    yield
    gc.unfreeze()
    (gc.enable if enabled else gc.disable)()


def test_deferred_turns_collection_off_until_stepping_then_restores_it(collector):
    gc.enable()
    with collection.deferred():
        assert not gc.isenabled()
        collection.stepping()
        assert gc.isenabled() and gc.get_freeze_count() > 0
        collection.stepping()  # once only: a second case's start-up is not frozen again
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_an_error_during_start_up_restores_the_collector(collector):
    gc.enable()
    with pytest.raises(RuntimeError), collection.deferred():
        raise RuntimeError("a scenario error")
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.disable()  # a caller that had the collector off keeps it off
    with collection.deferred():
        collection.stepping()
    assert not gc.isenabled() and gc.get_freeze_count() == 0


def test_outside_a_cosim_run_stepping_changes_nothing(collector):
    gc.enable()
    collection.stepping()
    assert gc.isenabled() and gc.get_freeze_count() == 0


# a short Example 2 run through the command in a fresh interpreter, recording every collection
# (generation, and whether it ran inside the stepping loop); then the exit handlers, and the heap
# they leave frozen for the interpreter's finalisation
RUN = """
import atexit, gc, json, sys
import cosim.master
seen = []
stepping = [False]
gc.callbacks.append(lambda phase, info: seen.append((info["generation"], stepping[0])) if phase == "start" else None)
step = cosim.master.Master.step
def counted(self, *args, **kwargs):
    stepping[0] = True
    return step(self, *args, **kwargs)
cosim.master.Master.step = counted
from cosim.cli import main
main(["run", sys.argv[1], "--case", "moving_vehicle_ballast", "--no-plots", "-q", "-o", sys.argv[2],
      "--set", "simulation.end_time=0.05", "--set", "vehicle[0].front_axle_start=0.5"])
atexit._run_exitfuncs()
print(json.dumps({"collections": seen, "frozen_at_exit": gc.get_freeze_count()}))
"""


def test_a_run_makes_no_full_collection_and_leaves_its_heap_frozen_for_exit(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", RUN, str(ROOT / "scenarios" / "paper_example2.toml"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    generations = [g for g, _ in found["collections"]]
    assert 2 not in generations, found["collections"]
    assert any(in_loop for _, in_loop in found["collections"])  # the loop still collects its cycles
    assert found["frozen_at_exit"] > 100_000
    assert (tmp_path / "moving_vehicle_ballast" / "results.csv").is_file()
