"""A model state kept in one buffer (DOFs, road sequence, forces), so that saving it is one copy."""

from __future__ import annotations

import numpy as np

from .road import RoadSequence


class BufferedState:
    """get_state/set_state of a model whose arrays are views into `_buffer`; besides the buffer only
    the road's step history and the contact states are kept (the moving and multibody vehicles).

    `in_contact` is replaced, never written in place (place and the contact step make new arrays),
    so a snapshot keeps the array itself and `all_in_contact` (whether every wheel touches, the
    condition of the fast linear step) beside it instead of copying and reducing it per call.
    """

    _buffer: np.ndarray
    road: RoadSequence
    in_contact: np.ndarray
    all_in_contact: bool = True

    def _set_contact(self, touch: np.ndarray) -> None:
        """The contact states after a step or a placement (a new array, kept as it is)."""
        self.in_contact = touch
        self.all_in_contact = bool(touch.all())

    def get_state(self) -> tuple:
        road = self.road
        return self._buffer.copy(), road._steps, road.start_pending, self.in_contact, self.all_in_contact

    def set_state(self, state: tuple) -> None:
        buffer, steps, pending, self.in_contact, self.all_in_contact = state
        np.copyto(self._buffer, buffer)
        self.road._steps, self.road.start_pending = steps, pending
