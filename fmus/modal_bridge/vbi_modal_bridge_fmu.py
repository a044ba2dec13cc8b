"""FMI 2.0 co-simulation wrapper of the modal bridge (`vbi_modal_bridge`), built with pythonfmu.

The FE bridge's wrapper (`vbi_bridge_fmu.VbiBridge`, bundled with this FMU under a content-hashed
name, cosim/build.py) with the modal parameters: the same inputs and outputs, the same FMI behaviour (no exception leaves an FMI call,
states are array copies), so a vehicle or a master cannot tell the two bridges apart.
"""

from __future__ import annotations

from vbi_bridge_fmu import VbiBridge
from vbi_modal_bridge.parameters import ModalBridgeParameters

# one reference of this module's namespace to itself: pythonfmu 0.7 releases one it does not own
# at every instantiation, before the instance makes up for it (vbi_slave_base._MODULE_DICT_REFERENCES)
_NAMESPACE = globals()


class VbiModalBridge(VbiBridge):
    """Bridge given by its modes (any FE program) with track irregularity and ballast, ≤ 128 contacts."""

    author = "vbi-cosim"
    description = "VBI modal bridge: modes along the track, modal Newmark average acceleration, track irregularity and ballast"
    parameters_class = ModalBridgeParameters
