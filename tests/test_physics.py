"""Closed-form checks of the plant model (docs/physics.md, 'Checks')."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mamr_cosim.model import ParameterError, Plant, PlantParams, motor_force, wrap_angle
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


# ---------------------------------------------------------------- actuators and contacts
def test_per_wheel_friction_defaults_to_the_common_values():
    both = PlantParams(mu_k=0.5, mu_s=0.6)
    assert both.wheel_friction(1) == both.wheel_friction(2) == (0.5, 0.6)
    mixed = PlantParams(mu_k=0.5, mu_s=0.6, mu_k_1=0.3, mu_s_2=0.8)
    assert mixed.wheel_friction(1) == (0.3, 0.6) and mixed.wheel_friction(2) == (0.5, 0.8)
    # per-wheel values equal to the common ones give the same run, bit for bit
    a = Plant(PlantParams())
    b = Plant(PlantParams(mu_k_1=0.7, mu_s_1=0.9, mu_k_2=0.7, mu_s_2=0.9))
    for F, left, right in ((11.0, True, False), (14.0, False, True), (0.0, True, True)):
        a.step(F, left, right, 0.2)
        b.step(F, left, right, 0.2)
    assert a.get_state() == b.get_state()


@pytest.mark.parametrize("name,value,fragment", [
    ("mu_k_1", -0.5, "parameter mu_k_1 must be zero or positive, or -1 to use mu_k"),
    ("mu_s_2", -2.0, "parameter mu_s_2 must be zero or positive, or -1 to use mu_s"),
    ("mu_k_2", 0.95, "parameter mu_s must be >= mu_k_2 on the Brake 2 wheel"),
    ("v_noload", -1.0, "parameter v_noload must be zero or positive"),
    ("tau_motor", float("inf"), "parameter tau_motor must be a finite number"),
    ("brake_delay_on", -0.01, "parameter brake_delay_on must be zero or positive"),
    ("c_roll", -0.01, "parameter c_roll must be zero or positive"),
])
def test_new_parameters_are_validated(name, value, fragment):
    with pytest.raises(ParameterError, match=fragment):
        PlantParams(**{name: value})


def _static_threshold(mu_s):
    """Drive force at which a braked wheel at rest starts to slip (one brake)."""
    return mu_s * P.normal_load * (1.0 + P.m * P.b ** 2 / P.yaw_inertia_axle)


@pytest.mark.parametrize("left", [True, False])
def test_pivot_slips_on_the_wheel_with_the_lower_static_friction(left):
    params = PlantParams(mu_k_1=0.4, mu_s_1=0.5)         # Brake 1 wheel worn; Brake 2 as before
    F = 10.0
    assert _static_threshold(0.5) < F < _static_threshold(P.mu_s)
    plant = Plant(params)
    plant.step(F, left, not left, 0.2)
    if left:                                              # the worn wheel slips
        assert not plant.stuck_left and plant.wheel_speeds[0] > 0.0
    else:                                                 # the other one holds
        assert plant.stuck_right and abs(plant.wheel_speeds[1]) < 1e-12


def test_asymmetric_friction_yaws_a_two_brake_coast_down_towards_the_grippier_wheel():
    # axle through the CoM (alpha = 0): no gyroscopic coupling, so the rates are constant
    params = PlantParams(alpha=0.0, mu_k_1=0.5, mu_s_1=0.6)     # less friction on the left
    plant = Plant(params)
    plant.u = 1.0
    plant.step(0.0, True, True, 0.05)
    # both slide for 50 ms: the right wheel brakes harder, the robot turns right (omega < 0)
    assert not plant.stuck_left and not plant.stuck_right
    N = P.normal_load
    # u' = -(mu1 + mu2) N / m and omega' = b (mu1 - mu2) N / I while both slide forward
    assert plant.u == pytest.approx(1.0 - (0.5 + 0.7) * N / P.m * 0.05, rel=1e-12)
    assert plant.omega == pytest.approx(P.b * (0.5 - 0.7) * N / P.I * 0.05, rel=1e-12)


def test_motor_speed_limit_and_rolling_resistance_give_the_closed_form_terminal_speed():
    v0, c_roll = 1.5, 0.02
    plant = Plant(PlantParams(v_noload=v0, c_roll=c_roll))
    for _ in range(200):
        plant.step(P.F_max, False, False, 0.05)            # 10 s, time constant m v0 / F_max = 0.3 s
    # F_max (1 - v / v0) = 2 c_roll N: the two free wheels roll, the drive wheel pushes
    v_t = v0 * (1.0 - 2.0 * c_roll * P.normal_load / P.F_max)
    assert plant.u == pytest.approx(v_t, rel=1e-9)
    assert plant.drive_force == pytest.approx(2.0 * c_roll * P.normal_load, rel=1e-6)
    assert plant.omega == 0.0 and plant.y == 0.0
    # a smaller command is limited the same way once the speed asks for less than it
    slow = Plant(PlantParams(v_noload=v0))
    for _ in range(200):
        slow.step(6.0, False, False, 0.05)
    assert slow.u == pytest.approx(v0, rel=1e-6)       # no resistance: the no-load speed
    back = Plant(PlantParams(v_noload=v0, c_roll=c_roll))
    for _ in range(200):
        back.step(-P.F_max, False, False, 0.05)
    assert back.u == pytest.approx(-v_t, rel=1e-9)


def test_motor_speed_limit_does_not_cap_a_force_against_the_motion():
    plant = Plant(PlantParams(v_noload=1.5))
    plant.u = 1.2                                        # forward, near the no-load speed
    plant.step(-P.F_max, False, False, 0.001)           # braking with the drive: full force
    assert plant.drive_force == -P.F_max
    fwd = Plant(PlantParams(v_noload=1.5))
    fwd.u = 1.2
    fwd.step(P.F_max, False, False, 0.001)
    assert fwd.drive_force == pytest.approx(P.F_max * (1 - 1.2 / 1.5), rel=1e-12)


def test_force_lag_step_response_reaches_63_percent_at_tau():
    tau, F0 = 0.05, 10.0
    plant = Plant(PlantParams(tau_motor=tau))
    plant.step(F0, False, False, tau)
    assert plant.drive_force == pytest.approx(F0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    plant.step(F0, False, False, 4 * tau)
    T = 5 * tau
    assert plant.drive_force == pytest.approx(F0 * (1.0 - math.exp(-5.0)), rel=1e-12)
    # u(T) = F0 / m (T - tau (1 - e^(-T / tau)))
    assert plant.u == pytest.approx(F0 / P.m * (T - tau * (1.0 - math.exp(-5.0))), rel=5e-3)
    # the dead zone acts on the command: the force decays to zero after a small one
    plant.step(1.0, False, False, 10 * tau)
    assert abs(plant.drive_force) < F0 * math.exp(-9.9)


def _coast(params, u0, brakes, t_max=20.0):
    plant = Plant(params)
    plant.u = u0
    t = 0.0
    while plant.u != 0.0 and t < t_max:
        plant.step(0.0, *brakes, params.substep)
        t += params.substep
    return plant, t


def test_brake_engage_delay_adds_the_distance_travelled_during_the_delay():
    u0, delay = 1.0, 0.02
    ideal, t_ideal = _coast(PlantParams(), u0, (True, True))
    late = Plant(PlantParams(brake_delay_on=delay))
    late.step(0.0, False, False, 0.01)                  # brakes released, rolling at u0
    late.u = u0
    late.x = 0.0
    t = 0.0
    while late.u != 0.0:
        late.step(0.0, True, True, P.substep)           # command both brakes at t = 0
        t += P.substep
    # distance = u0 delay + u0^2 / (2 a) with a = 2 mu_k g / 3
    a = 2 * P.mu_k * P.g / 3
    assert late.x == pytest.approx(u0 * delay + u0 ** 2 / (2 * a), rel=0.01)
    assert late.x - ideal.x == pytest.approx(u0 * delay, abs=1e-12)
    assert t - t_ideal == pytest.approx(delay, abs=1e-9)


def test_brake_release_delay_holds_the_robot_for_the_delay():
    delay, F, T = 0.03, 6.0, 0.2
    plant = Plant(PlantParams(brake_delay_off=delay))
    plant.step(F, True, True, 0.05)                     # both brakes hold against 6 N
    assert plant.u == 0.0 and plant.x == 0.0
    plant.step(F, False, False, T)                      # released at t = 0; grip ends at delay
    # then free: u = F / m (T - delay)
    assert plant.u == pytest.approx(F / P.m * (T - delay), rel=1e-12)


def test_a_brake_command_withdrawn_within_the_delay_never_grips():
    plant = Plant(PlantParams(brake_delay_on=0.02))
    plant.step(0.0, False, False, 0.01)
    plant.u = 1.0
    plant.step(0.0, True, False, 0.01)                  # on for 10 ms, less than the delay
    plant.step(0.0, False, False, 0.05)
    assert plant.u == 1.0 and plant.omega == 0.0
    assert plant.brake_state == [False, False]


def test_a_zero_delay_on_one_transition_acts_at_once():
    plant = Plant(PlantParams(brake_delay_off=0.05))    # engage delay 0
    plant.step(0.0, False, False, 0.01)
    plant.u = 1.0
    plant.step(0.0, True, True, 0.001)
    ideal = Plant(PlantParams())
    ideal.u = 1.0
    ideal.step(0.0, True, True, 0.001)
    assert (plant.u, plant.x) == (ideal.u, ideal.x)


def test_rolling_resistance_coast_down_matches_closed_form_and_never_reverses():
    u0, c_roll = 1.0, 0.02
    params = PlantParams(c_roll=c_roll)
    plant, t = _coast(params, u0, (False, False))
    a = 2 * c_roll * P.g / 3                            # two free wheels, N = m g / 3 each
    assert plant.u == 0.0 and plant.omega == 0.0
    assert t == pytest.approx(u0 / a, rel=1e-3)
    assert plant.x == pytest.approx(u0 ** 2 / (2 * a), rel=1e-3)
    plant.step(0.0, False, False, 1.0)                  # at rest it stays at rest
    assert plant.u == 0.0 and plant.x == pytest.approx(u0 ** 2 / (2 * a), rel=1e-3)
    # a spin about the axle through the CoM decays at omega' = -2 b c_roll N / I and stops
    # without turning back
    spin = Plant(PlantParams(alpha=0.0, c_roll=c_roll))
    spin.omega = 2.0
    t = 0.0
    while spin.omega != 0.0:
        spin.step(0.0, False, False, P.substep)
        t += P.substep
        assert spin.omega >= 0.0
    assert t == pytest.approx(2.0 * P.I / (2 * P.b * c_roll * P.normal_load), rel=1e-3)
    # with one brake on, the free wheel's rolling resistance adds to the sliding friction
    slide = Plant(params)
    slide.u = 1.0
    slide.step(0.0, True, False, 0.01)
    plain = Plant(P)
    plain.u = 1.0
    plain.step(0.0, True, False, 0.01)
    assert slide.u < plain.u


@settings(max_examples=40, deadline=None)
@given(u=st.floats(-2, 2), omega=st.floats(-6, 6),
       brakes=st.lists(st.tuples(st.booleans(), st.booleans()), min_size=5, max_size=30))
def test_energy_never_increases_with_rolling_resistance_and_delays(u, omega, brakes):
    plant = Plant(PlantParams(c_roll=0.02, brake_delay_on=0.015, brake_delay_off=0.007,
                              mu_k_1=0.5, mu_s_1=0.6))
    plant.u, plant.omega = u, omega
    energy = plant.kinetic_energy
    for left, right in brakes:
        plant.step(0.0, left, right, 0.01)
        e = plant.kinetic_energy
        assert e <= energy * (1 + 1e-12) + 1e-15
        energy = e


def test_state_round_trip_mid_delay_and_mid_lag_is_bit_exact():
    import json

    params = PlantParams(tau_motor=0.02, v_noload=1.5, brake_delay_on=0.025,
                         brake_delay_off=0.015, c_roll=0.015, mu_k_2=0.6, mu_s_2=0.8)
    inputs = [(12.0, False, False), (12.0, True, False), (3.0, True, True), (8.0, False, True),
              (-9.0, False, False), (0.0, True, True)] * 3
    a = Plant(params, 0.1, 0.2, 0.3)
    for F, left, right in inputs[:5]:
        a.step(F, left, right, 0.01)                    # a brake change is pending now
    saved = json.loads(json.dumps(a.get_state()))       # as the FMU serialises it
    rest = [a.step(*i, 0.01) or a.get_state() for i in inputs[5:]]
    b = Plant(params)
    b.set_state(saved)
    assert [b.step(*i, 0.01) or b.get_state() for i in inputs[5:]] == rest


def test_a_delay_between_substeps_takes_effect_at_the_next_substep():
    # 12.5 ms at 1 ms substeps: the brakes grip from the substep that starts at 13 ms
    u0, delay = 1.0, 0.0125
    ideal, _ = _coast(PlantParams(), u0, (True, True))
    late = Plant(PlantParams(brake_delay_on=delay))
    late.step(0.0, False, False, 0.01)
    late.u, late.x = u0, 0.0
    while late.u != 0.0:
        late.step(0.0, True, True, 0.01)
    assert late.x - ideal.x == pytest.approx(u0 * 0.013, abs=1e-12)


def axle_midpoint(plant):
    c, s = math.cos(plant.theta), math.sin(plant.theta)
    a = plant.params.alpha
    return plant.x + c * a, plant.y + s * a


# the geometry of turning in place (docs/controller.md, "Turning in place"): a forward pivot
# about the left wheel and a backward pivot about the right wheel, both turning left, then
# the same to the right, and straight rolls with both brakes off
_PIVOT_SEQUENCE = [(4.0, True, False, 0.5), (0.0, True, True, 0.2), (-4.0, False, True, 0.5),
                   (3.0, False, False, 0.3), (-4.0, True, False, 0.4), (0.0, True, True, 0.2),
                   (4.0, False, True, 0.6), (-3.0, False, False, 0.2), (0.0, True, True, 0.3)]


def test_axle_midpoint_never_moves_sideways():
    # the axle constraint: the body point (alpha, 0) has no lateral velocity, so over every
    # substep (a constant twist: an arc) it moves along the chord at the mean heading
    plant = Plant(P, 0.2, -0.1, 0.3)
    worst, moved = 0.0, 0.0
    for F, left, right, T in _PIVOT_SEQUENCE:
        for _ in range(round(T / P.substep)):
            m0, th0 = axle_midpoint(plant), plant.theta
            plant.step(F, left, right, P.substep)
            m1, th1 = axle_midpoint(plant), plant.theta
            mid = th0 + 0.5 * wrap_angle(th1 - th0)
            dx, dy = m1[0] - m0[0], m1[1] - m0[1]
            worst = max(worst, abs(-math.sin(mid) * dx + math.cos(mid) * dy))
            moved += math.hypot(dx, dy)
    assert moved > 0.1
    assert worst <= 1e-12


def test_lateral_offset_from_a_fixed_point_grows_with_the_turn():
    # in the body frame, the CoM's offset (a, l) from a fixed ground point obeys
    # dl/dtheta = -alpha - a whatever the drive does: a turn of Theta in one direction
    # shifts l by -alpha Theta unless the CoM is on average -alpha ahead of the point
    plant = Plant(P, 0.0, 0.0, 0.0)

    def offset():
        c, s = math.cos(plant.theta), math.sin(plant.theta)
        return c * plant.x + s * plant.y, -s * plant.x + c * plant.y

    a0, l0 = offset()
    integral = turned = 0.0
    for F, left, right, T in _PIVOT_SEQUENCE:
        for _ in range(round(T / P.substep)):
            a_before, th0 = offset()[0], plant.theta
            plant.step(F, left, right, P.substep)
            a_after, dth = offset()[0], wrap_angle(plant.theta - th0)
            integral += (-P.alpha - 0.5 * (a_before + a_after)) * dth
            turned += abs(dth)
    a1, l1 = offset()
    assert turned > 2.0 and plant.u == 0.0
    assert l1 - l0 == pytest.approx(integral, abs=1e-6)


@pytest.mark.parametrize("left", [True, False])
def test_com_after_a_pivot_is_the_closed_form(left):
    # pivoting about the wheel at body a_i = (alpha, y_i) from (C, theta) to theta':
    # C' = C + (R(theta) - R(theta')) a_i  (the ground point P = C + R(theta) a_i stays)
    plant = Plant(P, 0.1, 0.2, -0.7)
    y_i = P.b if left else -P.b
    c0, th0 = (plant.x, plant.y), plant.theta
    for _ in range(60):
        plant.step(4.0 if left else -4.0, left, not left, 0.01)
    th1 = plant.theta
    assert th1 - th0 > 0.2                 # both turn left: forward on the left, backward on the right
    expect_x = c0[0] + (math.cos(th0) - math.cos(th1)) * P.alpha - (math.sin(th0) - math.sin(th1)) * y_i
    expect_y = c0[1] + (math.sin(th0) - math.sin(th1)) * P.alpha + (math.cos(th0) - math.cos(th1)) * y_i
    assert plant.x == pytest.approx(expect_x, abs=1e-9)
    assert plant.y == pytest.approx(expect_y, abs=1e-9)
