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
        profile, start, t0 = parameters.profile(), parameters.start_position, self._start_time
        self._travel = lambda t: start + profile.distance(t - t0)
        slices, reals = self._slices, self._reals
        nb = min(len(model.body_names), MAX_BODIES)
        self._body = reals[slices["body_z"].start : slices["body_pitch_acc"].stop]
        self._bodies_z = reals[slices["bodies_z"].start : slices["bodies_z"].start + nb]
        self._bodies_zddot = reals[slices["bodies_zddot"].start : slices["bodies_zddot"].start + nb]
        self._peak = slices["max_carbody_acceleration"].start
        carbodies = np.flatnonzero(getattr(model, "carbody", np.zeros(0, dtype=bool)))
        self._first_carbody = int(carbodies[0]) if len(carbodies) else 0
        return model, model.description.axle_offsets

    def _publish_body(self) -> None:
        model = self._model
        motion = model.body_motion()
        nb = len(self._bodies_z)
        if nb:
            self._bodies_z[:] = motion[0, :nb]
            self._bodies_zddot[:] = motion[2, :nb]
            self._body[:] = motion[:, self._first_carbody]
        self._reals[self._peak] = model.max_carbody_acceleration
