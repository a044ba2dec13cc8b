"""FMI 2.0 co-simulation wrapper of the multibody vehicle core (`vbi_multibody`).

The vehicle (or a whole train, one block) comes as a JSON description in the String parameter
`description` (written by the scenario layer; the text itself, not a file path, so sweep workers
need no shared files). Everything else (contact interface, initialisation, states, errors) is the
vehicle FMU's `VehicleSlave`, bundled with this FMU (under a content-hashed name, cosim/build.py)
together with `vbi_vehicle`.
"""

from __future__ import annotations

import numpy as np
from vbi_multibody import MAX_CONTACTS
from vbi_multibody.parameters import MultibodyFmuParameters
from vbi_vehicle import BODY_OUTPUTS
from vbi_vehicle_fmu import BODY_UNITS, VehicleSlave

MAX_BODIES = 64

# one reference of this module's namespace to itself: pythonfmu 0.7 releases one it does not own
# at every instantiation (vbi_slave_base._MODULE_DICT_REFERENCES)
_NAMESPACE = globals()


class VbiMultibodyVehicle(VehicleSlave):
    """A 2D linear multibody vehicle or train from a description (bodies, stages, axles, joints)."""

    # the in-process runtime moves Reals through arrays (SlaveBase.cosim_real_arrays): the Real
    # vector is the whole truth of get_real/set_real (the outputs are published into it)
    array_transfers = True

    author = "vbi-cosim"
    description = "Multibody vehicle / train for vehicle-bridge interaction, from a JSON description"
    parameters_class = MultibodyFmuParameters
    capacity = MAX_CONTACTS
    body_outputs = (
        *((name, None, unit, "the first car body") for name, unit in zip(BODY_OUTPUTS, BODY_UNITS)),
        ("bodies_z", MAX_BODIES, "m", "bounce of body j (description order)"),
        ("bodies_zddot", MAX_BODIES, "m/s2", "bounce acceleration of body j"),
        ("max_carbody_acceleration", None, "m/s2", "running max of |z''| over the car bodies"),
    )

    def _build_model(self, parameters: MultibodyFmuParameters):
        model = parameters.model()
        self._travel = parameters.travel(self._start_time)
        slices, reals = self._slices, self._reals
        nb = min(len(model.body_names), MAX_BODIES)
        self._body = reals[slices["body_z"].start : slices["body_pitch_acc"].stop]
        self._bodies_z = reals[slices["bodies_z"].start : slices["bodies_z"].start + nb]
        self._bodies_zddot = reals[slices["bodies_zddot"].start : slices["bodies_zddot"].start + nb]
        self._peak = slices["max_carbody_acceleration"].start
        carbodies = np.flatnonzero(getattr(model, "carbody", np.zeros(0, dtype=bool)))
        self._first_carbody = int(carbodies[0]) if len(carbodies) else 0
        return model, model.description.axle_offsets

    def _lay_out_gathers(self, model) -> tuple | None:
        """The vehicle FMU's gathers (contact_force, wheel_z, the first car body) and the body
        outputs besides: bodies_z, bodies_zddot (the first MAX_BODIES) and the carbody peak, all
        kept in the model's state buffer, so that publishing is one indexed copy."""
        gathers = super()._lay_out_gathers(model)
        if gathers is None:
            return None
        rows, slices, nb = model.buffer_rows(), self._slices, len(self._bodies_z)
        extra = [
            (np.arange(slices[name].start, slices[name].start + k), rows[key][:k])
            for name, key, k in (("bodies_z", "bodies_z", nb), ("bodies_zddot", "bodies_zddot", nb),
                                 ("max_carbody_acceleration", "peak", 1))
        ]  # fmt: skip
        reals, positions = zip(*extra)
        return tuple(
            (np.concatenate((gather[0], *reals)), np.concatenate((gather[1], *positions)))
            for gather in gathers
        )

    def _publish_body(self) -> None:
        """The body outputs of a model without a state buffer (the moving-force train: none)."""
        model = self._model
        motion = model.body_motion()
        nb = len(self._bodies_z)
        if nb:
            self._bodies_z[:] = motion[0, :nb]
            self._bodies_zddot[:] = motion[2, :nb]
            self._body[:] = motion[:, self._first_carbody]
        self._reals[self._peak] = model.max_carbody_acceleration
