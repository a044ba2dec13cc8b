"""FMI 2.0 co-simulation wrapper of the vehicle core (`vbi_vehicle`), and the base of every vehicle FMU.

`VehicleSlave` adds the vehicle FMUs' contact interface (docs/interface.md) to the FMI plumbing
of `vbi_slave_base.SlaveBase` (declared parameters, one Real vector indexed by value reference,
guarded calls, array-copy states), which the bridge FMU's wrapper shares: `cosim build` bundles
it into each FMU under a content-hashed name. doStep moves the inputs and outputs of the axles in
use through views laid out once per model. The model is built when initialisation needs it (an
output read before stepping, so a master can iterate the initial force-displacement loop, or
exit_initialization_mode) and rebuilt only if a parameter (or the start time) changed.

The multibody vehicle FMU subclasses `VehicleSlave` (this script is bundled with it, under a
content-hashed name as well); its inputs, contact outputs and FMI behaviour are the same.
"""

from __future__ import annotations

import numpy as np
from pythonfmu import Fmi2Causality
from vbi_slave_base import SlaveBase
from vbi_vehicle import BODY_OUTPUTS, MAX_AXLES, VehicleFmuParameters, build_model

# the contact interface every vehicle FMU shares (docs/interface.md): (name, unit, description)
INPUTS = (
    ("road_w", "m", "road surface displacement under wheel i (end of step)"),
    ("road_wdot", "m/s", "its rate (used with road_rate_source = input)"),
)
CONTACT_OUTPUTS = (
    ("contact_force", "N", "compressive contact force of wheel i, total"),
    ("wheel_z", "m", "wheel displacement"),
    ("wheel_x", "m", "wheel position along the path"),
    ("in_contact", "1", "1 while wheel i touches the road, 0 while airborne"),
    ("static_load", "N", "static wheel load on a flat rigid road"),
    ("contact_z", "m", "wheel_z in contact, road_w airborne (the wheel side of Eq. 21)"),
)
BODY_UNITS = ("m", "m/s", "m/s2", "rad", "rad/s", "rad/s2")


class VehicleSlave(SlaveBase):
    """Base of the vehicle FMUs: the contact interface on the shared FMI plumbing.

    A subclass sets `parameters_class` (a frozen dataclass whose fields are the parameters, tuple
    fields being arrays `name[i]`), `capacity` (the size of the contact arrays) and
    `body_outputs` ((name, size or None, unit, description) of its further outputs), and
    implements `_build_model(parameters)` -> (model, axle offsets) and `_publish_body()`.
    The model has `place(w, wdot)`, `step(h, w, wdot)`, `get_state()`, `set_state(state)` and the
    arrays `contact_force`, `wheel_z`, `in_contact` (bool), `static_load` of its axles.
    """

    parameters_class: type = VehicleFmuParameters
    capacity = MAX_AXLES
    body_outputs: tuple = tuple((name, None, unit, "") for name, unit in zip(BODY_OUTPUTS, BODY_UNITS))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._start_time = 0.0
        self._time = 0.0
        self._n = 0
        self._views: dict[str, np.ndarray] = {}
        self._offsets = np.zeros(0)
        self._travel = None
        self._outputs: tuple = ()
        self._gathers: tuple | None = None  # see _lay_out_gathers
        self._road: tuple = ()  # the views road_w, road_wdot of the axles in use

    def _register_interface(self) -> None:
        for name, unit, text in INPUTS:
            self._register_array(name, self.capacity, unit, text, Fmi2Causality.input)
        for name, unit, text in CONTACT_OUTPUTS:
            self._register_array(name, self.capacity, unit, text, Fmi2Causality.output)
        for name, size, unit, text in self.body_outputs:
            self._register_array(name, size, unit, text, Fmi2Causality.output)

    # FMI calls

    def _initializes_on_read(self, all_inputs: bool) -> bool:
        return not all_inputs  # also before initialisation mode: outputs follow the parameters set

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            self._start_time = float(start_time)
            self._time = self._start_time
            self._outputs_stale = True
        except Exception as err:
            self._log_error(f"setupExperiment failed: {err!r}")

    def do_step(self, current_time, step_size):
        if self._error is not None or self._model is None:
            self._log_error(self._error or "vehicle not initialised")
            return False
        try:
            self._model.step(step_size, *self._road)
            self._time = current_time + step_size
            self._publish()
            return True
        except Exception as err:
            self._log_error(f"vehicle step failed at t = {current_time}: {err!r}")
            return False

    # model

    def _build_model(self, parameters) -> tuple[object, np.ndarray]:
        """(model, axle offsets from the reference point) that `parameters` describe; sets
        `self._travel(t)`, the path position of the reference point. ValueError if invalid."""
        raise NotImplementedError

    def _ensure_model(self) -> None:
        """(Re)build the model if a parameter (or the start time) changed; lay out its I/O views."""
        parameters = (self._parameters(), self._start_time)
        if self._model is not None and parameters == self._model_parameters:
            return
        self._model, self._model_parameters = None, None
        model, offsets = self._build_model(parameters[0])
        n = len(offsets)
        if not 1 <= n <= self.capacity:
            raise ValueError(f"expected 1 … {self.capacity} axles, got {n}")
        self._model, self._model_parameters, self._n = model, parameters, n
        self._offsets = np.asarray(offsets, dtype=float)
        reals, slices = self._reals, self._slices
        self._views = {
            name: reals[slices[name].start : slices[name].start + n]
            for name, _, _ in INPUTS + CONTACT_OUTPUTS
        }
        names = ("contact_force", "wheel_z", "wheel_x", "in_contact", "contact_z", "road_w")
        self._outputs = tuple(self._views[name] for name in names)
        self._road = (self._views["road_w"], self._views["road_wdot"])
        self._gathers = self._lay_out_gathers(model)

    def _lay_out_gathers(self, model) -> tuple | None:
        """For a model that keeps its outputs in one buffer (`buffer_rows`): (Real positions,
        buffer positions) of contact_force, wheel_z and the body motion, with contact_z = wheel_z
        (every wheel in contact) and without, so that publishing is one indexed copy. None for
        other models."""
        rows = getattr(model, "buffer_rows", None)
        if rows is None:
            return None
        rows, slices = rows(), self._slices
        pairs = [
            (np.arange(slices[name].start, slices[name].start + len(rows[key])), rows[key])
            for name, key in (("contact_force", "contact_force"), ("wheel_z", "wheel_z"), ("body_z", "body"))
        ]
        without = tuple(np.concatenate(side) for side in zip(*pairs))
        contact_z = np.arange(slices["contact_z"].start, slices["contact_z"].start + self._n)
        with_z = (np.concatenate((without[0], contact_z)), np.concatenate((without[1], rows["wheel_z"])))
        return with_z, without

    def _rebuild(self, parameters) -> None:
        self._ensure_model()  # from the restored Reals, Integers, Strings and start time

    def _initialize(self) -> None:
        """Static equilibrium on the current road inputs at the start time; outputs updated.
        Invalid parameters are logged and leave NaN outputs."""
        self._outputs_stale = False
        try:
            self._ensure_model()
        except ValueError as err:
            self._fail(f"invalid vehicle parameters: {err}")
            return
        self._error = None
        self._reals[self._output_vrs] = 0.0
        views = self._views
        self._model.place(views["road_w"], views["road_wdot"])
        self._time = self._start_time
        views["static_load"][:] = self._model.static_load
        self._publish()

    def _publish(self) -> None:
        """Copy the model's outputs into their views of the Real vector: one indexed copy from the
        model's buffer where it has one (`_lay_out_gathers`), else array by array."""
        model, (force, wheel_z, wheel_x, in_contact, contact_z, road_w) = self._model, self._outputs
        copyto = np.copyto
        gathers = self._gathers
        if gathers is not None:
            buffer = model._buffer
            if model.all_in_contact:
                reals, rows = gathers[0]
                self._reals[reals] = buffer[rows]
                in_contact.fill(1.0)
            else:
                reals, rows = gathers[1]
                self._reals[reals] = buffer[rows]
                touch = model.in_contact
                copyto(in_contact, touch)
                copyto(contact_z, road_w)  # the road under an airborne wheel,
                copyto(contact_z, wheel_z, where=touch)  # the wheel in contact
            np.add(self._offsets, self._travel(self._time), out=wheel_x)
            return
        copyto(force, model.contact_force)
        z = model.wheel_z
        copyto(wheel_z, z)
        touch = model.in_contact
        copyto(in_contact, touch)
        copyto(contact_z, road_w)  # the road under an airborne wheel,
        copyto(contact_z, z, where=touch)  # the wheel in contact
        copyto(wheel_x, self._offsets)
        wheel_x += self._travel(self._time)
        self._publish_body()

    def _publish_body(self) -> None:
        raise NotImplementedError

    # FMU state: the base's, with the start time and the time

    def _extra_state(self) -> tuple:
        return self._start_time, self._time

    def _restore_extra(self, extra: tuple) -> None:
        self._start_time, self._time = extra


class VbiVehicle(VehicleSlave):
    """Multi-axle vehicle (moving vehicle / moving mass / moving force) for vehicle-bridge interaction."""

    array_transfers = True  # the in-process runtime moves Reals through arrays (SlaveBase.cosim_real_arrays)

    author = "vbi-cosim"
    description = (
        "Vehicle for vehicle-bridge interaction: rigid body with pitch on n axles, moving mass, moving force"
    )

    def _build_model(self, parameters: VehicleFmuParameters):
        vehicle = parameters.vehicle()
        self._travel = parameters.motion(self._start_time).centroid
        self._body = self._reals[self._slices["body_z"].start : self._slices["body_pitch_acc"].stop]
        return build_model(vehicle), vehicle.axle_offset

    def _publish_body(self) -> None:
        np.copyto(self._body, self._model.body)
