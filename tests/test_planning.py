"""Planning around fixed obstacles (mamr_cosim.planning): the controller's legs, their swept
footprint, and the via points of the planner, checked against the exact clearance of the model
and against simulated runs."""

import math
import random

import pytest

from mamr_cosim.envelope import Manoeuvre, parks, simulate
from mamr_cosim.model.controller import parse_waypoints
from mamr_cosim.model.geometry import wrap_angle
from mamr_cosim.model.obstacles import Box, Circle, min_clearance, parse_obstacle
from mamr_cosim.planning.legs import Pivot, Slide, arrival_heading, predict_leg, predict_path, sample_poses
from mamr_cosim.planning.planner import PlanningError, plan_route
from mamr_cosim.planning.swept import (
    ObstacleField,
    near_primitives,
    segments_clearance,
    sweep_hulls,
    swept_clearance,
    swept_geometry,
)

D = math.radians
CIRCLE = [parse_obstacle("circle:1.5,0,0.3")]
# the straight path from (0, 0.9, 0) to (2.6, 0, 0) crosses the upper wall of a 1 m corridor
CORRIDOR = [parse_obstacle("box:2,0.55,2.4,0.1,0"), parse_obstacle("box:2,-0.55,2.4,0.1,0")]
# a pocket open toward +x, its back wall between the start and the target
POCKET = [parse_obstacle(s) for s in ("box:3,0.6,1.2,0.1,0", "box:3,-0.6,1.2,0.1,0", "box:2.4,0,0.1,1.3,0")]


def _fine_clearance(prims, obstacles):
    """Independent of the shapely sweep: the model's exact clearance every 0.5 deg / 2 mm."""
    return min(min_clearance(q, obstacles) for q in sample_poses(prims, step_deg=0.5, step_m=0.002))


def _sim(start, plan):
    wps = tuple((x, y, math.degrees(t), int(d)) for x, y, t, d in plan.waypoints)
    return simulate(Manoeuvre(start=(start[0], start[1], math.degrees(start[2])), waypoints=wps,
                              stop_time=60.0), record=True)


# ------------------------------------------------------------------ the controller's legs
def test_exp1_leg_is_the_papers_pivot_slide_pivot_slide():
    prims = predict_path((0, 1, D(30)), [(2, 0, 0, 0)])
    assert [type(p) for p in prims] == [Pivot, Slide, Pivot, Slide]
    first, s1, final, s2 = prims
    # the S1 slide ends 7.2 cm past the target on S1 (docs/controller.md, "Where to start the final pivot")
    psi = s1.theta
    past = (s1.x1 - 2.0) * math.cos(psi) + s1.y1 * math.sin(psi)
    assert past == pytest.approx(0.1 + 0.12 * math.tan(psi / 2), abs=1e-12)
    assert past == pytest.approx(0.072, abs=1e-3)
    # the final pivot is about Brake 1 (left, +b) and lands the CoM on the final line y = 0
    assert final.wheel == pytest.approx(0.12)
    assert final.end[1] == pytest.approx(0.0, abs=1e-12) and final.end[2] == pytest.approx(0.0, abs=1e-12)
    assert s2.end == pytest.approx((2.0, 0.0, 0.0))
    # the first pivot ends on the bearing from where it has moved the CoM to the target
    x, y, th = first.end
    assert th == pytest.approx(math.atan2(0 - y, 2 - x), abs=1e-9)


def test_a_via_with_its_arrival_heading_is_landed_on_without_a_final_pivot():
    pose = (0.0, 0.0, D(70))
    heading = arrival_heading(pose, (2.0, 0.5), 1.0)
    prims = predict_leg(pose, (2.0, 0.5, heading, 1), last=False)
    turns = [abs(p.turn) for p in prims if isinstance(p, Pivot)]
    assert len(turns) == 2 and turns[1] < 1e-9
    assert prims[-1].end == pytest.approx((2.0, 0.5, heading))


def test_the_turn_in_place_is_slides_and_ten_degree_pivots():
    prims = predict_path((0, 0, 0), [(0, 0, D(180), 0)])
    pivots = [p for p in prims if isinstance(p, Pivot)]
    assert len(pivots) == 18 and all(abs(p.turn) <= D(10) + 1e-12 for p in pivots)
    assert isinstance(prims[0], Slide) and prims[0].length == pytest.approx(0.1)
    assert prims[-1].end == pytest.approx((0.0, 0.0, math.pi))


def test_the_replay_says_where_it_parts_from_the_controller():
    def doubts(start, waypoints):
        out = []
        predict_path(start, waypoints, doubts=out)
        return out

    assert doubts((0, 1, D(30)), [(2, 0, 0, 0)]) == []
    # a first leg on its final line at 120 deg: the controller stops with "no progress"
    t = D(120)
    assert "heading_lost" in doubts((0, 0, t), [(math.cos(t), math.sin(t), t, 0)])[0]
    # a pivot of nearly a half turn at the start (a target behind the robot, forward)
    assert "not certain" in doubts((0, 0, 0), [(-2, 0.05, 0, 1)])[0]
    # a final pivot of 160 deg after S1
    assert any("final pivot of 1" in d for d in doubts((0, 0, 0), [(2, 0, D(160), 1)]))
    # a via closer than 2 approach_distance
    assert any("closer than" in d for d in doubts((0, 0, 0), [(0.6, 0.1, 0, 1), (2, 0, 0, 0)]))


@pytest.mark.parametrize("start, waypoints", [
    ((0, 1, 30), [(2, 0, 0, 0)]),
    ((0, 1, 30), [(2, 0, 0, 1), (0, 0, 0, -1)]),
    ((0, 0, 0), [(0.3, 0.1, 0, 0)]),            # the approach point
    ((0, 0, -50), [(2, 1, 75, 0)]),
])
def test_the_simulated_footprint_stays_within_8_mm_of_the_predicted_sweep(start, waypoints):
    s = (start[0], start[1], D(start[2]))
    prims = predict_path(s, [(x, y, D(d), w) for x, y, d, w in waypoints])
    swept = swept_geometry(prims)
    out = simulate(Manoeuvre(start=start, waypoints=tuple(waypoints)), record=True)
    assert out["parked"]
    from shapely import Point

    from mamr_cosim.planning.swept import footprint_polygon
    worst = 0.0
    for _, x, y, th in out["path"][::3]:
        corners = list(footprint_polygon((x, y, th)).exterior.coords)[:4]
        worst = max(worst, max(swept.distance(Point(c)) for c in corners))
    # measured 2.7-7.6 mm (docs/obstacles.md)
    assert worst < 0.008


# ------------------------------------------------------------------ swept footprint
def _random_prims(rng):
    x, y, th = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)
    if rng.random() < 0.5:
        return [Pivot(x, y, th, rng.choice((0.12, -0.12)), -0.1, rng.uniform(-3, 3))]
    return [Slide(x, y, th, x + rng.uniform(-1, 1), y + rng.uniform(-1, 1))]


def test_the_swept_clearance_is_a_tight_lower_bound_of_the_exact_one():
    rng = random.Random(4)
    for _ in range(60):
        prims = _random_prims(rng)
        obs = [Circle(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.05, 0.3)),
               Box(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0.3, 0.2, rng.uniform(-90, 90))]
        field = ObstacleField(obs)
        bound = swept_clearance(prims, field)
        exact = _fine_clearance(prims, obs)
        if exact <= 0.0:
            assert bound <= 1e-9
            continue
        # never above the exact value (the fine samples miss at most 1 mm between them), and
        # below it by the sagitta and the hull's fill of the notch between two pivot steps
        # (measured at most 3.9 mm over 300 draws, docs/obstacles.md)
        assert bound <= exact + 1e-3 + 1e-9
        assert exact - bound <= 0.005


def test_the_cheap_filter_never_drops_a_primitive_that_comes_near():
    rng = random.Random(6)
    dropped = 0
    for _ in range(200):
        prims = _random_prims(rng)
        obs = [Circle(rng.uniform(-2, 2), rng.uniform(-2, 2), 0.2),
               Box(rng.uniform(-2, 2), rng.uniform(-2, 2), 0.4, 0.3, rng.uniform(-90, 90))]
        field = ObstacleField(obs)
        if not near_primitives(prims, field, 0.05):
            dropped += 1
            hulls, sag = sweep_hulls(prims)
            assert field.clearance(hulls, sag) >= 0.05
    assert dropped > 20


def test_segment_distances_match_shapely():
    import numpy as np
    import shapely

    rng = np.random.default_rng(8)
    a, b = rng.uniform(-2, 2, (3000, 2)), rng.uniform(-2, 2, (3000, 2))
    obs = [Circle(0.3, -0.2, 0.4), Box(-0.5, 0.6, 0.8, 0.3, 33.0)]
    got = segments_clearance(a, b, ObstacleField(obs))
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    ref = np.minimum(shapely.distance(lines, shapely.Point(0.3, -0.2)) - 0.4,
                     shapely.distance(lines, shapely.Polygon(obs[1].corners())))
    apart = ref > 0
    assert apart.sum() > 300 and (~apart).sum() > 300
    assert np.abs(got[apart] - ref[apart]).max() < 1e-12
    # meeting a box: 0; crossing a circle: the centre's distance less r (below 0)
    assert (got[~apart] <= 1e-12).all()


# ------------------------------------------------------------------ the planner
def test_no_obstacle_in_the_way_gives_no_via_points():
    for obstacles in ([], [Circle(1.5, 2.0, 0.3)]):
        plan = plan_route((0, 0, 0), (3, 0, 0), obstacles)
        assert plan.via == () and plan.waypoints == ((3.0, 0.0, 0.0, 0),)
        assert plan.primitives == tuple(predict_path((0, 0, 0), [(3, 0, 0, 0)]))
        assert plan.waypoint_string() == "3,0,0"


def test_a_circle_on_the_straight_path_gets_via_points_that_keep_the_clearance():
    straight = predict_path((0, 0, 0), [(3, 0, 0, 0)])
    assert _fine_clearance(straight, CIRCLE) < 0.0
    plan = plan_route((0, 0, 0), (3, 0, 0), CIRCLE)
    assert 1 <= len(plan.via) <= 2
    assert plan.clearance >= 0.05
    assert _fine_clearance(plan.primitives, CIRCLE) >= 0.05
    assert plan.cpu_time < 1.0
    # the via points read back as the controller's waypoints and as --via options
    flat = [v for w in plan.waypoints for v in w]
    assert [v for w in parse_waypoints(plan.waypoint_string()) for v in w] == pytest.approx(flat, abs=1e-12)
    assert len(plan.via_options()) == len(plan.via) and plan.via_options()[0].endswith(("fwd", "back"))


def test_the_circle_plan_parks_in_simulation_with_the_clearance():
    plan = plan_route((0, 0, 0), (3, 0, 0), CIRCLE)
    out = _sim((0, 0, 0), plan)
    assert parks(out)
    true = min(min_clearance(q[1:], CIRCLE) for q in out["path"])
    assert true >= 0.045 and abs(true - plan.clearance) < 0.005


@pytest.mark.parametrize("start, target, obstacles", [
    ((0, 0.9, 0), (2.6, 0, 0), CORRIDOR),
    ((0, 0, 0), (3, 0, 0), POCKET),
    ((0, 0, 0), (3, 0, math.pi), POCKET),
], ids=["corridor", "pocket facing out", "pocket facing in"])
def test_a_corridor_and_a_pocket_that_the_straight_path_crosses(start, target, obstacles):
    assert _fine_clearance(predict_path(start, [target + (0,)]), obstacles) < 0.0
    plan = plan_route(start, target, obstacles)
    assert plan.via and plan.clearance >= 0.05
    assert _fine_clearance(plan.primitives, obstacles) >= 0.05
    x, y, th = plan.primitives[-1].end
    assert (x, y, wrap_angle(th - target[2])) == pytest.approx(target[:2] + (0.0,), abs=1e-9)


@pytest.mark.slow
def test_the_pocket_plan_parks_in_simulation_with_the_clearance():
    target = (3, 0, math.pi)
    plan = plan_route((0, 0, 0), target, POCKET)
    out = _sim((0, 0, 0), plan)
    assert parks(out)
    true = min(min_clearance(q[1:], POCKET) for q in out["path"])
    assert true >= 0.045 and abs(true - plan.clearance) < 0.008


def test_a_start_or_target_in_an_obstacle_is_refused_in_one_line():
    with pytest.raises(PlanningError) as err:
        plan_route((0, 0, 0), (3, 0, 0), [parse_obstacle("circle:3,0,0.3")])
    assert str(err.value) == "the target (3, 0, 0 deg) footprint meets obstacle circle:3,0,0.3"
    with pytest.raises(PlanningError) as err:
        plan_route((0, 0, 0), (3, 0, 0), [parse_obstacle("box:0.3,0,0.2,0.2,45")])
    assert str(err.value) == "the start (0, 0, 0 deg) footprint meets obstacle box:0.3,0,0.2,0.2,45"
    assert isinstance(err.value, ValueError)


def test_no_route_is_refused_in_one_line():
    closed = [parse_obstacle(s) for s in ("box:3,0.6,1.6,0.1,0", "box:3,-0.6,1.6,0.1,0",
                                          "box:2.2,0,0.1,1.3,0", "box:3.8,0,0.1,1.3,0")]
    with pytest.raises(PlanningError) as err:
        plan_route((0, 0, 0), (3, 0, 0), closed)
    assert str(err.value) == ("no route from (0, 0, 0 deg) to (3, 0, 0 deg) with 0.05 m clearance "
                              "around 4 obstacle(s)")


def test_a_start_closer_than_the_clearance_plans_with_what_it_has():
    # the start's footprint is 3 cm from a box behind it
    box = Box(-0.28, 0.0, 0.2, 1.0, 0.0)
    assert min_clearance((0, 0, 0), [box]) == pytest.approx(0.03)
    plan = plan_route((0, 0, 0), (3, 0, 0), [box])
    assert plan.required == pytest.approx(0.029) and plan.via == ()
