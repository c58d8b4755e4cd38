"""The obstacle course (issue 21): [[course]] tables draw reproducible starts, targets and obstacles
with a route by construction; a small course through the sweep parks every draw, no collision."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from mamr_cosim.course import CourseSet, draw, footprint_radius, obstacle_distance, route_exists
from mamr_cosim.course_report import course_draws, outcome_of, summarise
from mamr_cosim.errors import ConfigError
from mamr_cosim.model.obstacles import Box, Circle, min_clearance, parse_obstacle
from mamr_cosim.sweep import parse_sweep

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "obstacles.toml"
CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def _small(fixed, movers):
    text = EXAMPLE.read_text().replace("samples = 500", f"samples = {fixed}")
    return text.replace("samples = 100", f"samples = {movers}")


# ------------------------------------------------------------------ generation
def test_the_example_is_500_fixed_and_100_mover_draws_each_paired():
    s = parse_sweep(EXAMPLE.read_text(), str(EXAMPLE))
    assert [(c.name, c.samples, c.paired) for c in s.course] == [("fixed", 500, True), ("movers", 100, True)]
    assert len(s) == 1200 and s.course[1].movers == (1, 2) and s.course[0].others == (0, 3)
    assert {"course", "pair", "obstacles", "refused", "collision_while_at_rest"} <= set(s.columns)


def test_the_course_is_reproducible_by_seed_and_each_draw_independent_of_the_set_sizes():
    a = parse_sweep(_small(6, 3)).manoeuvres()
    assert a == parse_sweep(_small(6, 3)).manoeuvres()
    other = parse_sweep(_small(6, 3).replace("seed = 2121", "seed = 2122")).manoeuvres()
    assert [m["obstacles"] for m in other] != [m["obstacles"] for m in a]
    # the first draws of a larger course are these draws: draw k of a set has its own generator
    b = parse_sweep(_small(9, 4)).manoeuvres()
    key = ("course", "obstacles", "start_x", "start_y", "start_deg", "target_x", "target_y", "target_deg")
    same = [tuple(m[k] for k in key) for m in b if m["course"] == "fixed"][:12]
    assert same == [tuple(m[k] for k in key) for m in a if m["course"] == "fixed"]
    assert [m["obstacles"] for m in b if m["course"] == "movers"][:6] == \
        [m["obstacles"] for m in a if m["course"] == "movers"]


def test_each_draw_is_followed_by_its_pair_without_obstacles():
    ms = parse_sweep(_small(3, 2)).manoeuvres()
    assert [m["id"] for m in ms] == list(range(10))
    assert [m["pair"] for m in ms] == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    for drawn, free in zip(ms[::2], ms[1::2], strict=True):
        assert drawn["obstacles"] and free["obstacles"] == ""
        assert {k: v for k, v in free.items() if k not in ("id", "obstacles")} == \
            {k: v for k, v in drawn.items() if k not in ("id", "obstacles")}


@pytest.mark.parametrize("index, spec", [(0, CourseSet(samples=60)),
                                         (1, CourseSet(samples=30, on_path=0, others=(0, 0), movers=(1, 2)))])
def test_every_draw_has_a_route_and_clear_start_and_target(index, spec):
    need = footprint_radius() + 0.05
    for k in range(spec.samples):
        d = draw(spec, 2121, index, k)
        assert math.hypot(d.target[0] - d.start[0], d.target[1] - d.start[1]) >= 1.5
        assert route_exists(d.start, d.target, d.fixed)
        for pose in (d.start, d.target):
            assert all(obstacle_distance(pose[0], pose[1], o) >= need for o in d.fixed)
            # a mover never comes within the clearance of the footprint standing there (120 s, 0.5 s apart)
            pose_rad = (pose[0], pose[1], math.radians(pose[2]))
            assert all(min_clearance(pose_rad, d.movers, t=0.5 * i) > 0.05 for i in range(241))
        assert [parse_obstacle(s) for s in d.specs.split(";") if s] == list(d.obstacles)
        assert (1 <= len(d.fixed) <= 4) if index == 0 else (not d.fixed and 1 <= len(d.movers) <= 2)


def test_the_route_check_tells_an_open_pocket_from_a_closed_one_and_a_door_from_a_slot():
    walls = [Box(3, 0.6, 1.2, 0.1, 0), Box(3, -0.6, 1.2, 0.1, 0), Box(2.4, 0, 0.1, 1.3, 0)]
    assert route_exists((0, 0, 0), (3, 0, 0), walls)                            # open to +x
    assert not route_exists((0, 0, 0), (3, 0, 0), walls + [Box(3.6, 0, 0.1, 1.3, 0)])
    assert route_exists((0, 0, 0), (3, 0, 0), [Circle(1.5, 0, 0.3)])
    assert not route_exists((0, 0, 0), (3, 0, 0), [Circle(3, 0, 0.3)])        # the target is in it

    def room(door):     # a closed 2 m x 2 m room round the target, a door of this width in its left wall
        half = (2.0 - door) / 4
        return [Box(3, 1, 2.1, 0.1, 0), Box(3, -1, 2.1, 0.1, 0), Box(4, 0, 0.1, 2.1, 0),
                Box(2, 1 - half, 0.1, 2 * half, 0), Box(2, -1 + half, 0.1, 2 * half, 0)]
    need = 2 * (footprint_radius() + 0.05)      # 0.577 m: the disc's diameter
    # conservative: a cell centre must keep the clearance plus half a cell diagonal, so a door up to
    # 2 (0.035 + 0.05) = 0.17 m wider than the disc may be judged closed, depending on the grid's offset
    assert route_exists((0, 0, 0), (3, 0, 0), room(need + 0.18))
    assert not route_exists((0, 0, 0), (3, 0, 0), room(need - 0.02))


@pytest.mark.parametrize("extra, words", [
    ("[start]\nx = 1.0\n", "remove the [start] table"),
    ("[[obstacle]]\nspec = \"circle:1,1,0.2\"\n", "remove the [obstacle] table"),
    ("[[course]]\nname = \"fixed\"\n", "different names"),
    ("[[course]]\nname = \"x\"\nradius = 2\n", "has no key radius"),
    ("[[course]]\nname = \"x\"\nothers = [3, 1]\n", "0 <= low <= high"),
    ("[[course]]\nname = \"x\"\nfloor = [0, 0, 0, 3]\n", "min < max"),
])
def test_course_file_errors_name_the_problem(extra, words):
    with pytest.raises(ConfigError, match="course|start|obstacle") as info:
        parse_sweep(_small(2, 1) + extra)
    assert words in str(info.value)
    with pytest.raises(ConfigError, match="sweep.samples"):
        parse_sweep(_small(2, 1).replace("seed = 2121", "seed = 2121\nsamples = 3"))
    with pytest.raises(ConfigError, match="need sweep.seed"):
        parse_sweep(_small(2, 1).replace("seed = 2121", ""))


# ------------------------------------------------------------------ the report
def test_outcomes_name_refusals_collisions_and_stops_at_rest():
    base = {"refused": "", "error": "", "collision": False, "collision_while_at_rest": False, "parked": True,
            "position_error": 0.004, "heading_error_deg": 0.2, "stopped_by": "condition"}
    assert outcome_of(base) == "parked"
    assert outcome_of({**base, "position_error": 0.03}) == "not parked"
    assert outcome_of({**base, "parked": None, "refused": "no route from (0, 0, 0 deg)"}) == "refused"
    assert outcome_of({**base, "parked": False, "collision": True, "stopped_by": "collision"}) == "collision"
    at_rest = {**base, "parked": False, "collision": True, "collision_while_at_rest": True,
               "stopped_by": "collision_while_at_rest"}
    assert outcome_of(at_rest) == "stopped"
    blocked = {**base, "parked": False, "stopped_by": "blocked: a moving obstacle stayed in the way"}
    assert outcome_of(blocked) == "stopped"
    assert outcome_of({**base, "parked": False, "stopped_by": "time limit"}) == "not parked"


def test_a_small_course_parks_every_draw_without_a_collision(tmp_path):
    path = tmp_path / "course.toml"
    path.write_text(_small(8, 4))
    out = subprocess.run([*CLI, "sweep", str(path), "--out", str(tmp_path / "sw"), "--workers", "1",
                          "--no-plots"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "must show (issue 21):" in out.stdout and "FAILS" not in out.stdout
    with open(tmp_path / "sw" / "results.csv") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["id"]))
    assert len(rows) == 24 and not any(r["error"] for r in rows)
    drawn, free = rows[::2], rows[1::2]
    assert all(r["parked"] == "True" and float(r["position_error"]) < 0.02 for r in rows)
    assert all(r["collision"] == "False" and r["collision_while_at_rest"] == "False" for r in drawn)
    assert all(float(r["min_clearance"]) > 0.04 for r in drawn)
    assert [int(r["via_points"]) for r in drawn[:8]] == [1] * 8                 # an obstacle on every path
    assert all(r["via_points"] == "0" and "RECOVER" in r["phases"] for r in drawn[8:])   # yielded
    assert all(r["obstacles"] == "" and r["min_clearance"] == "" for r in free)
    summary = json.loads((tmp_path / "sw" / "course.json").read_text())
    assert summary["ok"] and summary["all"]["draws"] == 12 and summary["all"]["parked"] == 12
    assert summary["sets"]["fixed"]["parked"] == 8 and summary["sets"]["movers"]["parked"] == 4
    assert 1.2 < summary["all"]["time_ratio_median"] < 1.5
    with open(tmp_path / "sw" / "course.csv") as f:
        table = list(csv.DictReader(f))
    assert [int(r["free_id"]) for r in table] == [int(r["id"]) + 1 for r in table]
    for r in table:
        ratio = float(r["time_to_park"]) / float(r["free_time_to_park"])
        assert float(r["time_ratio"]) == pytest.approx(ratio)


def test_the_summary_counts_and_checks():
    def row(pair, course, obstacles, **kw):
        r = {"id": 2 * pair + (0 if obstacles else 1), "pair": pair, "course": course, "obstacles": obstacles,
             "refused": "", "error": "", "collision": False, "collision_while_at_rest": False, "parked": True,
             "position_error": 0.004, "heading_error_deg": 0.1, "stopped_by": "condition",
             "min_clearance": 0.08 if obstacles else None, "via_points": 1, "planning_time": 0.1,
             "planning_cpu_time": 0.02, "time_to_park": 14.0 if obstacles else 10.0}
        r.update(kw)
        return r
    rows = [row(0, "a", "circle:1,0,0.2"), row(0, "a", ""),
            row(1, "a", "circle:1,0,0.2", parked=False, refused="no route from (0, 0, 0 deg) to ...",
                time_to_park=None, planning_time=2.0), row(1, "a", "")]
    s = summarise(course_draws(rows))
    assert s["all"]["parked"] == 1 and s["all"]["refused"] == 1 and s["all"]["reasons"] == {"no route": 1}
    assert s["all"]["time_ratio_median"] == pytest.approx(1.4) and s["all"]["planning_max"] == 2.0
    assert not s["checks"]["parked_share"]["ok"] and s["checks"]["collisions"]["ok"]
    assert not s["checks"]["planning_p99"]["ok"] and s["checks"]["others_refused_or_stopped"]["ok"]
