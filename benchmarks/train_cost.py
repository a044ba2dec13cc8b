"""Per-step cost of a 20-coach train (one multibody FMU, 80 contacts) against one coach, coupled.

    python benchmarks/train_cost.py [--coaches 20] [--steps 1000] [--repeats 3]

Both systems are the same 3-span bridge (spans long enough for the whole train, every axle on it
throughout) under the library `coach`/`train` of the multibody vehicle FMU, coupled by the real
master with the default coupling (Gauss–Seidel, IQN-ILS, linear predictor) as `cosim run` does.
Timed is the stepping loop (`measure.CoupledSystem.run`, recording on) after an untimed warm-up run
of each (kernel loading, FMU extraction); the cost per step is the difference between a full and a
`SHORT` run over their difference in steps, so that what the first doStep does once (the bridge's
round-off check of its mesh, a first-mode period of steps) does not count. The systems alternate,
`repeats` times, and the medians are compared. The machine may be shared: read the ratios.
1000 steps by default (1 s of the crossing): over 300 steps five idle-machine runs gave ratios of
1.64–2.53, the 280-step difference being as noisy as the effect, and the first 0.3 s is the
train's start-up transient (3.03 iterations per step against 2.76 over 2000 steps).
"""

from __future__ import annotations

import argparse
import json
import statistics

from measure import CoupledSystem
from systems import train_bridge

SPANS = 3
COACH_LENGTH = 25.0  # the library coach's coupled length
SHORT = (
    20  # steps of the run whose time is subtracted: what a run costs once (the bridge's mesh check) cancels
)


def coach_train(n_coaches: int, steps: int, dt: float = 1e-3, speed: float = 20.0) -> dict:
    """`n_coaches` library coaches as one multibody FMU, all axles on a 3-span bridge sized for the longest train."""
    run = speed * dt * steps
    span = (20 * COACH_LENGTH + run + 4.0) / SPANS
    total = span * SPANS
    description = (
        {"library": "coach"} if n_coaches == 1 else {"library": "train", "options": {"n_coaches": n_coaches}}
    )
    return {
        "title": f"{n_coaches} coach(es) on a {SPANS}-span bridge",
        "simulation": {"dt": dt, "end_time": dt * steps},
        "bridge": train_bridge(span, SPANS, n_elements=60),
        "track": {"approach_length": 10.0, "exit_length": 10.0},
        "vehicle": [
            {
                "name": "train",
                "fmu": "builtin:multibody_vehicle",
                "front_axle_start": total - run - 2.0,
                "speed": speed,
                "description": description,
            }
        ],
        "output": {"plots": False},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coaches", type=int, default=20)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()
    systems = {
        "one": CoupledSystem(coach_train(1, args.steps)),
        "train": CoupledSystem(coach_train(args.coaches, args.steps)),
    }
    for system in systems.values():  # kernels compiled or loaded, FMUs extracted: not timed
        system.run("warm-up", record=False, steps=5)
    runs: dict[str, list] = {k: [] for k in systems}
    per_step: dict[str, list[float]] = {k: [] for k in systems}
    for _ in range(args.repeats):
        for label, system in systems.items():
            short, full = system.run(label, steps=SHORT), system.run(label)
            runs[label].append(full)
            per_step[label].append((full.wall - short.wall) / (full.steps - short.steps))
    step = {k: statistics.median(v) for k, v in per_step.items()}
    one, train = runs["one"][-1], runs["train"][-1]  # iterations and shares: the same every repeat
    out = {k: dict(runs[k][-1].as_dict(), per_step_us=1e6 * step[k]) for k in systems}
    out["ratio_per_step"] = step["train"] / step["one"]
    out["ratio_per_iteration"] = out["ratio_per_step"] * one.mean_iterations / train.mean_iterations
    print(f"{'':28}{'1 coach':>12}{f'{args.coaches} coaches':>14}{'ratio':>8}")
    print(f"{'contacts':28}{one.contacts:>12}{train.contacts:>14}")
    print(f"{'iterations per step':28}{one.mean_iterations:>12.2f}{train.mean_iterations:>14.2f}")
    print(
        f"{'per step (us)':28}{1e6 * step['one']:>12.0f}{1e6 * step['train']:>14.0f}{out['ratio_per_step']:>8.2f}"
    )
    print(
        f"{'per iteration (us)':28}{1e6 * step['one'] / one.mean_iterations:>12.0f}"
        f"{1e6 * step['train'] / train.mean_iterations:>14.0f}{out['ratio_per_iteration']:>8.2f}"
    )
    for key in sorted(set(one.shares) | set(train.shares)):
        print(f"  share {key:20}{one.shares.get(key, 0.0):>12.1%}{train.shares.get(key, 0.0):>14.1%}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
