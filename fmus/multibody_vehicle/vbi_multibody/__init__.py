"""Physics core of the multibody vehicle FMU: plain numpy, no FMI (docs/design-checks.md)."""

from .description import MAX_CONTACTS, Axle, Body, Joint, Stage, VehicleDescription
from .model import MovingForceTrain, MultibodyModel, build_model
from .motion import ProfileMotion, SpeedProfile

__all__ = [
    "MAX_CONTACTS",
    "Axle",
    "Body",
    "Joint",
    "Stage",
    "VehicleDescription",
    "MovingForceTrain",
    "MultibodyModel",
    "build_model",
    "ProfileMotion",
    "SpeedProfile",
]
