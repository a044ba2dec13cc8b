"""VBI-2D's four verification cases, ours (whole process) against VBI-2D under GNU Octave.

    python benchmarks/vbi2d.py [--vbi2d DIR] [--elements 40] [--dt 1e-4] [--repeats 3]

The cases are those of VBI-2D's `V02_Numerical_runs_of_verification_examples.m` (D. Cantero,
github.com/DanielCanteroNTNU/VBI-2D): a 5750 kg sprung mass on a 1595 kN/m spring crossing a 25 m
simply supported "Y" beam (E = 3.5e10 Pa, I = 1.3901 m⁴, 18358 kg/m from its table, undamped)
at 25 m/s, (A) on a smooth road, (B) over a 10 mm ramp from L/3 to L/2, (C) the same with a
40e4 N s/m dashpot, (D) the same entering 1 m before the beam (VBI-2D; ours starts at the bridge)
and accelerating at 10 m/s² from the bridge on. Same mesh and time step on both sides, both Newmark
average acceleration; each run is a fresh process (start-up included), the two sides alternating.

VBI-2D runs where `octave` is on the PATH and `--vbi2d` (or `$VBI2D_DIR`) is a checkout of it;
otherwise that column is skipped with a message and only our times are printed. With both, the
table also gives the largest mid-span displacement difference over the common time span (times
counted from the wheel's arrival at the bridge), relative to VBI-2D's peak. VBI-2D solves the coupled
system monolithically; it is run through `A02_Calculations` with its inputs set as V02 sets them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import tomli_w

from cosim.results import load_results

SPAN = 25.0
BEAM = {"E": 3.5e10, "I": 1.3901, "mass_per_length": 18358.0}  # VBI-2D B51 table, type Y, 25 m
CAR = {"mass": 5750.0, "stiffness": 1595e3, "damping": 40e4, "speed": 25.0}
RAMP = (SPAN / 3, SPAN / 2, 0.01)  # start, end, height (m)
# Every case of ours starts with the wheel at the bridge: VBI-2D's case D approaches for 1 m at constant
# speed and accelerates only from x = 0 (its B07/B43), while the builtin vehicle's acceleration is
# constant from the start; the approach on a smooth road adds nothing (the car rests on its spring)
OUR_FRONT_AXLE_START = 0.0
CASES = {  # name: (ramp, damping, acceleration) as VBI-2D's Opt.ramp_on, damp_on, acc_on
    "A_sprung": (False, False, False),
    "B_ramp": (True, False, False),
    "C_ramp_damped": (True, True, False),
    "D_ramp_damped_accelerating": (True, True, True),
}


def scenario(case: str, n_elements: int, dt: float, folder: Path) -> dict:
    """Our scenario of one case (a ramp is a CSV irregularity table beside it)."""
    ramp, damped, accelerating = CASES[case]
    track: dict = {"irregularity": {"kind": "none"}, "ballast": {"kind": "rigid"}}
    if ramp:
        start, end, height = RAMP
        (folder / "ramp.csv").write_text(
            f"x,r\n-100,0\n{start!r},0\n{end!r},{height!r}\n{SPAN + 100},{height!r}\n"
        )
        track["irregularity"] = {"kind": "table", "file": "ramp.csv"}
    vehicle = {
        "name": "car",
        "fmu": "builtin:vehicle",
        "front_axle_start": OUR_FRONT_AXLE_START,
        "speed": CAR["speed"],
        "axle_offsets": [0.0],
        "parameters": {
            "model": "moving_vehicle",
            "body_mass": CAR["mass"],
            "suspension_stiffness": CAR["stiffness"],
            "suspension_damping": CAR["damping"] if damped else 0.0,
            "wheel_mass": 0.0,
        },
    }
    if accelerating:
        vehicle["acceleration"] = 10.0
    return {
        "schema_version": 1,
        "title": f"VBI-2D verification case {case}",
        "simulation": {"dt": dt, "end": "last_axle_off_bridge"},
        "bridge": {
            "fmu": "builtin:bridge",
            "parameters": {
                "span_length": [SPAN],
                "EI": [BEAM["E"] * BEAM["I"]],
                "mass_per_length": [BEAM["mass_per_length"]],
                "n_elements": n_elements,
                "initial_state": "rest",
            },
        },
        "track": track,
        "vehicle": [vehicle],
        "output": {"plots": False},
    }


# MATLAB's `fields` (an alias of fieldnames, used by VBI-2D's B47_LoadEffectsMax) is missing in Octave
OCTAVE_SHIMS = {"fields.m": "function names = fields(s)\n  names = fieldnames(s);\nend\n"}


def vbi2d_entry_time(case: str) -> float:
    """Time at which VBI-2D's wheel reaches the bridge (its clock starts at Veh.Pos.x0)."""
    return -vbi2d_x0(case) / CAR["speed"]


def vbi2d_x0(case: str) -> float:
    """V02 starts case D 1 m before the bridge; its acceleration only begins at the bridge (B07, B43)."""
    return -1.0 if CASES[case][2] else 0.0


def octave_driver(case: str, n_elements: int, dt: float, vbi2d: Path, shims: Path, out: Path) -> str:
    """An Octave script setting VBI-2D's inputs as its V02 script does, with our mesh and dt.

    Written out: columns t (VBI-2D's clock, t = 0 with the wheel at Veh.Pos.x0) and the mid-span
    displacement (upward positive, as ours: VBI-2D's gravity is -9.81)."""
    ramp, damped, accelerating = CASES[case]
    start, end, height = RAMP
    main = "A02_Calculations" if (vbi2d / "A02_Calculations.m").is_file() else "A02_VBI_calculations"
    profile = "Calc.Profile.type = 0;"
    if ramp:
        profile = (
            f"Calc.Profile.type = 4; Calc.Profile.ramp_loc_x_0 = {start!r};"
            f" Calc.Profile.ramp_loc_x_end = {end!r}; Calc.Profile.ramp_height = {height!r};"
        )
    # V02's Veh.Pos.a starts the acceleration when the wheel reaches the bridge; show_progress_every_s
    # = Inf because VBI-2D's progress line calls round(x, 2), which Octave's round does not take
    return f"""
addpath('{shims}'); addpath('{vbi2d}'); addpath('{vbi2d / "Functions"}');
cd('{vbi2d}');
Veh(1).Model.type = 'Sprung_mass'; Veh(1).Prop.mGj = {CAR["mass"]!r}; Veh(1).Prop.kTk = {CAR["stiffness"]!r};
Veh(1).Prop.cTk = {CAR["damping"] if damped else 0.0!r};
Veh(1).Pos.x0 = {vbi2d_x0(case)!r}; Veh(1).Pos.vel = {CAR["speed"]!r};
{"Veh(1).Pos.a = 10;" if accelerating else ""}
Beam.Prop.type = 'Y'; Beam.Prop.Lb = {SPAN!r}; Beam.Prop.damp_per = 0;
Beam.BC.loc = [0, Beam.Prop.Lb]; Beam.BC.vert_stiff = [Inf, Inf]; Beam.BC.rot_stiff = [0, 0];
Beam.Mesh.Ele.num = {n_elements};
{profile}
Calc.Solver.t_steps_per_second = {round(1 / dt)};
Calc.Opt.verbose = 0; Calc.Opt.show_progress_every_s = Inf;
{main};
data = [Calc.Solver.t_beam(:), Sol.Beam.Disp.value_xt(Beam.Mesh.Node.at_mid_span, :)(:)];
save('-ascii', '{out}', 'data');
"""


def timed(cmd: list[str], cwd: Path, env: dict | None = None) -> float:
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return wall


def prepare_ours(case: str, n_elements: int, dt: float, work: Path) -> tuple[list[str], Path]:
    """Our case as a scenario folder and the `cosim run` command (a whole process per run)."""
    folder = work / f"ours_{case}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.toml").write_bytes(tomli_w.dumps(scenario(case, n_elements, dt, folder)).encode())
    return [sys.executable, "-m", "cosim", "run", "case.toml", "-o", "out", "--no-progress", "-q"], folder


def ours_series(case: str, folder: Path) -> np.ndarray:
    """Columns: time since the wheel reached the bridge, mid-span displacement."""
    summary = json.loads((folder / "out" / "summary.json").read_text())
    if summary["convergence"]["unconverged_steps"]:
        raise RuntimeError(f"{case}: {summary['convergence']['unconverged_steps']} unconverged steps")
    result = load_results(folder / "out")
    entry = -OUR_FRONT_AXLE_START / CAR["speed"]
    return np.column_stack([result.time - entry, result["bridge.midspan_displacement[0]"]])


def prepare_vbi2d(case: str, n_elements: int, dt: float, work: Path, vbi2d: Path) -> tuple[list[str], Path]:
    """VBI-2D's case as an Octave script (shims beside it) and the command running it."""
    shims = work / "octave_shims"
    shims.mkdir(exist_ok=True)
    for name, text in OCTAVE_SHIMS.items():
        (shims / name).write_text(text)
    out = work / f"vbi2d_{case}.txt"
    script = work / f"vbi2d_{case}.m"
    script.write_text(octave_driver(case, n_elements, dt, vbi2d, shims, out))
    return ["octave", "--no-gui", "--no-window-system", "--quiet", str(script)], out


def vbi2d_series(case: str, out: Path) -> np.ndarray:
    """Columns: time since the wheel reached the bridge, mid-span displacement."""
    data = np.loadtxt(out)
    return np.column_stack([data[:, 0] - vbi2d_entry_time(case), data[:, 1]])


def compare(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest mid-span displacement difference over the common time span, relative to VBI-2D's peak."""
    end = min(ours[-1, 0], theirs[-1, 0])
    keep = (ours[:, 0] >= max(0.0, theirs[0, 0])) & (ours[:, 0] <= end)
    theirs_u = np.interp(ours[keep, 0], theirs[:, 0], theirs[:, 1])
    return float(np.abs(theirs_u - ours[keep, 1]).max() / np.abs(theirs[:, 1]).max())


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vbi2d", type=Path, default=os.environ.get("VBI2D_DIR"), help="a VBI-2D checkout")
    parser.add_argument("--elements", type=int, default=40)
    parser.add_argument("--dt", type=float, default=1e-4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    args = parser.parse_args(argv)
    skip = None
    if shutil.which("octave") is None:
        skip = "octave is not on the PATH"
    elif args.vbi2d is None or not Path(args.vbi2d).is_dir():
        skip = "no VBI-2D checkout (--vbi2d DIR or $VBI2D_DIR)"
    if skip:
        print(f"VBI-2D comparison skipped: {skip}; timing ours only")
    rows = []
    with tempfile.TemporaryDirectory(prefix="vbi2d-bench-") as tmp:
        work = Path(tmp)
        for case in args.cases:
            ours_cmd, folder = prepare_ours(case, args.elements, args.dt, work)
            if not skip:
                vbi2d = Path(args.vbi2d).resolve()
                theirs_cmd, out = prepare_vbi2d(case, args.elements, args.dt, work, vbi2d)
            ours_walls, theirs_walls = [], []
            for _ in range(args.repeats):  # the two sides alternate: both see the same machine load
                ours_walls.append(timed(ours_cmd, folder))
                if not skip:
                    theirs_walls.append(timed(theirs_cmd, work))
            series = ours_series(case, folder)
            row = {"case": case, "steps": len(series), "ours_s": statistics.median(ours_walls)}
            if not skip:
                ref = vbi2d_series(case, out)
                theirs = statistics.median(theirs_walls)
                row.update(vbi2d_steps=len(ref), vbi2d_s=theirs, ratio=theirs / row["ours_s"])
                row.update(rel_diff=compare(series, ref))
            rows.append(row)
            print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    return rows


if __name__ == "__main__":
    main()
