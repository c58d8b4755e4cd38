"""Closed-form checks of the plant model (PHYSICS.md, 'Checks that must hold')."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mamr_cosim.model import ParameterError, Plant, PlantParams, motor_force
from mamr_cosim.model.plant import solve_two_contacts

P = PlantParams()


def wheel_ground_point(plant, y_p):
    c, s = math.cos(plant.theta), math.sin(plant.theta)
    a = plant.params.alpha
    return plant.x + c * a - s * y_p, plant.y + s * a + c * y_p


def test_coast_down_with_both_brakes_matches_closed_form():
    u0 = 1.0
    plant = Plant(P)
    plant.u = u0
    decel = 2 * P.mu_k * P.g / 3           # two sliding contacts, N = m g / 3 each
    t_stop, d_stop = u0 / decel, u0 ** 2 / (2 * decel)
    t = 0.0
    while plant.u > 0.0:
        plant.step(0.0, True, True, P.substep)
        t += P.substep
    assert plant.u == 0.0 and plant.omega == 0.0
    assert plant.stuck_left and plant.stuck_right
    assert t == pytest.approx(t_stop, rel=0.01)
    assert plant.x == pytest.approx(d_stop, rel=0.01)
    assert plant.y == 0.0 and plant.theta == 0.0


@pytest.mark.parametrize("left", [True, False])
def test_pivot_about_stuck_wheel_keeps_its_ground_point_fixed(left):
    plant = Plant(P, 0.3, -0.2, 0.4)
    y_p = P.b if left else -P.b
    p0 = wheel_ground_point(plant, y_p)
    drift = 0.0
    F = 2.0
    for _ in range(100):                    # 1 s in 10 ms communication steps
        plant.step(F, left, not left, 0.01)
        px, py = wheel_ground_point(plant, y_p)
        drift = max(drift, math.hypot(px - p0[0], py - p0[1]))
        assert plant.stuck_left == left and plant.stuck_right == (not left)
    assert drift <= 1e-9
    # fixed-axis rotation emerges: theta'' = y_p F / I_p (paper eq. 14)
    expected = 0.4 + 0.5 * y_p * F / P.pivot_inertia(y_p) * 1.0 ** 2
    assert plant.theta == pytest.approx(expected, abs=2e-3)


def test_pivot_wheel_slips_when_force_exceeds_static_friction():
    plant = Plant(P)
    plant.step(P.F_max, True, False, 0.05)  # 15 N: more than the left wheel can hold
    assert not plant.stuck_left
    assert plant.wheel_speeds[0] > 0.0


@settings(max_examples=60, deadline=None)
@given(u=st.floats(-2, 2), omega=st.floats(-6, 6),
       brakes=st.lists(st.tuples(st.booleans(), st.booleans()), min_size=5, max_size=40))
def test_kinetic_energy_never_increases_without_drive(u, omega, brakes):
    plant = Plant(P)
    plant.u, plant.omega = u, omega
    energy = plant.kinetic_energy
    for left, right in brakes:
        plant.step(0.0, left, right, 0.01)
        e = plant.kinetic_energy
        assert e <= energy * (1 + 1e-12) + 1e-15
        energy = e


def _slide_run(substep, T=0.3):
    plant = Plant(PlantParams(substep=substep))
    plant.u = 1.0
    plant.step(10.0, True, False, T)        # left wheel slides the whole time
    assert not plant.stuck_left
    return plant


def test_error_shrinks_at_first_order_as_substep_halves():
    ref = _slide_run(2.5e-6)
    errors = []
    for h in (4e-3, 2e-3, 1e-3, 5e-4):
        p = _slide_run(h)
        errors.append(math.hypot(p.x - ref.x, p.y - ref.y) + abs(p.theta - ref.theta) * 0.1)
    ratios = [a / b for a, b in zip(errors, errors[1:], strict=False)]
    assert all(1.7 < r < 2.3 for r in ratios), ratios


@settings(max_examples=300, deadline=None)
@given(v1=st.floats(-1, 1), v2=st.floats(-1, 1), c1=st.floats(1e-4, 0.05), c2=st.floats(1e-4, 0.05))
def test_two_contact_solution_satisfies_coulomb_complementarity(v1, v2, c1, c2):
    A, B = Plant(P)._A, Plant(P)._B
    p1, p2, s1, s2 = solve_two_contacts(v1, v2, A, B, c1, c2)
    w1 = v1 + A * p1 + B * p2
    w2 = v2 + B * p1 + A * p2
    for p, w, c, stuck in ((p1, w1, c1, s1), (p2, w2, c2, s2)):
        assert abs(p) <= c * (1 + 1e-12)
        if stuck:
            assert abs(w) < 1e-12
        else:
            assert p == pytest.approx(-c * math.copysign(1.0, w))
    # friction only dissipates: p . v+ <= 0
    assert p1 * w1 + p2 * w2 <= 1e-15


def test_motor_dead_zone_and_saturation():
    assert motor_force(1.4, 15.0, 1.5) == 0.0
    assert motor_force(-1.4, 15.0, 1.5) == 0.0
    assert motor_force(1.5, 15.0, 1.5) == 1.5
    assert motor_force(40.0, 15.0, 1.5) == 15.0
    assert motor_force(-40.0, 15.0, 1.5) == -15.0
    plant = Plant(P)
    plant.step(1.0, False, False, 0.5)      # below the dead zone: nothing moves
    assert plant.u == 0.0 and plant.x == 0.0


def test_free_drive_accelerates_as_f_over_m():
    plant = Plant(P)
    plant.step(6.0, False, False, 0.5)
    assert plant.u == pytest.approx(6.0 / P.m * 0.5, rel=1e-12)
    # semi-implicit Euler: x_n = h^2 a n (n + 1) / 2 = a T^2 / 2 (1 + h / T), first order in h
    assert plant.x == pytest.approx(0.5 * 6.0 / P.m * 0.25 * (1 + P.substep / 0.5), rel=1e-12)


@pytest.mark.parametrize("name,value,fragment", [
    ("m", -3.0, "parameter m must be positive"),
    ("I", 0.0, "parameter I must be positive"),
    ("b", -0.1, "parameter b must be positive"),
    ("mu_k", -0.1, "parameter mu_k must be zero or positive"),
    ("substep", 0.0, "parameter substep must be positive"),
    ("mu_s", 0.5, "parameter mu_s must be >= mu_k"),
    ("m", float("nan"), "parameter m must be a finite number"),
])
def test_parameters_are_validated_with_a_message_naming_them(name, value, fragment):
    with pytest.raises(ParameterError, match=fragment):
        PlantParams(**{name: value})


def test_step_cuts_interval_into_equal_substeps():
    a, b = Plant(P), Plant(P)
    a.step(8.0, True, False, 0.01)
    for _ in range(10):
        b.step(8.0, True, False, 0.001)
    assert (a.x, a.y, a.theta, a.u, a.omega) == pytest.approx((b.x, b.y, b.theta, b.u, b.omega), abs=1e-15)


def test_braked_wheel_at_rest_holds_with_static_friction():
    # from rest, one brake: the wheel holds while |f| = F / (1 + m b^2 / Ia) <= mu_s N
    ratio = 1.0 / (1.0 + P.m * P.b ** 2 / P.yaw_inertia_axle)
    f_static, f_kinetic = P.mu_s * P.normal_load / ratio, P.mu_k * P.normal_load / ratio
    assert f_kinetic < 11.0 < f_static < P.F_max
    plant = Plant(P)                        # at rest, no wheel flagged as stuck yet
    plant.step(11.0, True, False, 0.2)      # between the kinetic and static thresholds
    assert plant.stuck_left
    assert abs(plant.wheel_speeds[0]) < 1e-12
    slip = Plant(P)
    slip.step(f_static * 1.05, True, False, 0.2)
    assert not slip.stuck_left and slip.wheel_speeds[0] > 0.0
