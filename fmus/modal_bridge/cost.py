"""Cost per step of the modal bridge against the FE bridge it was taken from.

Run `python -m vbi_fmus.modal_bridge.cost [--modes 10]`. For FE meshes of 20, 200 and 2000 elements
it prints the median CPU time per step of the numpy cores (one moving contact) and of the FMUs
driven through FMPy (set inputs, doStep, get outputs, as a master does), and the ratios
modal / FE, all measured in the same run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from vbi_fmus.bridge.scaling import per_step as bridge_per_step
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters
from vbi_fmus.modal_bridge.vbi_modal_bridge import ModalBridgeModel, modes_from_beam, write_modes

SPEED, FORCE, H = 27.78, 1.0e5, 1e-3


def per_step(function, steps: int, repeats: int = 5) -> float:
    """Median over `repeats` of the mean CPU seconds (process time: robust on a shared machine)
    per call of function(k), k = 0 … steps-1."""
    return bridge_per_step(function, steps, repeats, clock=time.process_time)


def core_costs(n_elements: int, n_modes: int, steps: int) -> tuple[float, float]:
    p = BridgeParameters(n_contacts=1, n_elements=n_elements)
    fe = p.build()
    modal = ModalBridgeModel(modes_from_beam(fe.beam, n_modes))
    costs = []
    for model in (fe, modal):
        model.initialize([0.0], [FORCE])
        costs.append(per_step(lambda k: model.step(H, [SPEED * (k + 1) * H % 25.0], [FORCE]), steps))
    return costs[0], costs[1]


def fmu_costs(n_elements: int, n_modes: int, steps: int, folder: Path) -> tuple[float, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from cosim.build import build_fmu

    beam = BridgeParameters(n_elements=n_elements).build().beam
    modes = write_modes(folder / f"modes{n_elements}.npz", modes_from_beam(beam, n_modes))
    costs = []
    for kind, parameters in (
        ("bridge", {"n_elements": n_elements}),
        ("modal_bridge", {"modes_file": str(modes)}),
    ):
        path = build_fmu(kind)
        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(path),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=kind,
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.setInteger([vr["n_contacts"]], [1])
        for name, value in parameters.items():
            (fmu.setInteger if isinstance(value, int) else fmu.setString)([vr[name]], [value])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        inputs = [vr["contact_x[0]"], vr["contact_force[0]"]]
        outputs = [vr["contact_w[0]"], vr["contact_wdot[0]"], vr["midspan_displacement[0]"]]
        clock = {"t": 0.0}

        def step(k):
            fmu.setReal(inputs, [SPEED * (k + 1) * H % 25.0, FORCE])
            fmu.doStep(clock["t"], H, noSetFMUStatePriorToCurrentPoint=False)
            clock["t"] += H
            fmu.getReal(outputs)

        costs.append(per_step(step, steps))
        fmu.terminate()
        fmu.freeInstance()
    return costs[0], costs[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--modes", type=int, default=10)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    print(f"modes: {args.modes}; µs per step (median of 5 runs of {args.steps} steps)")
    print(
        f"{'elements':>9} {'FE core':>9} {'modal core':>11} {'ratio':>6} {'FE FMU':>8} {'modal FMU':>10} {'ratio':>6}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in (20, 200, 2000):
            fe, modal = core_costs(n, args.modes, args.steps)
            fe_fmu, modal_fmu = fmu_costs(n, args.modes, args.steps, Path(tmp))
            print(
                f"{n:>9} {fe * 1e6:>9.1f} {modal * 1e6:>11.1f} {modal / fe:>6.2f} {fe_fmu * 1e6:>8.1f} "
                f"{modal_fmu * 1e6:>10.1f} {modal_fmu / fe_fmu:>6.2f}"
            )


if __name__ == "__main__":
    np.seterr(all="raise")
    main()
