"""A BridgeModel step for a host that keeps the inputs and outputs in one value vector (the FMU):
one compiled call checks the inputs, samples, steps and copies the output block out.

`BridgeModel.step` does the same in about a dozen Python operations around the kernel (input
checks, the position key, the step-size lookups) and the FMU then checks the inputs and copies
the outputs with numpy; here those happen once per model and step size, and per step only the
kernel `step_kernel.published_step` runs (same sampling, same step, so the same bits). Only
where the compiled step applies and nothing else is evaluated per step (no response probes, no
track profile the kernel does not sample: a tabulated ballast stiffness): `PublishedStep.of` says None otherwise and the host keeps `BridgeModel.step`.
"""

from __future__ import annotations

import numpy as np

NOT_FINITE, STEPPED, SAMPLED = 0, 1, 2  # what a call returns


class PublishedStep:
    """`step(h)` of `model` reading x, force (views of the host's vector) and writing the output
    block (`BridgeModel.output_block`) to reals[block]."""

    def __init__(self, model, x: np.ndarray, force: np.ndarray, reals: np.ndarray, block: np.ndarray):
        self.model = model
        self._io = (x, force, reals, np.ascontiguousarray(block, dtype=np.intp))
        self._h: float | None = None
        self._arguments: tuple = ()
        self._function = model._kernel.published_step

    @classmethod
    def of(cls, model, x, force, reals, block) -> PublishedStep | None:
        """The published step of `model` (initialised or restored, so that its kernel is chosen),
        or None where it does not apply (numpy path, response probes, a tabulated ballast stiffness)."""
        if not model._kernel_chosen or model._kernel is None or model.response is not None:
            return None
        if model._track_in_numpy:
            return None
        return cls(model, x, force, reals, block)

    def __call__(self, h: float) -> int:
        """One step of size h: NOT_FINITE (nothing changed), STEPPED or SAMPLED (new positions)."""
        arguments = self._arguments
        model = self.model
        if (
            h != self._h
            or arguments[0] is not model._state  # laid out anew (another number of contacts)
            or arguments[4] is not model._probe_dofs
            or model.outputs is None  # a restored state of before `initialize`
        ):
            arguments = self._prepare(h)
        code = self._function(*arguments)
        if code == SAMPLED:  # the numpy path's DOF lists and position key are stale now
            model._cells = model._load_dofs = model._sampled_x = None
        return code

    def _prepare(self, h: float) -> tuple:
        """The kernel's arguments for step size h (round-off self-check and factor as `step`)."""
        model = self.model
        if model.outputs is None:
            raise RuntimeError("initialize() the bridge before stepping it")
        if h not in model._sound_steps:
            model._check_step_size(h)
            model._sound_steps.add(h)
        x, force, reals, block = self._io
        # the kernel does not check bounds: the layout must be the one of these inputs and outputs
        if len(x) != model._n_contacts or len(force) != len(x):
            raise ValueError(f"the number of contacts changed from {model._n_contacts} to {len(x)}")
        if len(block) != len(model.output_block) or block.max(initial=-1) >= len(reals):
            raise ValueError("the output positions do not fit the model's output block")
        if len(model._probe_dofs) != 3 * len(x) + len(model._midspan_rows[0]):
            model._size_probe_table(len(x))  # a model restored, never initialised: tables to make
        bands, work = model._kernel_inputs(h)
        self._arguments = (
            model._state, x, force, model._kernel_sampled, model._probe_dofs, model._probe_weights,
            model._surface_table, *model._kernel_tables, bands, float(h), model.integrator.alpha,
            model.integrator.beta, work, reals, block,
        )  # fmt: skip
        self._h = h
        return self._arguments
