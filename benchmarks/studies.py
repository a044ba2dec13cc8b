"""The five benchmark studies; each returns a list of table rows (dicts) for the report.

`Settings` holds what --quick shortens: repeats, simulated windows, the sizes of the scaling runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import monolithic as mo
import numpy as np
import systems
from measure import CoupledSystem, Measurement, median_of, timed, tolerance_options

SCHEMES = ("gauss_seidel", "jacobi")
ACCELERATIONS = ("constant", "aitken", "iqn_ils")
# the recommended coupling for our FMUs (and the one timed against the monolithic solve)
BEST = {"scheme": "gauss_seidel", "acceleration": "iqn_ils"}
AGREEMENT = 1e-6


@dataclass(frozen=True)
class Settings:
    repeats: int = 3
    front_axle_start: float = -20.0  # m, Example 2's start (closer = shorter runs, for tests)
    example2_end: float = 1.910  # s, the paper's window
    matrix_front: float = -2.0  # m: the scheme matrix starts Example 2's vehicle 2 m before the bridge ...
    matrix_end: float = 0.3  # s: ... so that 0.3 s see both axles enter (0.024 s, 0.21 s)
    heavy_end: float = 1.0  # s of the heavy-vehicle crossing (dt 1e-3)
    tolerances: tuple[float, ...] = (1e-6, 1e-8, 1e-10)
    elements: tuple[int, ...] = (20, 200, 2000)
    cars: tuple[tuple[int, int], ...] = ((1, 2), (4, 4), (16, 4))  # (cars, axles per car)
    scaling_steps: int = 300
    accuracy_end: float = 1.910
    accuracy_dts: tuple[float, ...] = (4e-4, 2e-4, 1e-4, 5e-5)
    reference_dt: float = 1.25e-5
    heavy_accuracy_dts: tuple[float, ...] = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)
    heavy_reference_dt: float = 3.125e-5


QUICK = Settings(
    repeats=1,
    example2_end=0.3,
    matrix_end=0.15,
    heavy_end=0.3,
    tolerances=(1e-6, 1e-10),
    elements=(20, 200, 2000),
    cars=((1, 2), (4, 4), (16, 4)),
    scaling_steps=40,
    accuracy_end=0.3,
    accuracy_dts=(4e-4, 2e-4, 1e-4),
    reference_dt=2.5e-5,
    heavy_accuracy_dts=(4e-3, 2e-3, 1e-3),
    heavy_reference_dt=2.5e-4,
)


# ------------------------------------------------------------------------------------ 1. vs monolithic


def peak_relative_error(values: np.ndarray, reference: np.ndarray) -> float:
    """max |values − reference| / max |reference| (the 'peak error' of the report)."""
    return float(np.max(np.abs(values - reference)) / np.max(np.abs(reference)))


def versus_monolithic(s: Settings) -> tuple[list[dict], Measurement]:
    """Example 2: co-simulation (as the scenario configures it, and the recommended coupling) vs monolithic."""
    doc = systems.example2(end_time=s.example2_end, front_axle_start=s.front_axle_start)
    mono_wall, ref = timed(s.repeats, lambda: mo.solve(*systems.monolithic_example2(doc)))
    system = CoupledSystem(doc)
    variants = [
        ("scenario file (GS, Aitken, eps 1e-12 m)", {}),
        ("GS + IQN-ILS, tol 1e-10", dict(BEST, **tolerance_options(1e-10))),
    ]
    rows, best = [], None
    for label, options in variants:
        m = median_of(s.repeats, lambda: system.run(label, **options))
        rows.append(
            dict(
                what=label,
                steps=m.steps,
                cosim_s=m.wall,
                monolithic_s=mono_wall,
                ratio=m.wall / mono_wall,
                mean_iterations=m.mean_iterations,
                **{
                    f"agreement_{k}": agreement(m, ref, k)
                    for k in ("midspan_displacement", "midspan_acceleration", "contact_force")
                },
            )
        )
        rows[-1]["agrees_1e-6"] = all(
            rows[-1][f"agreement_{k}"] <= AGREEMENT for k in ("midspan_displacement", "contact_force")
        )
        best = m
    rows.insert(
        0,
        dict(
            what="monolithic (benchmarks/monolithic.py)",
            steps=len(ref.time) - 1,
            cosim_s=math.nan,
            monolithic_s=mono_wall,
            ratio=1.0,
            mean_iterations=math.nan,
        ),
    )
    return rows, best


def agreement(m: Measurement, ref, quantity: str) -> float:
    """Peak-relative difference of one co-simulated quantity from the monolithic solve (same dt)."""
    if quantity == "contact_force":
        cols = sorted(k for k in m.series if k.startswith("car.force["))
        ours = np.column_stack([m.series[k] for k in cols])
        theirs = ref.contact_force
    else:
        ours = m.series[f"bridge.{quantity}[0]"]
        theirs = getattr(ref, quantity)[:, 0]
    n = min(len(ours), len(theirs))
    return peak_relative_error(ours[:n], theirs[:n])


# ------------------------------------------------------------------------------------ 2. schemes


def run_row(system: str, m: Measurement, **columns) -> dict:
    """A table row of one run: the system, `columns`, then what the run cost and how it ended."""
    return dict(
        system=system,
        **columns,
        steps=m.steps,
        mean_iterations=m.mean_iterations,
        wall_s=m.wall,
        failure=m.failure,
    )


def scheme_matrix(s: Settings) -> list[dict]:
    """Iterations and wall time of every scheme x acceleration x tolerance on two systems."""
    rows = []
    cases = [
        ("Example 2", systems.example2(end_time=s.matrix_end, front_axle_start=s.matrix_front)),
        ("heavy on light", systems.heavy_on_light(end_time=s.heavy_end)),
    ]
    for system_name, doc in cases:
        system = CoupledSystem(doc)
        combos = [("gauss_seidel", "none")] + [(sc, ac) for sc in SCHEMES for ac in ACCELERATIONS]
        for tol in s.tolerances:
            for scheme, accel in combos:
                options = dict(
                    scheme=scheme, acceleration=accel, max_iterations=100, **tolerance_options(tol)
                )
                label = f"{scheme}/{accel}"
                m = median_of(s.repeats, lambda: system.run(label, record=False, **options))
                rows.append(
                    run_row(
                        system_name,
                        m,
                        tolerance=tol,
                        scheme=scheme,
                        acceleration=accel,
                        max_iterations=m.max_iterations,
                        per_step_us=1e6 * m.per_step,
                        converged=m.converged,
                    )
                )
    return rows


# ------------------------------------------------------------------------------------ 3. time shares


def time_shares(m: Measurement) -> list[dict]:
    """Where the time of one Example 2 run went, plus per-call costs of each instance."""
    rows = [dict(part=k, share=v, seconds=v * m.wall) for k, v in m.shares.items()]
    seconds = m.summary["instances"]
    for name, calls in m.calls.items():
        for kind, count in calls.items():
            if count and kind != "setup":
                total = seconds[name]["seconds"][kind]
                total_calls = seconds[name]["calls"][kind]
                rows.append(
                    dict(
                        part=f"{name}.{kind}",
                        calls_per_step=count / m.steps,
                        us_per_call=1e6 * total / total_calls,
                    )
                )
    return rows


# ------------------------------------------------------------------------------------ 4. scaling


def scaling(s: Settings) -> list[dict]:
    """Time per step over bridge elements (Example 2 vehicle, on the bridge) and over contacts (trains)."""
    rows = []
    options = dict(BEST, **tolerance_options(1e-10))
    for n in s.elements:
        doc = systems.example2(end_time=s.scaling_steps * 1e-4, n_elements=n, front_axle_start=17.74)
        m = median_of(s.repeats, lambda: CoupledSystem(doc).run(f"{n} elements", record=False, **options))
        rows.append(
            dict(
                study="elements",
                size=n,
                contacts=m.contacts,
                per_step_us=1e6 * m.per_step,
                per_iteration_us=1e6 * m.per_step / m.mean_iterations,
                mean_iterations=m.mean_iterations,
            )
        )
    for cars, axles in s.cars:
        axle_offsets = systems.CAR_AXLES if axles == 4 else [8.75, -8.75]
        doc = systems.train(cars, axles=axle_offsets, steps=s.scaling_steps)
        m = median_of(s.repeats, lambda: CoupledSystem(doc).run(f"{cars} cars", record=False, **options))
        rows.append(
            dict(
                study="contacts",
                size=m.contacts,
                contacts=m.contacts,
                per_step_us=1e6 * m.per_step,
                per_iteration_us=1e6 * m.per_step / m.mean_iterations,
                mean_iterations=m.mean_iterations,
                per_contact_us=1e6 * m.per_step / m.contacts,
            )
        )
    for study in ("elements", "contacts"):
        group = [r for r in rows if r["study"] == study]
        for a, b in zip(group, group[1:]):
            # log-log slope of time per iteration: 1 = linear, 0 = constant, 2 = quadratic
            b["slope"] = math.log(b["per_iteration_us"] / a["per_iteration_us"]) / math.log(
                b["size"] / a["size"]
            )
    return rows


# ------------------------------------------------------------------------------------ 5. accuracy per cost


def accuracy_per_cost(s: Settings) -> list[dict]:
    """Peak error of the mid-span displacement vs a fine monolithic reference, against wall time.

    On Example 2 and on the heavy vehicle on the light bridge (explicit coupling there is a
    Gauss–Seidel sweep with slope lambda ~ -2.2: its splitting error is amplified every step).
    """
    cases = [
        (
            "Example 2",
            lambda dt: systems.example2(end_time=s.accuracy_end, dt=dt, front_axle_start=s.front_axle_start),
            s.accuracy_dts,
            s.reference_dt,
        ),
        (
            "heavy on light",
            lambda dt: systems.heavy_on_light(end_time=s.heavy_end, dt=dt),
            s.heavy_accuracy_dts,
            s.heavy_reference_dt,
        ),
    ]
    variants = [
        ("explicit GS", dict(iterative=False)),
        ("iterative GS + IQN-ILS, tol 1e-10", dict(BEST, **tolerance_options(1e-10))),
    ]
    rows = []
    for system_name, make, dts, reference_dt in cases:
        ref = mo.solve(*systems.monolithic_example2(make(reference_dt)))
        group = []
        for dt in dts:
            system = CoupledSystem(make(dt))
            stride = int(round(dt / reference_dt))
            reference = ref.midspan_displacement[::stride, 0]
            for label, options in variants:
                m = median_of(s.repeats, lambda: system.run(label, **options))
                u = m.series["bridge.midspan_displacement[0]"]
                n = min(len(u), len(reference))
                finite = m.converged and np.all(np.isfinite(u))
                error = peak_relative_error(u[:n], reference[:n]) if finite else math.inf
                group.append(run_row(system_name, m, coupling=label, dt=dt, peak_error=error))
        for label, _ in variants:
            ok = [r for r in group if r["coupling"] == label and r["peak_error"] <= 1e-3]
            cheapest = min(ok, key=lambda r: r["wall_s"]) if ok else None
            group.append(
                dict(
                    system=system_name,
                    coupling=label,
                    dt=cheapest["dt"] if cheapest else math.nan,
                    wall_s=cheapest["wall_s"] if cheapest else math.inf,
                    summary="cheapest run with <= 0.1 %" if cheapest else "never within 0.1 %",
                )
            )
        rows += group
    return rows
