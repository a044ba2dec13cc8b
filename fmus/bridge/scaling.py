"""Per-step cost of the bridge core against the number of elements (about linear).

Run `python -m vbi_fmus.bridge.scaling`. Prints the median time per step of the Newmark update alone
and of a full model step with moving contacts, for 20, 200 and 2000 elements, and the ratios to
the 20-element case.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

SPEED, FORCE, H = 27.78, 1.0e5, 1e-3


def per_step(function, steps: int, repeats: int = 5, clock=time.perf_counter) -> float:
    """Median over `repeats` of the mean seconds (of `clock`) per call of function(k), k = 0 … steps-1."""
    samples = []
    for _ in range(repeats):
        start = clock()
        for k in range(steps):
            function(k)
        samples.append((clock() - start) / steps)
    return float(np.median(samples))


def measure(n_elements: int, n_contacts: int, steps: int) -> tuple[float, float]:
    model = BridgeParameters(n_elements=n_elements, n_contacts=n_contacts).build()
    x = np.linspace(-20.0, 20.0, n_contacts)
    force = np.full(n_contacts, FORCE)
    model.initialize(x, force)
    load = np.zeros(model.beam.n_free)
    integrator = model.integrator
    newmark = per_step(lambda k: integrator.step(model.u, model.v, model.a, load, H), steps)
    model.initialize(x, force)
    full = per_step(lambda k: model.step(H, x + SPEED * H * k, force), steps)
    return newmark, full


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contacts", type=int, default=8)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()
    rows = [(n, *measure(n, args.contacts, args.steps)) for n in (20, 200, 2000)]
    base = rows[0]
    print(
        f"{'elements':>8} {'newmark µs':>11} {'ratio':>6} {'step µs':>9} {'ratio':>6}   ({args.contacts} contacts)"
    )
    for n, newmark, full in rows:
        print(
            f"{n:>8} {1e6 * newmark:>11.1f} {newmark / base[1]:>6.2f} {1e6 * full:>9.1f} {full / base[2]:>6.2f}"
        )


if __name__ == "__main__":
    main()
