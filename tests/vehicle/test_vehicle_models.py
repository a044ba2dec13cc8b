"""Moving-mass and moving-force models, path kinematics, parameter checks and core state save/restore."""

import math

import numpy as np
import pytest
from vbi_fmus.vehicle.vbi_vehicle import (
    PathMotion,
    RoadSequence,
    VehicleParameters,
    build_model,
    static_axle_loads,
)

G = 9.81


def vehicle(**overrides) -> VehicleParameters:
    base = dict(
        body_mass=1.2e4,
        body_pitch_inertia=1.5e5,
        axle_offset=(2.5, -1.5),
        suspension_stiffness=(4e5, 6e5),
        suspension_damping=(1e4, 2e4),
        wheel_mass=(300.0, 500.0),
    )
    base.update(overrides)
    return VehicleParameters(**base)


def test_moving_mass_force_is_mass_times_gravity_plus_road_acceleration():
    p = vehicle(model="moving_mass")
    masses = static_axle_loads(p) / G
    A, om = 0.005, 12.0
    # The road acceleration is the 4-point backward difference, truncation (11/12) h^2 w'''' , i.e. a
    # relative error (11/12)(om h)^2 = 3.7e-4 at om h = 0.02; asserted at 1e-3 of the dynamic amplitude.
    # Its O(h) start-up lasts three steps, which are skipped.
    h = 0.02 / om
    model = build_model(p)
    model.place(np.zeros(2), np.array([A * om, -A * om]))
    for i in range(1, 2000):
        t = i * h
        w = np.array([A * np.sin(om * t), -A * np.sin(om * t)])
        model.step(h, w, None)
        if i <= 3:
            continue
        expected = masses * (G + np.array([1.0, -1.0]) * (-A * om**2 * np.sin(om * t)))
        np.testing.assert_allclose(
            model.contact_force, expected, rtol=0, atol=1e-3 * masses.max() * A * om**2
        )
        np.testing.assert_array_equal(model.wheel_z, w)
        share = masses / masses.sum()
        assert model.body[0] == pytest.approx(share @ w, abs=1e-18)
        assert model.body[3:] == (0.0, 0.0, 0.0)


def test_moving_mass_on_a_kink_recovers():
    # A slope change (a wheel rolling onto a deflected span) must not leave a lasting acceleration
    # error: the backward difference forgets it after three steps.
    p = vehicle(
        model="moving_mass",
        axle_offset=(0.0,),
        suspension_stiffness=(4e5,),
        suspension_damping=(0.0,),
        wheel_mass=(0.0,),
    )
    model = build_model(p)
    model.place([0.0], [0.0])
    h, rate = 1e-3, -0.002
    for i in range(1, 200):
        t = i * h
        model.step(h, [0.0 if t <= 0.05 else rate * (t - 0.05)], None)
        if t > 0.05 + 4 * h:
            assert model.contact_force[0] == pytest.approx(p.body_mass * G, rel=1e-9)


def test_moving_force_ignores_the_road():
    p = vehicle(model="moving_force")
    model = build_model(p)
    model.place(np.array([0.01, -0.02]), np.zeros(2))
    for i in range(1, 100):
        w = np.array([0.01 * np.sin(0.3 * i), 0.02 * np.cos(0.2 * i)])
        model.step(1e-3, w, np.zeros(2))
        np.testing.assert_array_equal(model.contact_force, static_axle_loads(p))
        np.testing.assert_array_equal(model.wheel_z, w)
        assert model.body == (0.0,) * 6


def test_constant_speed_motion():
    motion = PathMotion(start_position=-30.0, speed=25.0, start_time=1.0)
    assert motion.centroid(1.0) == -30.0
    assert motion.centroid(3.0) == pytest.approx(20.0)
    assert motion.stop_time == math.inf


def test_braking_stops_and_never_reverses():
    motion = PathMotion(start_position=0.0, speed=20.0, acceleration=-4.0)
    assert motion.stop_time == pytest.approx(5.0)
    assert motion.centroid(2.0) == pytest.approx(40.0 - 8.0)
    stop = 20.0**2 / (2 * 4.0)
    for t in (5.0, 6.0, 100.0):
        assert motion.centroid(t) == pytest.approx(stop)
        assert motion.velocity(t) == 0.0


def test_vectorised_centroids_and_the_inverse_of_the_travel():
    motion = PathMotion(start_position=-5.0, speed=20.0, acceleration=-4.0, start_time=0.3)
    times = np.linspace(0.0, 8.0, 801)  # before the start, braking, and standing from t = 5.3 s
    assert np.array_equal(motion.centroids(times), [motion.centroid(t) for t in times])  # same operations
    assert motion.max_distance == 50.0  # v²/(2|a|)
    for d in (0.5, 10.0, 32.0, 49.999):
        assert motion.centroid(motion.time_to_travel(d)) + 5.0 == pytest.approx(d, rel=1e-12)
    assert motion.time_to_travel(0.0) == 0.3 and math.isinf(motion.time_to_travel(50.0 + 1e-9))
    assert PathMotion(0.0, 10.0).time_to_travel(25.0) == 2.5


def test_negative_speed_is_rejected():
    with pytest.raises(ValueError, match="speed"):
        PathMotion(0.0, -1.0)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (dict(model="bogie"), "model"),
        (dict(road_rate_source="guess"), "road_rate_source"),
        (dict(axle_offset=(-1.5, 2.5)), "front"),
        (dict(suspension_stiffness=(4e5, -1.0)), "suspension_stiffness"),
        (dict(wheel_mass=(300.0,)), "wheel_mass"),
        (dict(body_pitch_inertia=0.0), "body_pitch_inertia"),
        (dict(tyre_damping=(10.0, 0.0)), "tyre_damping"),
        (dict(body_mass=0.0), "body_mass"),
        (dict(model="moving_mass", gravity=0.0), "gravity"),
        (
            dict(
                axle_offset=tuple(range(9, 0, -1)),
                suspension_stiffness=(1.0,) * 9,
                suspension_damping=(0.0,) * 9,
                wheel_mass=(0.0,) * 9,
            ),
            "n_axles",
        ),
    ],
)
def test_bad_parameters_are_rejected(overrides, message):
    with pytest.raises(ValueError, match=message):
        vehicle(**overrides)


def test_input_rate_source_uses_the_given_rate():
    road = RoadSequence(1, "input")
    road.start([0.0], [1.0])
    road.advance(0.1, [0.5], [3.0])
    assert road.wdot[0] == 3.0
    newmark = RoadSequence(1, "newmark")
    newmark.start([0.0], [1.0])
    newmark.advance(0.1, [0.5], [3.0])
    assert newmark.wdot[0] == pytest.approx(2 / 0.1 * 0.5 - 1.0)


@pytest.mark.parametrize("model", ["moving_vehicle", "moving_mass", "moving_force"])
def test_core_state_restore_is_bit_identical(model):
    p = vehicle(
        model=model,
        tyre_stiffness=(0.0, 2e6) if model == "moving_vehicle" else None,
        tyre_damping=(0.0, 300.0) if model == "moving_vehicle" else None,
    )
    m = build_model(p)
    m.place(np.zeros(2), np.zeros(2))

    def road(i):
        return np.array([0.01 * np.sin(0.05 * i), 0.01 * np.sin(0.05 * i - 1.0)])

    for i in range(1, 20):
        m.step(1e-3, road(i), None)
    saved = m.get_state()

    def run():
        out = []
        for i in range(20, 40):
            m.step(1e-3, road(i), None)
            out.append(np.concatenate([m.contact_force, m.wheel_z, m.body]))
        return np.array(out)

    first = run()
    m.set_state(saved)
    second = run()
    m.set_state(saved)
    third = run()
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)


def quarter_car_recipe(m_c, k, c, m_w, kt, ct, w_seq, h, wdot0, g=G, rate="backward"):
    """The quarter-car recipe of fmus/vehicle/README.md, written out in scalars (what a C port does)."""
    F_s = (m_c + m_w) * g
    M = np.array([m_c, m_w])
    K = np.array([[k, -k], [-k, k + kt]])
    C = np.array([[c, -c], [-c, c + ct]])

    def start(wd):
        w = w_seq[0]
        if kt == 0.0:
            z, zd, zdd = w, 0.0, c * wd / m_c
            return (z, zd, zdd), F_s + c * wd
        q = np.array([w, w])
        v = np.array([0.0, 0.0 if m_w > 0 or c + ct == 0 else ct * wd / (c + ct)])
        r = np.array([0.0, kt * w + ct * wd]) - K @ q - C @ v
        a = np.where(M > 0, r / np.where(M > 0, M, 1.0), 0.0)
        return (q, v, a), F_s + kt * (w - q[1]) + ct * (wd - v[1])

    state, force0 = start(wdot0)
    forces = [force0]
    wd = wdot0
    if rate == "backward":  # the rate at t0 is the first step's, the start redone with it
        wd = (w_seq[1] - w_seq[0]) / h
        state, _ = start(wd)
    if kt == 0.0:
        z, zd, zdd = state
    else:
        q, v, a = state
    w, wdd = w_seq[0], 0.0
    w1, w2 = w - h * wd, w - 2 * h * wd
    for w_new in w_seq[1:]:
        wdd_new = (2 * w_new - 5 * w + 4 * w1 - w2) / h**2
        wd_new = (3 * w_new - 4 * w + w1) / (2 * h) if rate == "backward" else 2 / h * (w_new - w) - wd
        w2, w1, w, wd, wdd = w1, w, w_new, wd_new, wdd_new
        if kt == 0.0:
            k_eff = k + 2 * c / h + 4 * m_c / h**2
            rhs = k * w + c * wd + m_c * (4 / h**2 * z + 4 / h * zd + zdd) + c * (2 / h * z + zd)
            z_new = rhs / k_eff
            zdd_new = 4 / h**2 * (z_new - z) - 4 / h * zd - zdd
            zd = zd + h / 2 * (zdd + zdd_new)
            z, zdd = z_new, zdd_new
            forces.append(F_s + m_w * wdd - k * (z - w) - c * (zd - wd))
        else:
            k_eff = K + 2 / h * C + np.diag(4 / h**2 * M)
            rhs = np.array([0.0, kt * w + ct * wd]) + M * (4 / h**2 * q + 4 / h * v + a) + C @ (2 / h * q + v)
            q_new = np.linalg.solve(k_eff, rhs)
            a_new = 4 / h**2 * (q_new - q) - 4 / h * v - a
            v = v + h / 2 * (a + a_new)
            q, a = q_new, a_new
            forces.append(F_s + kt * (w - q[1]) + ct * (wd - v[1]))
    return np.array(forces)


@pytest.mark.parametrize("rate", ["backward", "newmark"])
@pytest.mark.parametrize(
    "m_w, kt, ct", [(60.0, 0.0, 0.0), (0.0, 0.0, 0.0), (60.0, 3e5, 300.0), (0.0, 3e5, 300.0)]
)
def test_readme_recipe_reproduces_the_quarter_car(m_w, kt, ct, rate):
    # The README is the contract of the C re-implementation (to 1e-6); here it must agree with the
    # core to rounding (1e-9 of the static load covers the 1/h^2-scaled terms).
    m_c, k, c, h = 1000.0, 4e4, 2.5e3, 1e-3
    t = h * np.arange(400)
    w_seq = 0.01 * np.sin(9.0 * t) + 0.002 * t
    wdot0 = 0.01 * 9.0 + 0.002
    expected = quarter_car_recipe(m_c, k, c, m_w, kt, ct, w_seq, h, wdot0, rate=rate)
    model = build_model(
        VehicleParameters(
            body_mass=m_c,
            axle_offset=(0.0,),
            suspension_stiffness=(k,),
            suspension_damping=(c,),
            wheel_mass=(m_w,),
            tyre_stiffness=(kt,),
            tyre_damping=(ct,),
            road_rate_source=rate,
        )
    )
    model.place(w_seq[:1], [wdot0])
    got = [model.contact_force[0]]
    for w in w_seq[1:]:
        model.step(h, [w], None)
        got.append(model.contact_force[0])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * expected[0])
