"""Movers on a CSV path (``--obstacle-path NAME[:SHAPE]=FILE.csv``), tracked as the rig tracks them.

The path (columns t, x, y, theta; linear, held after the last row) moves the obstacle in
simulation, in the clearance watch and in trajectory.csv (``obstacle.NAME.*``); the
controller is given its shape only (the ``movers`` parameter) and, at every step, its pose and
a velocity estimate from successive samples (inputs ``mover<k>_*``, from the ``movers`` unit).
"""

import csv
import json
import math
import subprocess
import sys

import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.model.movers import parse_movers
from mamr_cosim.model.obstacles import Circle, ObstacleError
from mamr_cosim.model.settings import controller_from_settings
from mamr_cosim.parking.manoeuvre import Manoeuvre
from mamr_cosim.parking.movers import MoversUnit, PathSource
from mamr_cosim.parking.obstacle_path import parse_obstacle_path, read_path
from mamr_cosim.parking.run import execute
from mamr_cosim.parking.system import SystemDescription

CLI = [sys.executable, "-m", "mamr_cosim.cli"]
MODEL = ("--plant", "model", "--controller", "model")
# r 0.2 m at 0.3 m/s across the straight path from 0,0 to 3,0 at x = 1.5 (there at 4 s), then held
CROSSING = "t,x,y,theta\n0,1.5,-1.2,0\n8,1.5,1.2,0\n"


def _cli(tmp_path, *args):
    return subprocess.run([*CLI, "run", "--start", "0,0,0", "--target", "3,0,0", *MODEL, "--json",
                           "--out", str(tmp_path / "run"), *args], capture_output=True, text=True,
                          timeout=300)


def _write(tmp_path, text, name="path.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_path_file_is_read_with_or_without_a_header_and_bad_ones_are_one_line(tmp_path):
    assert read_path(_write(tmp_path, CROSSING)) == [(0.0, 1.5, -1.2, 0.0), (8.0, 1.5, 1.2, 0.0)]
    assert read_path(_write(tmp_path, "0,1,2,0.5\n1,2,2,0.5\n")) == [(0, 1, 2, 0.5), (1, 2, 2, 0.5)]
    # a header in another order, an extra column
    assert read_path(_write(tmp_path, "x,y,t,theta,note\n1,2,0,0.1,a\n")) == [(0.0, 1.0, 2.0, 0.1)]
    for text, what in [("t,x,y\n0,1,2\n", "no column theta"), ("t,x,y,theta\n0,1,2,a\n", "line 2"),
                       ("", "no rows"), ("t,x,y,theta\n", "no rows")]:
        with pytest.raises(ConfigError) as e:
            read_path(_write(tmp_path, text))
        assert what in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="cannot read it"):
        read_path(tmp_path / "missing.csv")


def test_the_option_names_the_mover_and_its_shape(tmp_path):
    p = _write(tmp_path, CROSSING)
    cart = parse_obstacle_path(f"Cart={p}")
    assert isinstance(cart, Circle) and cart.r == 0.2 and cart.name == "Cart" and cart.moving
    assert cart.pose(4.0) == pytest.approx((1.5, 0.0, 0.0)) and cart.pose(20.0) == (1.5, 1.2, 0.0)
    box = parse_obstacle_path(f"Trolley:box:0.6,0.4={p}")
    assert (box.w, box.h, box.name) == (0.6, 0.4, "Trolley")
    for bad, what in [(f"{p}", "must be NAME"), (f"Cart:tri:1={p}", "unknown shape"),
                      (f"=={p}", "must be NAME")]:
        with pytest.raises(ObstacleError, match=what):
            parse_obstacle_path(bad)
    twice = _write(tmp_path, "t,x,y,theta\n0,0,0,0\n0,1,0,0\n", "b.csv")
    with pytest.raises(ObstacleError, match="times must increase"):
        parse_obstacle_path(f"Cart={twice}")


def test_the_movers_unit_gives_the_pose_and_a_velocity_from_successive_samples():
    cart = Circle(0.0, 0.0, 0.2, path=((0.0, 0.0, 0.0, 0.0), (2.0, 1.0, 0.5, 1.0)), name="Cart")
    unit = MoversUnit(parse_movers("Cart:circle:0.2"), PathSource([cart]))
    outputs = list(unit.variables())
    assert outputs == ["Cart.x", "Cart.y", "Cart.theta", "Cart.vx", "Cart.vy"]
    unit.start(0.0, {})
    unit.bind([], outputs)
    assert unit.get_outputs() == [0.0, 0.0, 0.0, 0.0, 0.0]          # no velocity before a second sample
    unit.do_step(1.0, 0.01)
    assert unit.get_outputs() == pytest.approx([0.5, 0.25, 0.5, 0.5, 0.25])
    unit.do_step(3.0, 0.01)                                          # held after the last row
    assert unit.get_outputs() == pytest.approx([1.0, 0.5, 1.0, 0.25, 0.125])
    unit.do_step(4.0, 0.01)
    assert unit.get_outputs() == pytest.approx([1.0, 0.5, 1.0, 0.0, 0.0])


def test_the_controller_predicts_a_tracked_mover_from_its_inputs_only():
    c = controller_from_settings({}, "3,0,0", movers="Cart:circle:0.2;Box:box:0.4,0.3")
    c.update(2.0, 0.0, 0.0, 0.0, 0.01, [(1.5, -0.6, 0.0, 0.0, 0.3), (2.0, 1.0, math.radians(30), -0.1, 0.0)])
    cart, box = c.movers
    assert (cart.name, cart.r) == ("Cart", 0.2) and (box.name, box.w, box.h) == ("Box", 0.4, 0.3)
    assert cart.pose(2.0) == pytest.approx((1.5, -0.6, 0.0), abs=1e-12)
    assert cart.pose(3.0) == pytest.approx((1.5, -0.3, 0.0), abs=1e-12)        # at its velocity from now
    assert box.pose(2.5) == pytest.approx((1.95, 1.0, math.radians(30)), abs=1e-12)
    c.update(2.01, 0.0, 0.0, 0.0, 0.01, [(1.5, -0.597, 0.0, 0.0, 0.3), (2.0, 1.0, 0.0, 0.0, 0.0)])
    assert c.movers[0].pose(2.01) == pytest.approx((1.5, -0.597, 0.0), abs=1e-12)
    assert not c.movers[1].moving


def test_the_robot_yields_to_a_mover_on_a_path_and_parks(tmp_path):
    p = _write(tmp_path, CROSSING)
    out = _cli(tmp_path, "--obstacle-path", f"Cart={p}")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["position_error"] < 0.02 and abs(s["heading_error_deg"]) < 2.0
    assert s["collision"] is False and s["min_clearance"] > 0.05
    assert "RECOVER" in s["phases"] and 9.0 < s["time_to_park"] < 12.0    # 7.95 s without the mover
    system = json.loads((tmp_path / "run" / "custom" / "system.json").read_text())
    # the controller is told the shape, not the path; the pose comes over the movers unit's wires
    assert system["system"]["parameters"]["controller"] == {"movers": "Cart:circle:0.2"}
    assert "movers.Cart.vy -> controller.mover1_vy" in system["system"]["connections"]
    assert system["run"]["obstacle_paths"] == [{"name": "Cart", "shape": "circle:0.2",
                                                "path": [[0.0, 1.5, -1.2, 0.0], [8.0, 1.5, 1.2, 0.0]]}]
    assert "obstacles" not in system["run"]
    with open(tmp_path / "run" / "custom" / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    r = rows[400]                                             # t = 4.00 s
    assert float(r["time"]) == pytest.approx(4.0)
    assert float(r["obstacle.Cart.y"]) == pytest.approx(0.0, abs=1e-12)    # the true path at the row's time
    assert float(r["movers.Cart.y"]) == pytest.approx(-0.003, abs=1e-12)   # what the controller saw at 3.99 s
    assert float(r["movers.Cart.vy"]) == pytest.approx(0.3, abs=1e-9)


def test_a_mover_whose_path_ends_in_the_way_blocks_the_robot(tmp_path):
    p = _write(tmp_path, "t,x,y,theta\n0,1.5,-1.2,0\n4,1.5,0,0\n")       # stops on the path at 4 s
    out = _cli(tmp_path, "--obstacle-path", f"Cart:circle:0.2={p}")
    assert out.returncode == 1, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == "blocked: a moving obstacle stayed in the way"
    assert s["collision"] is False and s["min_clearance"] > 0.0


def test_a_bad_path_option_is_one_line_and_exit_2(tmp_path):
    for arg, what in [("Cart", "must be NAME"), (f"Cart={tmp_path / 'none.csv'}", "cannot read it"),
                      (f"o1={_write(tmp_path, CROSSING)}", "given twice")]:
        out = _cli(tmp_path, "--obstacle", "circle:1.5,3,0.2", "--obstacle-path", arg)
        assert out.returncode == 2
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and what in lines[0], out.stderr


def test_the_fmus_see_a_path_mover_as_the_in_process_units(tmp_path, fmus):
    cart = parse_obstacle_path(f"Cart={_write(tmp_path, CROSSING)}")
    run = Manoeuvre("custom", (0.0, 0.0, 0.0), ((3.0, 0.0, 0.0, 0),), (cart,))
    summaries = []
    for system in (SystemDescription(plant=fmus["plant"], controller=fmus["controller"]),
                   SystemDescription(plant="model", controller="model")):
        s = execute(run, system)[0].as_summary()
        summaries.append({k: s[k] for k in ("final_pose", "position_error", "heading_error_deg",
                                            "time_to_park", "phases", "brake_switches", "stopped_by",
                                            "min_clearance", "collision")})
    assert summaries[0] == summaries[1]
    assert summaries[0]["stopped_by"] == "condition" and "RECOVER" in summaries[0]["phases"]
