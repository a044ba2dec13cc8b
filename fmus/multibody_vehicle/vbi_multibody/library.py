"""Vehicle library built on `VehicleDescription`: the paper's vehicle, a railway coach on two
bogies, trains of coaches in a row, an articulated train on Jacobs bogies, a tractor–semitrailer.

The numbers of the coach and the truck are representative 2D values (one side of the vehicle
lumped with the other: both rails / both wheels of an axle together), not those of a particular
vehicle; every builder takes them as arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .description import Axle, Body, Joint, Stage, VehicleDescription


def paper_vehicle(
    body_mass: float,
    axle_offsets,
    suspension_stiffness,
    suspension_damping=0.0,
    wheel_mass=0.0,
    body_pitch_inertia: float = 0.0,
    gravity: float = 9.81,
) -> VehicleDescription:
    """The existing `moving_vehicle`: one rigid body (bounce, pitch for two or more axles) on n axles.

    Axle offsets are relative to the body centroid (positive ahead), front axle first.
    """
    offsets = [float(a) for a in axle_offsets]
    n = len(offsets)

    def each(value):
        values = list(value) if isinstance(value, (list, tuple)) else [value] * n
        return [float(v) for v in values]

    k, c, mw = each(suspension_stiffness), each(suspension_damping), each(wheel_mass)
    pitch = body_pitch_inertia if n > 1 else 0.0
    body = Body("body", body_mass, 0.0, pitch, carbody=True)
    axles = [Axle(x, "body", k[i], c[i], mw[i]) for i, x in enumerate(offsets)]
    return VehicleDescription(tuple(axles), (body,), gravity=gravity, name="paper vehicle")


@dataclass(frozen=True)
class CoachData:
    """A bogie coach, 2D (both sides lumped). Lengths in m, masses in kg, k in N/m, c in N s/m."""

    body_mass: float = 40_000.0
    body_pitch_inertia: float = 2.0e6
    bogie_mass: float = 3_000.0
    bogie_pitch_inertia: float = 3_000.0
    wheelset_mass: float = 1_800.0
    bogie_distance: float = 19.0  # between the bogie centres (2 a)
    wheelbase: float = 2.5  # axle distance within a bogie (2 b)
    length: float = 25.0  # coupled length, sets the spacing of coaches in a train
    primary_stiffness: float = 2.4e6  # per wheelset
    primary_damping: float = 3.0e4
    secondary_stiffness: float = 8.0e5  # per bogie
    secondary_damping: float = 4.0e4


def coach(
    data: CoachData = CoachData(),
    gravity: float = 9.81,
    prefix: str = "",
    x0: float = 0.0,
) -> VehicleDescription:
    """Car body on two bogies on four wheelsets; bounce and pitch of each body (6 body DOFs).

    Frame: the front wheelset at x0, the car body centroid half-way between the bogies.
    """
    a, b = data.bogie_distance / 2.0, data.wheelbase / 2.0
    xc = x0 - b - a
    car, front, rear = f"{prefix}car", f"{prefix}bogie1", f"{prefix}bogie2"
    bodies = (
        Body(car, data.body_mass, xc, data.body_pitch_inertia, carbody=True),
        Body(front, data.bogie_mass, xc + a, data.bogie_pitch_inertia),
        Body(rear, data.bogie_mass, xc - a, data.bogie_pitch_inertia),
    )
    stages = tuple(
        Stage(car, bogie, x, x, data.secondary_stiffness, data.secondary_damping)
        for bogie, x in ((front, xc + a), (rear, xc - a))
    )
    axles = []
    for bogie, xb in ((front, xc + a), (rear, xc - a)):
        for x in (xb + b, xb - b):
            axles.append(Axle(x, bogie, data.primary_stiffness, data.primary_damping, data.wheelset_mass))
    return VehicleDescription(tuple(axles), bodies, stages, gravity=gravity, name="coach")


def combine(parts, name: str = "") -> VehicleDescription:
    """Several descriptions (already placed in one frame, front first) as one FMU's vehicle."""
    parts = list(parts)
    return VehicleDescription(
        tuple(a for p in parts for a in p.axles),
        tuple(b for p in parts for b in p.bodies),
        tuple(s for p in parts for s in p.stages),
        tuple(j for p in parts for j in p.joints),
        gravity=parts[0].gravity,
        name=name,
    )


def train(n_coaches: int, data: CoachData = CoachData(), gravity: float = 9.81) -> VehicleDescription:
    """n bogie coaches coupled in a row (no vertical coupling between coaches), one block."""
    if n_coaches < 1:
        raise ValueError("a train needs at least one coach")
    return combine(
        [coach(data, gravity, prefix=f"c{k + 1}_", x0=-k * data.length) for k in range(n_coaches)],
        name=f"train of {n_coaches} coaches",
    )


def articulated_train(
    n_bodies: int, data: CoachData = CoachData(), gravity: float = 9.81
) -> VehicleDescription:
    """n car bodies on n + 1 Jacobs bogies: neighbouring bodies share a bogie (each on its own
    secondary stage at the bogie centre). `data.bogie_distance` is the bogie pitch (body length)."""
    if n_bodies < 1:
        raise ValueError("an articulated train needs at least one car body")
    a, b = data.bogie_distance, data.wheelbase / 2.0
    bogie_x = [-b - j * a for j in range(n_bodies + 1)]
    bodies = [
        Body(f"car{i + 1}", data.body_mass, bogie_x[i] - a / 2.0, data.body_pitch_inertia, carbody=True)
        for i in range(n_bodies)
    ]
    bodies += [
        Body(f"bogie{j + 1}", data.bogie_mass, x, data.bogie_pitch_inertia) for j, x in enumerate(bogie_x)
    ]
    stages = []
    for i in range(n_bodies):
        for j in (i, i + 1):
            stages.append(
                Stage(
                    f"car{i + 1}",
                    f"bogie{j + 1}",
                    bogie_x[j],
                    bogie_x[j],
                    data.secondary_stiffness,
                    data.secondary_damping,
                )
            )
    axles = [
        Axle(x + s, f"bogie{j + 1}", data.primary_stiffness, data.primary_damping, data.wheelset_mass)
        for j, x in enumerate(bogie_x)
        for s in (b, -b)
    ]
    return VehicleDescription(
        tuple(axles),
        tuple(bodies),
        tuple(stages),
        gravity=gravity,
        name=f"articulated train of {n_bodies} bodies",
    )


# CoachData and TruckData look alike only as declarations (float fields with defaults); they are
# the data of two different vehicles, each read by its own builder, with nothing to share.
@dataclass(frozen=True)
class TruckData:
    """Tractor (2 axles) + semitrailer (3 axles) on a fifth wheel, like VBI-2D's 2A3 (values generic)."""

    tractor_mass: float = 6_500.0
    tractor_pitch_inertia: float = 2.5e4
    trailer_mass: float = 28_000.0
    trailer_pitch_inertia: float = 6.0e5
    wheelbase: float = 3.6  # tractor front to rear axle
    fifth_wheel: float = 3.2  # behind the tractor front axle
    kingpin_to_tridem: float = 7.7  # kingpin to the middle trailer axle
    tridem_spacing: float = 1.31
    axle_mass: tuple[float, float, float] = (600.0, 1_000.0, 750.0)  # front, drive, trailer
    suspension_stiffness: tuple[float, float, float] = (4.0e5, 1.0e6, 1.2e6)
    suspension_damping: tuple[float, float, float] = (1.0e4, 2.0e4, 2.0e4)
    tyre_stiffness: tuple[float, float, float] = (1.75e6, 3.5e6, 3.5e6)
    tyre_damping: tuple[float, float, float] = (0.0, 0.0, 0.0)


def tractor_semitrailer(data: TruckData = TruckData(), gravity: float = 9.81) -> VehicleDescription:
    """Tractor and semitrailer bodies (bounce, pitch) joined at the fifth wheel (a joint constraint:
    both share the vertical displacement of the coupling point); five axles with tyres."""
    fw = -data.fifth_wheel
    tractor_x = -data.wheelbase / 2.0
    middle = fw - data.kingpin_to_tridem
    trailer_x = (fw + middle) / 2.0
    bodies = (
        Body("tractor", data.tractor_mass, tractor_x, data.tractor_pitch_inertia, carbody=True),
        Body("trailer", data.trailer_mass, trailer_x, data.trailer_pitch_inertia),
    )
    kinds = [(0.0, "tractor", 0), (-data.wheelbase, "tractor", 1)]
    kinds += [(middle + s * data.tridem_spacing, "trailer", 2) for s in (1, 0, -1)]
    axles = tuple(
        Axle(
            x,
            body,
            data.suspension_stiffness[k],
            data.suspension_damping[k],
            data.axle_mass[k],
            data.tyre_stiffness[k],
            data.tyre_damping[k],
        )
        for x, body, k in kinds
    )
    return VehicleDescription(
        axles,
        bodies,
        joints=(Joint("tractor", "trailer", fw),),
        gravity=gravity,
        name="tractor-semitrailer 2+3 axles",
    )


LIBRARY = {
    "coach": lambda **kw: coach(replace(CoachData(), **kw)),
    "train": lambda n_coaches=16, **kw: train(n_coaches, replace(CoachData(), **kw)),
    "articulated_train": lambda n_bodies=10, **kw: articulated_train(n_bodies, replace(CoachData(), **kw)),
    "tractor_semitrailer": lambda **kw: tractor_semitrailer(replace(TruckData(), **kw)),
}
