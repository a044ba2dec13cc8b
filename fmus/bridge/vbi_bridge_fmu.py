"""FMI 2.0 co-simulation wrapper of the bridge model (`vbi_bridge`), built with pythonfmu.

Variables are those of docs/interface.md. The FMI plumbing (declared parameters, one Real vector
indexed by value reference, guarded calls, array-copy states) is `vbi_slave_base.SlaveBase`,
bundled by `cosim build` under a content-hashed name; this script adds the bridge's inputs and
outputs and moves those of the contacts and spans in use with views and index arrays laid out
once per model (`_lay_out`), so that doStep costs one indexed copy of the model's output block.
"""

from __future__ import annotations

import math

import numpy as np
from pythonfmu import Fmi2Causality
from vbi_bridge.bridge import OUTPUT_NAMES
from vbi_bridge.parameters import (
    MAX_CONTACTS,
    MAX_ENVELOPE,
    MAX_SENSORS,
    MAX_SPANS,
    MAX_SUPPORTS,
    BridgeParameters,
)
from vbi_bridge.published_step import PublishedStep
from vbi_slave_base import SlaveBase

INPUTS = (
    ("contact_x", "m", "position of contact i along the path (end of step)"),
    ("contact_force", "N", "compressive contact force of contact i, total (end of step)"),
)
OUTPUTS = (  # (name, size, unit, description); contact and midspan names follow bridge.Outputs
    ("contact_w", MAX_CONTACTS, "m", "surface displacement under contact i: N u + r - F/k_b"),
    ("contact_wdot", MAX_CONTACTS, "m/s", "total time rate of contact_w along the moving contact"),
    ("midspan_displacement", MAX_SPANS, "m", "mid-span displacement of span s (upward positive)"),
    ("midspan_velocity", MAX_SPANS, "m/s", "mid-span velocity of span s"),
    ("midspan_acceleration", MAX_SPANS, "m/s2", "mid-span acceleration of span s"),
    ("midspan_moment", MAX_SPANS, "N.m", "mid-span bending moment of span s, sagging positive"),
    ("max_midspan_displacement", MAX_SPANS, "m", "max of |midspan_displacement| so far"),
    ("max_midspan_acceleration", MAX_SPANS, "m/s2", "max of |midspan_acceleration| so far"),
    ("max_midspan_moment", MAX_SPANS, "N.m", "max of |midspan_moment| so far"),
    # responses anywhere (response.ResponseProbes); 0 unless asked for by support_reactions,
    # n_sensors, n_envelope
    ("support_reaction", MAX_SUPPORTS, "N", "upward force of support j on the deck"),
    ("sensor_displacement", MAX_SENSORS, "m", "displacement at sensor k (upward positive)"),
    ("sensor_velocity", MAX_SENSORS, "m/s", "velocity at sensor k"),
    ("sensor_acceleration", MAX_SENSORS, "m/s2", "acceleration at sensor k"),
    ("sensor_moment", MAX_SENSORS, "N.m", "bending moment at sensor k, sagging positive"),
    ("sensor_shear", MAX_SENSORS, "N", "shear force dM/dx at sensor k"),
    ("envelope_x", MAX_ENVELOPE, "m", "position of envelope point j"),
    ("envelope_max_displacement", MAX_ENVELOPE, "m", "max of the displacement at envelope point j so far"),
    ("envelope_min_displacement", MAX_ENVELOPE, "m", "min of the displacement at envelope point j so far"),
    ("envelope_max_moment", MAX_ENVELOPE, "N.m", "max of the moment at envelope point j so far"),
    ("envelope_min_moment", MAX_ENVELOPE, "N.m", "min of the moment at envelope point j so far"),
)
MAXIMA = {
    "max_midspan_displacement": "max_displacement",
    "max_midspan_acceleration": "max_acceleration",
    "max_midspan_moment": "max_moment",
}
SENSOR_OUTPUTS = (
    "sensor_displacement",
    "sensor_velocity",
    "sensor_acceleration",
    "sensor_moment",
    "sensor_shear",
)
ENVELOPE_OUTPUTS = (
    "envelope_max_displacement",
    "envelope_min_displacement",
    "envelope_max_moment",
    "envelope_min_moment",
)
RESPONSE_OUTPUTS = ("support_reaction", *SENSOR_OUTPUTS, "envelope_x", *ENVELOPE_OUTPUTS)

INPUT_NAMES = tuple(name for name, _, _ in INPUTS)


class VbiBridge(SlaveBase):
    """Euler–Bernoulli FE bridge with track irregularity and ballast under up to 128 moving contacts.

    A subclass may serve another bridge model with the same interface (the modal bridge FMU) by
    setting `parameters_class` (a frozen dataclass whose fields are the parameters and whose
    `build()` returns a `BridgeModel`).
    """

    parameters_class = BridgeParameters
    array_transfers = True  # the in-process runtime moves Reals through arrays (SlaveBase.cosim_real_arrays)

    author = "vbi-cosim"
    description = (
        "VBI bridge: Euler-Bernoulli FE beam, track irregularity and ballast, Newmark average acceleration"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._layout: tuple | None = None  # positions of the model's inputs and outputs, see _lay_out
        # (model, its PublishedStep or None): the compiled doStep, made at the model's first step
        self._published: tuple = (None, None)

    def _register_interface(self) -> None:
        for name, unit, text in INPUTS:
            self._register_array(name, MAX_CONTACTS, unit, text, Fmi2Causality.input)
        for name, size, unit, text in OUTPUTS:
            self._register_array(name, size, unit, text, Fmi2Causality.output)
        self._spare = self._reserve_slot()  # where the model's unpublished slope row goes (_lay_out)

    def do_step(self, current_time, step_size):
        published = self._published
        if published[0] is not self._model:  # laid out once per model (None: none)
            published = self._published = (self._model, self._published_step())
        step = published[1]
        if step is not None and self._error is None:
            try:
                if step(step_size):
                    return True
            except Exception as err:
                self._log_error(f"doStep at t = {current_time} failed: {err!r}")
                return False
            self._log_error(
                f"doStep at t = {current_time}: contact_x or contact_force is not finite; state unchanged"
            )
            return False
        if self._error is not None or self._model is None:
            self._log_error(self._error or "bridge not initialised")
            return False
        try:
            x, force, ones = self._layout[0]  # views of the Reals: contact_x, contact_force in use
            # a NaN or an infinity anywhere makes the sum non-finite (so would a sum beyond 1e308,
            # no usable input either); one dot product each instead of isfinite(...).all()
            if not math.isfinite(x.dot(ones) + force.dot(ones)):
                self._log_error(
                    f"doStep at t = {current_time}: contact_x or contact_force is not finite; state unchanged"
                )
                return False
            self._model.step(step_size, x, force)
            self._publish()
            return True
        except Exception as err:
            self._log_error(f"doStep at t = {current_time} failed: {err!r}")
            return False

    # model

    def _initialize(self) -> None:
        """(Re)build the model if a parameter changed and set the initial state from the current
        inputs; invalid parameters are logged and leave NaN outputs."""
        self._outputs_stale = False
        try:
            parameters = self._parameters()
            if parameters != self._model_parameters:
                self._model, self._model_parameters = None, None
                self._model = parameters.build()
                self._model_parameters = parameters
            self._lay_out()
            x, force, _ = self._layout[0]
            self._model.initialize(x, force, parameters.initial_state)
        except ValueError as err:
            self._fail(f"invalid bridge parameters: {err}")
            return
        self._error = None
        for name in OUTPUT_NAMES + tuple(MAXIMA) + RESPONSE_OUTPUTS:
            self._reals[self._slices[name]] = 0.0
        response = self._layout[2]
        if response is not None:
            self._reals[response[3]] = self._model.response.envelope_x
        self._publish()

    def _lay_out(self) -> None:
        """Views of the model's inputs in the Real vector (the model reads them during the call and
        copies what it keeps), and the value references of its outputs for the contacts and spans
        in use shaped like the model's arrays, so that each moves in one indexing operation."""
        parameters, slices = self._model_parameters, self._slices
        n, spans = parameters.n_contacts, np.arange(self._model.midspan.shape[1])
        reals = self._reals
        x, force = (reals[slices[name].start : slices[name].start + n] for name in INPUT_NAMES)
        inputs = (x, force, np.ones(n))
        contact_w, contact_wdot = (
            slice(slices[name].start, slices[name].start + n) for name in ("contact_w", "contact_wdot")
        )
        # rows of BridgeModel.midspan and BridgeModel.maxima
        midspan = np.array(
            [
                slices[name].start + spans
                for name in (
                    "midspan_displacement",
                    "midspan_acceleration",
                    "midspan_moment",
                    "midspan_velocity",
                )
            ]
        )
        maxima = np.array([slices[name].start + spans for name in MAXIMA])
        # the model's output block [w, w', ẇ per contact | mid-span rows | maxima] in one index;
        # the slope row w' goes to the spare slot past the variables
        spare = np.full(n, self._spare)
        block = np.concatenate(
            (
                np.arange(contact_w.start, contact_w.stop),
                spare,
                np.arange(contact_wdot.start, contact_wdot.stop),
            )
        )
        block = np.concatenate((block, midspan.ravel(), maxima.ravel()))
        self._layout = (inputs, block, self._response_layout())
        self._published = (None, None)  # made anew at the next doStep

    def _published_step(self) -> PublishedStep | None:
        """The one-call compiled doStep of the model (reads the input views, writes the output
        block into the Real vector), or None where it does not apply: then `_publish` does."""
        if self._model is None or self._layout is None:
            return None
        (x, force, _), block, _ = self._layout
        return PublishedStep.of(self._model, x, force, self._reals, block)

    def _response_layout(self):
        """Value references of the sensor, reaction and envelope outputs in use (None: none)."""
        response, slices = self._model.response, self._slices
        if response is None:
            return None
        sensors = np.array([slices[name].start + np.arange(response.n_sensors) for name in SENSOR_OUTPUTS])
        reactions = slices["support_reaction"].start + np.arange(response.n_supports)
        n_env = len(response.envelope_x)
        envelope = np.array([slices[name].start + np.arange(n_env) for name in ENVELOPE_OUTPUTS])
        return sensors, reactions, envelope, slices["envelope_x"].start + np.arange(n_env)

    def _publish(self) -> None:
        """Copy the model's outputs into the Real vector (one indexed copy of its output block)."""
        model, reals = self._model, self._reals
        _, block, response = self._layout
        reals[block] = model.output_block
        if response is not None:
            sensors, reactions, envelope, _ = response
            reals[sensors] = model.response.sensors
            reals[reactions] = model.response.reactions
            reals[envelope] = model.response.envelope

    def _rebuild(self, parameters) -> None:
        self._model = parameters.build()
        self._model_parameters = parameters
        self._lay_out()
