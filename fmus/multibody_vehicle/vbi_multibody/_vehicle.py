"""The vehicle core this package shares (road sequence and rates, unilateral contact
step, state buffer, the travel-time root, the road-rate and contact parameter declarations).

Inside the multibody FMU both packages are bundled at top level (`vbi_vehicle`); in the source
tree they are `vbi_fmus.vehicle.vbi_vehicle`. Which one follows from how this package was imported.
"""

if __package__.startswith("vbi_fmus."):
    from vbi_fmus.vehicle.vbi_vehicle import parameters as vehicle_parameters
    from vbi_fmus.vehicle.vbi_vehicle.contact import ContactStep
    from vbi_fmus.vehicle.vbi_vehicle.kinematics import forward_travel_time
    from vbi_fmus.vehicle.vbi_vehicle.road import RoadSequence
    from vbi_fmus.vehicle.vbi_vehicle.state import BufferedState
else:
    from vbi_vehicle import parameters as vehicle_parameters  # type: ignore[no-redef]
    from vbi_vehicle.contact import ContactStep  # type: ignore[no-redef]
    from vbi_vehicle.kinematics import forward_travel_time  # type: ignore[no-redef]
    from vbi_vehicle.road import RoadSequence  # type: ignore[no-redef]
    from vbi_vehicle.state import BufferedState  # type: ignore[no-redef]

__all__ = ["BufferedState", "ContactStep", "RoadSequence", "forward_travel_time", "vehicle_parameters"]
