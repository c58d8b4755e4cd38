"""Obstacles, the footprint and their exact clearance (mamr_cosim.model.obstacles)."""

import math
import random

import pytest
import shapely
from shapely import affinity

from mamr_cosim.model.obstacles import (
    DEFAULT_FOOTPRINT,
    Box,
    Circle,
    Footprint,
    ObstacleError,
    clearance,
    format_obstacle,
    min_clearance,
    parse_obstacle,
    swept_clearance,
    twist_pose,
)
from mamr_cosim.model.params import ParameterError


def _shapely_footprint(pose, fp=DEFAULT_FOOTPRINT):
    x, y, th = pose
    poly = shapely.box(fp.x_min, fp.y_min, fp.x_max, fp.y_max)
    poly = affinity.rotate(poly, th, origin=(0, 0), use_radians=True)
    return affinity.translate(poly, x, y)


def _shapely_obstacle(o):
    if isinstance(o, Circle):
        return shapely.Point(o.x, o.y).buffer(o.r, quad_segs=4096)
    return shapely.Polygon(o.corners())


def _shapely_signed(pose, o):
    """Independent signed distance: shapely's distance apart, the depth by bisection along the
    best of many directions when they overlap (the least translation that separates)."""
    a, b = _shapely_footprint(pose), _shapely_obstacle(o)
    d = a.distance(b)
    if d > 0.0:
        return d
    best = math.inf
    for k in range(180):
        ang = 2 * math.pi * k / 180
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            moved = affinity.translate(a, mid * math.cos(ang), mid * math.sin(ang))
            lo, hi = (mid, hi) if moved.intersects(b) else (lo, mid)
        best = min(best, hi)
    return -best


def test_circle_clearance_matches_shapely_on_random_poses():
    rng = random.Random(1)
    worst = 0.0
    for _ in range(400):
        pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi))
        o = Circle(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.05, 0.6))
        ref = _shapely_footprint(pose).distance(_shapely_obstacle(o))
        got = clearance(pose, o)
        if ref > 0.0:
            worst = max(worst, abs(got - ref))
        else:
            assert got <= 1e-6
    # the reference circle is a 16384-gon: its chords are within 0.6 m (1 - cos(pi / 16384)) of the arc
    assert worst < 1e-6


def test_box_clearance_matches_shapely_on_random_poses():
    rng = random.Random(2)
    worst, n_apart, n_overlap = 0.0, 0, 0
    for _ in range(1500):
        pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi))
        o = Box(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.05, 1.0),
                rng.uniform(0.05, 1.0), rng.uniform(-180, 180))
        ref = _shapely_footprint(pose).distance(_shapely_obstacle(o))
        got = clearance(pose, o)
        if ref > 0.0:
            n_apart += 1
            worst = max(worst, abs(got - ref))
        else:
            n_overlap += 1
            assert got <= 1e-12
    assert n_apart > 500 and n_overlap > 100
    assert worst < 1e-12


def test_overlap_depth_matches_the_least_separating_translation():
    rng = random.Random(3)
    checked = 0
    while checked < 6:
        pose = (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-math.pi, math.pi))
        o = (Circle(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.05, 0.2))
             if checked % 2 else
             Box(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.4),
                 rng.uniform(0.1, 0.4), rng.uniform(-180, 180)))
        got = clearance(pose, o)
        if got >= 0.0:
            continue
        # 180 directions: the depth found is within |d| (1 - cos(1 deg)) < 1e-4 m of the least one
        assert _shapely_signed(pose, o) == pytest.approx(got, abs=1e-4)
        checked += 1


def test_exact_cases():
    # a circle touching the front edge (x = +0.20) of the robot at the origin, heading 0
    assert clearance((0, 0, 0), Circle(0.30, 0.0, 0.10)) == pytest.approx(0.0, abs=1e-15)
    assert clearance((0, 0, 0), Circle(0.35, 0.0, 0.10)) == pytest.approx(0.05)
    # heading 90 deg: the front edge is at y = +0.20, the left edge at x = -0.13
    assert clearance((0, 0, math.pi / 2), Circle(0.0, 0.45, 0.05)) == pytest.approx(0.20)
    assert clearance((0, 0, math.pi / 2), Circle(-0.33, 0.0, 0.1)) == pytest.approx(0.10)
    # a circle off the front-left corner (0.20, 0.13): distance to the corner minus r
    assert clearance((0, 0, 0), Circle(0.5, 0.53, 0.1)) == pytest.approx(0.5 - 0.1)
    # inside: the centre at the CoM, depth = nearest edge (0.13) + r
    assert clearance((0, 0, 0), Circle(0.0, 0.0, 0.02)) == pytest.approx(-0.15)
    # a box whose rear edge touches the robot's front edge, then 0.1 m ahead of it
    assert clearance((0, 0, 0), Box(0.4, 0.0, 0.4, 1.0, 0.0)) == pytest.approx(0.0, abs=1e-15)
    assert clearance((0, 0, 0), Box(0.5, 0.0, 0.4, 1.0, 0.0)) == pytest.approx(0.1)
    # a box rotated 45 deg with its corner pointing at the robot's front edge, 0.05 m away
    half_diag = 0.2 / math.sqrt(2)
    assert clearance((0, 0, 0), Box(0.25 + half_diag, 0.0, 0.2, 0.2, 45.0)) == pytest.approx(0.05)
    # corner to corner: the robot's front-left corner (0.2, 0.13) and the box's rear-right (0.5, 0.53)
    assert clearance((0, 0, 0), Box(0.7, 0.73, 0.4, 0.4, 0.0)) == pytest.approx(0.5)
    # overlap: a box covering the robot's front 5 cm on its whole width is 5 cm deep
    assert clearance((0, 0, 0), Box(0.35, 0.0, 0.4, 2.0, 0.0)) == pytest.approx(-0.05)


def test_a_pose_and_the_obstacles_all_at_once():
    obs = [Circle(1, 0, 0.1), Box(0.0, 1.0, 0.2, 0.2, 0.0)]
    assert min_clearance((0, 0, 0), obs) == pytest.approx(0.7)
    assert min_clearance((0, 0, 0), []) == math.inf


def test_parser_reads_every_form():
    assert parse_obstacle("circle:1.5,0,0.3") == Circle(1.5, 0.0, 0.3)
    assert parse_obstacle("circle:1,2,0.2@0.3,-0.1") == Circle(1.0, 2.0, 0.2, 0.3, -0.1)
    assert parse_obstacle(" box:1,2,0.4,0.3,30 ") == Box(1.0, 2.0, 0.4, 0.3, 30.0)
    assert parse_obstacle("BOX:1,2,0.4,0.3,30@0,0.5").vy == 0.5
    for o in (Circle(1.5, 0.0, 0.3, 0.1, 0.2), Box(1.0, 2.0, 0.4, 0.3, 30.0)):
        assert parse_obstacle(format_obstacle(o)) == o


@pytest.mark.parametrize("spec, words", [
    ("triangle:1,2,3", "must be circle:X,Y,R or box:X,Y,W,H,DEG"),
    ("circle:1,2", "must be circle:X,Y,R"),
    ("circle:1,2,0", "radius must be positive (got 0.0)"),
    ("circle:1,2,-0.3", "radius must be positive (got -0.3)"),
    ("box:1,2,0.4,-1,0", "box size must be positive"),
    ("box:1,2,0,1,0", "box size must be positive"),
    ("box:1,2,a,1,0", "not a number"),
    ("circle:1,2,0.3@1", "optionally @VX,VY"),
    ("circle:1,2,nan", "finite"),
])
def test_parser_errors_are_one_line(spec, words):
    with pytest.raises(ObstacleError) as err:
        parse_obstacle(spec)
    assert words in str(err.value) and "\n" not in str(err.value)
    assert isinstance(err.value, ParameterError) and isinstance(err.value, ValueError)


def test_footprint_must_be_a_rectangle():
    with pytest.raises(ObstacleError, match="x_min < x_max"):
        Footprint(x_min=0.2, x_max=0.1)
    assert DEFAULT_FOOTPRINT.radius == pytest.approx(math.hypot(0.20, 0.13))


def test_moving_obstacles_follow_their_velocity_and_path():
    c = Circle(0, 0, 0.2, 0.3, -0.1)
    assert c.pose(2.0) == pytest.approx((0.6, -0.2, 0.0))
    assert c.moving and not Circle(0, 0, 0.2).moving
    b = Box(0, 0, 0.4, 0.2, 0, path=((0.0, 0.0, 0.0, 0.0), (2.0, 1.0, 2.0, 1.0), (4.0, 1.0, 2.0, 1.0)))
    assert b.pose(-1.0) == (0.0, 0.0, 0.0)
    assert b.pose(1.0) == pytest.approx((0.5, 1.0, 0.5))
    assert b.pose(9.0) == (1.0, 2.0, 1.0)
    flat = [v for c in b.corners(1.0) for v in c]
    assert [v for c in b.at(1.0).corners() for v in c] == pytest.approx(flat)
    with pytest.raises(ObstacleError, match="times must increase"):
        Circle(0, 0, 0.1, path=((0, 0, 0, 0), (0, 1, 1, 0)))


def test_twist_pose_keeps_the_axle_midpoint_on_its_line():
    # a pure pivot-like twist: the axle midpoint M = C + R(theta)(alpha, 0) moves along its heading
    pose = (0.3, -0.2, 0.4)
    x, y, th = twist_pose(pose, 0.2, 1.3, 0.7, alpha=-0.1)
    mx0, my0 = pose[0] - 0.1 * math.cos(0.4), pose[1] - 0.1 * math.sin(0.4)
    mx1, my1 = x - 0.1 * math.cos(th), y - 0.1 * math.sin(th)
    assert th == pytest.approx(0.4 + 1.3 * 0.7)
    # M moves on the arc of a unicycle of speed u: radius u / omega about the centre of turn
    r = 0.2 / 1.3
    cx, cy = mx0 - r * math.sin(0.4), my0 + r * math.cos(0.4)
    assert math.hypot(mx1 - cx, my1 - cy) == pytest.approx(r, abs=1e-12)


@pytest.mark.slow  # the fine reference sweep; test_planning's tight-lower-bound test stays in the default run
def test_swept_clearance_is_within_half_the_spacing_of_the_fine_sweep():
    rng = random.Random(5)
    for _ in range(40):
        pose = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3))
        u, om = rng.uniform(-0.6, 0.6), rng.uniform(-1.5, 1.5)
        obs = [Circle(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.15, rng.uniform(-0.3, 0.3), 0.0),
               Box(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.3, 0.2, rng.uniform(-90, 90))]
        coarse, _ = swept_clearance(pose, u, om, 1.0, obs, spacing=0.05)
        fine = min(min_clearance(twist_pose(pose, u, om, k / 4000), obs, t=k / 4000) for k in range(4001))
        assert fine <= coarse + 1e-12
        assert coarse - fine <= 0.025 + 1e-9


def test_swept_clearance_sees_a_contact_ahead():
    # driving at 0.5 m/s toward a circle whose edge is 0.3 m ahead of the front edge
    c, when = swept_clearance((0, 0, 0), 0.5, 0.0, 1.0, [Circle(0.7, 0.0, 0.2)], spacing=0.005)
    assert c == pytest.approx(-0.2, abs=0.0025 + 1e-12)
    c, when = swept_clearance((0, 0, 0), 0.5, 0.0, 0.5, [Circle(0.7, 0.0, 0.2)], spacing=0.005)
    assert c == pytest.approx(0.05, abs=1e-9) and when == pytest.approx(0.5)
