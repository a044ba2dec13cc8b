"""A completed run exits 0: pythonfmu's exit-time use-after-free is defused (cosim/pythonfmu_exit.py).

Root cause (valgrind on the unfixed exit path): pythonfmu 0.7's `finalizePythonInterpreter`,
run by `_dl_fini` as a library destructor, reads and decrements the use count of its
`shared_ptr<PyState>` control block after the static destructor run by `__run_exit_handlers`
freed that 128-byte block; glibc aborts ("corrupted double-linked list", exit 134) when the freed
chunk is in a doubly linked bin. We call the exported finaliser ourselves at Python exit.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def environment() -> dict:
    """The FMUs through their binaries: the exit-time flaw is the export library's."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", COSIM_FMI_RUNTIME="binary")
    env.setdefault("COSIM_CACHE", str(ROOT / ".cosim-cache"))
    return env


def test_the_finaliser_releases_the_loaded_pythonfmu_library_and_loading_still_works(tmp_path):
    script = textwrap.dedent("""
        from cosim import pythonfmu_exit
        from cosim.build import build_fmu
        from cosim.fmu import FmuInstance

        def load_and_free():
            for kind in ("bridge", "vehicle"):
                FmuInstance.load(build_fmu(kind), name=kind).terminate()

        load_and_free()
        done = pythonfmu_exit.finalise_loaded()
        print(sorted(p.rsplit("/", 1)[1] for p in done))
        load_and_free()            # a new guard is made on demand and released again at exit
        print("again", len(pythonfmu_exit.finalise_loaded()))
    """)
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=environment(),
        cwd=tmp_path,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    first, again = proc.stdout.split("\n")[:2]
    # the first pythonfmu library loaded stays loaded (NODELETE); a later one is unloaded by dlclose
    assert first == "['VbiBridge.so']" and again == "again 1", proc.stdout


@pytest.mark.slow
def test_the_full_cli_exits_0_repeatedly_under_cpu_load(tmp_path):
    """`cosim run` with the progress bar and plots, a busy loop beside it, three times."""
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        for k in range(3):
            out = tmp_path / f"run{k}"
            proc = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "cosim",
                    "run",
                    str(ROOT / "scenarios" / "quickstart.toml"),
                    "-o",
                    str(out),
                ],
                capture_output=True,
                text=True,
                env=environment(),
                cwd=tmp_path,
                timeout=900,
            )
            assert proc.returncode == 0, f"run {k}: exit {proc.returncode}\n{proc.stderr[-2000:]}"
            assert (out / "summary.json").exists() and list(out.glob("*.png"))
    finally:
        busy.kill()
        busy.wait()
