"""Runs among obstacles (issue 21): ``--obstacle``/``--clearance`` plan via points before the robot
moves, every run watches the true pose's clearance, a collision ends the run, a mover meeting
a robot at rest is said so, the moving obstacles' poses are in trajectory.csv."""

import csv
import json
import subprocess
import sys

import pytest

from mamr_cosim import api
from mamr_cosim.model.obstacles import Circle
from mamr_cosim.parking.clearance import COLLISION, COLLISION_AT_REST
from mamr_cosim.parking.manoeuvre import Manoeuvre
from mamr_cosim.parking.run import execute
from mamr_cosim.parking.system import SystemDescription

CLI = [sys.executable, "-m", "mamr_cosim.cli"]
MODEL = ("--plant", "model", "--controller", "model")
CIRCLE = "circle:1.5,0,0.3"


def _cli(tmp_path, *args):
    return subprocess.run([*CLI, "run", "--start", "0,0,0", "--target", "3,0,0", *MODEL, "--json",
                           "--out", str(tmp_path), *args], capture_output=True, text=True, timeout=300)


def _one_line_error(out):
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    return lines[0]


def test_circle_on_the_straight_path_is_planned_around_and_parks(tmp_path):
    out = _cli(tmp_path, "--obstacle", CIRCLE)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["position_error"] < 0.02 and abs(s["heading_error_deg"]) < 2.0
    assert s["min_clearance"] >= 0.04 and s["collision"] is False
    assert s["stopped_by"] == "condition"
    system = json.loads((tmp_path / "custom" / "system.json").read_text())
    assert len(system["run"]["waypoints"]) == 2          # one via point, then the target
    assert system["run"]["obstacles"] == ["circle:1.5,0,0.29999999999999999"]


def test_without_obstacles_the_run_goes_straight_and_says_no_clearance(tmp_path):
    out = _cli(tmp_path)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["position_error"] < 0.02
    assert s["min_clearance"] is None and s["collision"] is False
    system = json.loads((tmp_path / "custom" / "system.json").read_text())
    assert system["run"]["waypoints"] == [[3.0, 0.0, 0.0, 0]] and "obstacles" not in system["run"]
    assert s["phases"] == ["STOP_S2", "PARKED"]


def test_an_obstacle_off_the_path_needs_no_via_point(tmp_path):
    out = _cli(tmp_path, "--obstacle", "box:1.5,1.0,0.4,0.2,30")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["phases"] == ["STOP_S2", "PARKED"]
    assert 0.5 < s["min_clearance"] < 1.0 and s["collision"] is False


@pytest.mark.parametrize("extra, words", [
    (("--obstacle", "circle:3,0,0.3"), "the target (3, 0, 0 deg) footprint meets obstacle"),
    (("--obstacle", "circle:0,0,0.2"), "the start (0, 0, 0 deg) footprint meets obstacle"),
    (("--obstacle", "circle:1,0,-1"), "circle radius must be positive"),
    (("--obstacle", "triangle:1,0,1"), "must be circle:X,Y,R or box:X,Y,W,H,DEG"),
    (("--obstacle", "box:3,0.6,1.2,0.1,0", "--obstacle", "box:3,-0.6,1.2,0.1,0",
      "--obstacle", "box:2.4,0,0.1,1.3,0", "--obstacle", "box:3.6,0,0.1,1.3,0"), "no route from"),
    (("--obstacle", CIRCLE, "--via", "1,1,0"), "has via points; with obstacles the planner chooses them"),
])
def test_refusals_are_one_line_exit_2_before_anything_moves(tmp_path, extra, words):
    out = _cli(tmp_path, *extra)
    assert out.returncode == 2
    assert words in _one_line_error(out)
    assert not (tmp_path / "custom" / "trajectory.csv").exists()


def test_a_mover_the_controller_is_not_told_of_ends_the_run_as_a_collision(tmp_path):
    # head-on along the straight path at 0.3 m/s, and the controller's obstacles emptied: no yielding
    out = _cli(tmp_path, "--obstacle", "circle:3.5,0,0.2@-0.3,0", "--set", "controller.obstacles=")
    assert out.returncode == 1, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == COLLISION and s["collision"] is True and not s["parked"]
    assert -0.01 < s["min_clearance"] <= 0.0
    assert 3.5 < s["sim_time"] < 4.5
    with open(tmp_path / "custom" / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    assert float(last["time"]) == pytest.approx(s["sim_time"])
    # the mover's pose is recorded at every row: x0 + vx t
    assert float(last["obstacle.o1.x"]) == pytest.approx(3.5 - 0.3 * s["sim_time"], abs=1e-12)
    assert float(last["obstacle.o1.y"]) == 0.0 and float(last["obstacle.o1.theta"]) == 0.0
    assert float(rows[0]["obstacle.o1.x"]) == 3.5


def test_the_robot_yields_to_a_mover_crossing_its_path_waits_and_parks(tmp_path):
    # r 0.2 m at 0.3 m/s across the straight path at x = 1.5, there at 4 s
    out = _cli(tmp_path, "--obstacle", "circle:1.5,-1.2,0.2@0,0.3")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["position_error"] < 0.02 and abs(s["heading_error_deg"]) < 2.0
    assert s["collision"] is False and s["min_clearance"] > 0.05
    assert "RECOVER" in s["phases"]              # halted on both brakes, then the leg planned again
    assert 9.0 < s["time_to_park"] < 12.0        # 7.95 s without the mover


def test_a_mover_running_into_the_yielded_robot_is_not_the_robots_fault(tmp_path):
    out = _cli(tmp_path, "--obstacle", "circle:3.5,0,0.2@-0.3,0")
    assert out.returncode == 1, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == COLLISION_AT_REST and s["collision"] is True
    assert s["phases"] == ["STOP_S2", "RECOVER"]


def test_a_mover_that_stays_in_the_way_blocks_the_robot_with_a_reason(tmp_path):
    out = _cli(tmp_path, "--obstacle", "circle:1.0,0,0.2@-0.001,0")
    assert out.returncode == 1, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == "blocked: a moving obstacle stayed in the way"
    assert s["collision"] is False and s["min_clearance"] > 0.4
    assert 20.0 < s["sim_time"] < 21.0           # the wait limit (20 s) and the halt before it


def test_a_mover_hitting_the_robot_at_rest_at_its_via_point_is_not_the_robots_fault(tmp_path):
    # the robot holds on both brakes at its via point (1.40, 0.60) from 5.77 s to 6.03 s; a
    # circle coming down x = 1.40 at 1 m/s meets it there
    out = _cli(tmp_path, "--obstacle", CIRCLE, "--obstacle", "circle:1.40,6.8,0.2@0,-1")
    assert out.returncode == 1, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == COLLISION_AT_REST and s["collision"] is True
    assert 5.77 < s["sim_time"] < 6.03


def test_the_api_plans_a_manoeuvre_among_obstacles():
    run = api.manoeuvre((0, 0, 0), (3, 0, 0), obstacles=[CIRCLE])
    assert len(run.waypoints) == 2 and run.obstacles == (Circle(1.5, 0.0, 0.3, name="o1"),)
    system = SystemDescription(plant="model", controller="model")
    outcome, _ = execute(run, system)
    s = outcome.as_summary()
    assert s["parked"] and s["position_error"] < 0.02 and s["min_clearance"] >= 0.04
    assert api.manoeuvre((0, 0, 0), (3, 0, 0)) == Manoeuvre.of((0, 0, 0), (3, 0, 0))


SWEEP = """
[sweep]
units = "model"
clearance = 0.05

[start]
x = 0.0
y = 0.0
deg = 0.0

[target]
x = 3.0
y = [0.0, 2.0]
deg = 0.0

[[obstacle]]
spec = "circle:1.5,0,0.3"

[[obstacle]]
spec = "box:3,2,0.5,0.5,0"
"""


def test_a_sweep_with_obstacle_tables_plans_every_manoeuvre_and_reports_its_clearance(tmp_path):
    path = tmp_path / "obs.toml"
    path.write_text(SWEEP)
    out = subprocess.run([*CLI, "sweep", str(path), "--out", str(tmp_path / "sw"), "--workers", "1",
                          "--no-plots"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    with open(tmp_path / "sw" / "results.csv") as f:
        rows = {r["id"]: r for r in csv.DictReader(f)}
    ok, refused = rows["0"], rows["1"]
    assert ok["parked"] == "True" and float(ok["position_error"]) < 0.02
    assert float(ok["min_clearance"]) >= 0.04 and ok["collision"] == "False" and ok["via_points"] == "1"
    assert 0.0 < float(ok["planning_time"]) < 5.0
    assert refused["error"] == ("PlanningError: the target (3, 2, 0 deg) footprint meets obstacle "
                                "box:3,2,0.5,0.5,0")


@pytest.mark.parametrize("table, words", [
    ('[[obstacle]]\nspec = "circle:1,1,-1"\n', "[[obstacle]] 1: obstacle 'circle:1,1,-1': circle radius"),
    ('[[obstacle]]\nshape = "circle"\n', "[[obstacle]] 1 must have exactly one key, spec"),
])
def test_a_bad_obstacle_table_is_refused_when_the_sweep_is_read(table, words):
    from mamr_cosim.errors import ConfigError
    from mamr_cosim.sweep import parse_sweep

    with pytest.raises(ConfigError, match="obstacle") as info:
        parse_sweep("[target]\nx = 3.0\n" + table)
    assert words in str(info.value)
    assert parse_sweep("[target]\nx = 3.0\n").obstacles == ()


def test_the_fmus_yield_and_plan_as_the_in_process_units(fmus):
    # a fixed circle on the path (a via point) and a mover crossing at 0.3 m/s
    run = api.manoeuvre((0, 0, 0), (3, 0, 0), obstacles=[CIRCLE, "circle:2.2,-2.4,0.2@0,0.3"])
    summaries = []
    for system in (SystemDescription(plant=fmus["plant"], controller=fmus["controller"]),
                   SystemDescription(plant="model", controller="model")):
        outcome, _ = execute(run, system)
        s = outcome.as_summary()
        summaries.append({k: s[k] for k in ("final_pose", "time_to_park", "phases", "stopped_by",
                                            "min_clearance", "collision")})
    assert summaries[0] == summaries[1]
    assert summaries[0]["stopped_by"] == "condition" and summaries[0]["collision"] is False
    assert summaries[0]["phases"].count("PARKED") == 2 and "RECOVER" in summaries[0]["phases"]  # via, yield
    assert summaries[0]["min_clearance"] > 0.05
