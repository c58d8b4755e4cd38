"""Controller unit checks: waypoint strings, the reaching law's sign, the pivot start point."""

import math

import pytest

from mamr_cosim.model import (
    ControllerParams,
    ParameterError,
    Phase,
    Plant,
    PlantParams,
    SmcController,
    format_waypoints,
    parse_waypoints,
    wrap_angle,
)


def test_waypoint_strings_round_trip():
    pts = parse_waypoints("2,0,0;0,0,0,back; 1.5,-0.5,90,fwd")
    assert pts == [(2.0, 0.0, 0.0, 0), (0.0, 0.0, 0.0, -1), (1.5, -0.5, math.radians(90), 1)]
    for a, b in zip(parse_waypoints(format_waypoints(pts)), pts, strict=True):
        assert a == pytest.approx(b)


@pytest.mark.parametrize("text,fragment", [
    ("2,0", "must be x,y,deg"), ("2,a,0", "not a number"), ("2,0,0,sideways", "fwd or back"),
    ("2,0,inf", "finite"),
])
def test_bad_waypoint_strings_are_named(text, fragment):
    with pytest.raises(ValueError, match=fragment):
        parse_waypoints(text)


def test_wrap_angle_range():
    for a in (-7.0, -math.pi, 0.0, math.pi, 3 * math.pi, 10.0):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)


def test_wrap_angle_outside_keeps_an_angle_in_range_bit_for_bit_and_wraps_the_rest():
    from mamr_cosim.model.geometry import wrap_angle_outside

    a = 0.1
    assert wrap_angle(a) != a                  # the controller's wrap rounds: 0.1 + pi - pi
    for a in (0.1, -3.0, math.pi, 1e-300):
        assert wrap_angle_outside(a) == a       # the sensor's passes it through unchanged
    assert wrap_angle_outside(-math.pi) == -math.pi    # atan2(sin(-pi), -1) rounds back to -pi
    for a in (-7.0, 3 * math.pi, 10.0):
        w = wrap_angle_outside(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)


@pytest.mark.parametrize("heading_deg,brake", [(30.0, "right"), (-60.0, "left")])
def test_reaching_pivots_toward_the_target_and_converges(heading_deg, brake):
    # the paper's F_d = Kp e + Kd de is unstable on Brake 2 (c < 0): the sign follows the pivot side
    plant = Plant(PlantParams(), 0.0, 1.0, math.radians(heading_deg))
    ctrl = SmcController(ControllerParams(), [(2.0, 0.0, 0.0, 0)])
    seen = set()
    for k in range(400):
        F, left, right = ctrl.update(k * 0.01, plant.x, plant.y, plant.theta, 0.01)
        if ctrl.phase != Phase.REACH_S1:
            break
        seen.add("both" if left and right else "left" if left else "right")
        plant.step(F, left, right, 0.01)
    # the pivot brake, and both brakes where the heading enters heading_tol (they stop the turn)
    assert brake in seen and seen <= {brake, "both"}
    assert ctrl.phase == Phase.SLIDE_S1
    bearing = math.atan2(0.0 - plant.y, 2.0 - plant.x)
    assert abs(wrap_angle(bearing - plant.theta)) < ControllerParams().heading_tol + 1e-9


def test_pivot_start_point_puts_the_com_on_the_final_line():
    # pivot in place about the left wheel from the S1 stop point: the CoM must land on y = 0
    p = ControllerParams()
    psi = math.atan2(-1.0, 2.0)                      # S1 heading of the first experiment
    delta = wrap_angle(psi - 0.0)
    y_p = -p.b * math.copysign(1.0, delta)
    s = -p.alpha + y_p * math.tan(0.5 * delta)
    x0, y0 = 2.0 + s * math.cos(psi), s * math.sin(psi)
    plant = Plant(PlantParams(), x0, y0, psi)
    while plant.theta < 0.0:                       # drive forward on the pivot wheel until theta = 0
        plant.step(3.0, y_p > 0, y_p < 0, 0.001)
        assert plant.stuck_left
    assert plant.theta < 0.005
    assert abs(plant.y) < 1e-3                     # the CoM is on the final line y = 0


def test_an_intermediate_waypoint_is_reached_by_the_final_pivot_without_a_creep():
    # before: exp5's final pivot landed the CoM 12.7 cm past B (on the final line, by design
    # for a final target) and a creep back at v_coast turned 4 mm of landing scatter into
    # 0.04 s of the second leg's start: 20 mm at 0.5 m/s for +-0.1 % of a gain
    p = ControllerParams()
    plant = Plant(PlantParams(), 0.0, 1.0, math.radians(30.0))
    ctrl = SmcController(p, [(2.0, 0.0, 0.0, 1), (0.0, 0.0, 0.0, -1)])
    pivot = None
    for k in range(2000):
        F, left, right = ctrl.update(k * 0.01, plant.x, plant.y, plant.theta, 0.01)
        if ctrl.phase == Phase.REACH_S2:
            pivot = (k * 0.01, plant.x, plant.y)      # the last step of the final pivot
        if ctrl.phase == Phase.PARKED:
            break
        plant.step(F, left, right, 0.01)
    assert ctrl.phase == Phase.PARKED and ctrl.waypoint == 0 and not ctrl.parked
    t, x, y = pivot
    assert math.hypot(x - 2.0, y) < 0.5 * p.position_tol    # the pivot ended on B
    assert math.hypot(plant.x - x, plant.y - y) < 1e-3        # and the robot stayed there
    assert k * 0.01 - t < 0.2


def test_controller_parameters_are_validated():
    with pytest.raises(ParameterError, match="parameter Kp must be positive"):
        ControllerParams(Kp=-1.0)
    with pytest.raises(ValueError, match="at least one waypoint"):
        SmcController(ControllerParams(), [])


def _park_in_process(start, target=(2.0, 0.0, 0.0), T=40.0):
    plant = Plant(PlantParams(), start[0], start[1], math.radians(start[2]))
    ctrl = SmcController(ControllerParams(), [(target[0], target[1], math.radians(target[2]), 0)])
    for k in range(int(T / 0.01)):
        F, left, right = ctrl.update(k * 0.01, plant.x, plant.y, plant.theta, 0.01)
        if ctrl.parked:
            break
        plant.step(F, left, right, 0.01)
    err = math.hypot(plant.x - target[0], plant.y - target[1])
    return ctrl.parked, err, math.degrees(wrap_angle(plant.theta - math.radians(target[2])))


@pytest.mark.parametrize("start", [
    (2.0, -0.5, 0.0),      # just beside the target
    (2.0, 0.0, 135.0),     # on the target, wrong heading
    (1.0, 0.0, 180.0),     # on the final line, facing away
    (0.0, 0.0, 60.0),      # on the final line, turned
    (3.0, 0.0, 180.0),     # past the target, facing away
    (1.5, 0.0, -135.0),
    (2.3, 0.2, 90.0),
])
def test_awkward_starts_near_the_target_park(start):
    parked, err, heading = _park_in_process(start)
    assert parked and err <= 0.02 and abs(heading) <= 2.0, (start, err, heading)


def test_line_offsets_are_along_and_left_of_the_line():
    from mamr_cosim.model.geometry import body_point, line_offsets

    # the line through (1, 2) heading +90 deg: a point 0.3 m ahead of it and 0.2 m to its right
    along, lateral = line_offsets(1.2, 2.3, 1.0, 2.0, math.pi / 2)
    assert along == pytest.approx(0.3, abs=1e-12) and lateral == pytest.approx(-0.2, abs=1e-12)
    # the inverse of body_point for the line's own pose
    x, y = body_point(1.0, 2.0, 0.7, -0.4, 0.15)
    assert line_offsets(x, y, 1.0, 2.0, 0.7) == (pytest.approx(-0.4), pytest.approx(0.15))
