"""Obstacle bodies over NatNet: the emulator streams them, the pose source tracks them, the rig yields.

The emulator (:class:`NatNetServer`, ``virtual-robot --natnet``) streams each obstacle as a
named rigid body; ``natnet://...&obstacles=NAME:SHAPE,...`` makes the pose source follow
those bodies (by name, through the model definitions) with a velocity from successive
frames; the run's movers unit gives them to the controller's yield rule and its clearance
watch.  The rig loop at the end is a real-time run on real sockets (generous bounds: this
shared 2-core machine stalls processes for 80-110 ms at times; see test_natnet_rig).
"""

import json
import math
import time

import pytest
from test_hil import virtual_robot
from test_natnet_rig import SETS, free_udp_port, run_cli

from mamr_cosim.errors import ConfigError
from mamr_cosim.hil.natnet_pose import NatNetPose
from mamr_cosim.hil.natnet_server import NatNetServer
from mamr_cosim.hil.natnet_url import parse_url
from mamr_cosim.model.obstacles import Box, Circle, parse_obstacle


def test_the_obstacles_option_names_bodies_and_shapes_and_refuses_bad_ones_in_one_line():
    cfg = parse_url("natnet://127.0.0.1:1510?body=MAMR&obstacles=Cart:circle:0.25,Box:box:0.4,0.3")
    assert [(s.name, s.kind, s.size) for s in cfg.obstacles] == [("Cart", "circle", (0.25,)),
                                                                  ("Box", "box", (0.4, 0.3))]
    for bad, what in [("Cart:tri:1", "unknown shape 'tri:1'"), ("Box:box:0.4", "must be box:W,H"),
                      ("C:circle:-1", "positive sizes"), ("C:circle:x", "not a number"),
                      ("C:circle:0.2,C:circle:0.3", "named twice"), ("", "names no body"),
                      ("MAMR:circle:0.2", "named as an obstacle")]:
        with pytest.raises(ConfigError) as e:
            parse_url(f"natnet://127.0.0.1?body=MAMR&obstacles={bad}")
        assert what in str(e.value) and "\n" not in str(e.value)


def test_an_unknown_shape_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    r = run_cli(["run", "exp1", "--plant", str(tmp_path / "no-such-tty"), "--pose",
                 "natnet://127.0.0.1:1?body=MAMR&obstacles=Cart:triangle:0.3"], timeout=60)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "unknown shape 'triangle:0.3'" in err[0], r.stderr


def test_the_emulator_streams_obstacle_bodies_and_the_pose_source_tracks_them_with_a_velocity():
    cart = parse_obstacle("circle:1.0,-0.5,0.25@0,0.3", name="Cart")
    box = Box(2.0, 1.0, 0.4, 0.3, 30.0, name="Box")
    with NatNetServer(host="127.0.0.1", port=0, obstacles=[cart, box]) as srv:
        srv.publish(0.0, 0.5, -0.25, 0.0)
        url = f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR&obstacles=Cart:circle:0.25,Box:box:0.4,0.3"
        src = NatNetPose(url).start()
        try:
            names = [(d.name, d.id) for d in src.client.models.rigid_bodies]
            assert names == [("MAMR", 1), ("Cart", 2), ("Box", 3)]
            time.sleep(0.5)
            source = src.obstacle_source()
            (cx, cy, _, cvx, cvy), (bx, by, bth, bvx, bvy) = source.sample(0.0)
            assert cx == pytest.approx(1.0, abs=1e-6) and -0.5 < cy < -0.5 + 0.3 * 1.0
            assert (cvx, cvy) == pytest.approx((0.0, 0.3), abs=0.02)     # over 0.1 s of 120 Hz frames
            assert (bx, by, math.degrees(bth)) == pytest.approx((2.0, 1.0, 30.0), abs=1e-5)
            assert (bvx, bvy) == (0.0, 0.0)
            assert src.stats()["obstacle_frames"]["Cart"] > 30
        finally:
            src.stop()


def test_an_obstacle_body_motive_does_not_stream_is_one_line_naming_the_streamed_ones():
    with NatNetServer(host="127.0.0.1", port=0, obstacles=[Circle(1.0, 0.0, 0.2, name="Cart")]) as srv:
        srv.publish(0.0, 0.0, 0.0, 0.0)
        url = f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR&obstacles=Trolley:circle:0.3"
        with pytest.raises(ConfigError) as e:
            NatNetPose(url).start()
    assert "no rigid body 'Trolley'" in str(e.value) and "'Cart' (ID 2)" in str(e.value)


@pytest.mark.slow
def test_the_rig_yields_to_a_mover_from_the_motive_emulator_and_parks(tmp_path, fmus):
    port = free_udp_port()
    # a cart r 0.2 m crossing the straight path from 0,0 to 3,0 at 0.3 m/s (in simulation: three halts)
    with virtual_robot(tmp_path, "--natnet", f"127.0.0.1:{port}", "--mocap-latency", "0.005",
                       "--obstacle", "circle:1.5,-1.2,0.2@0,0.3") as vr:
        r = run_cli(["run", "--start", "0,0,0", "--target", "3,0,0", "--plant", vr["port"], "--pose",
                     f"natnet://127.0.0.1:{port}?body=MAMR&timeout=0.4&obstacles=o1:circle:0.2",
                     "--controller", str(fmus["controller"]), "--out", str(tmp_path / "run"), "--json",
                     *SETS])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.splitlines()[-1])
    assert s["parked"] and s["position_error"] < 0.05 and abs(s["heading_error_deg"]) < 5.0
    assert "RECOVER" in s["phases"]                      # the robot stopped for the cart
    assert s["collision"] is False and s["min_clearance"] > 0.0
    assert s["link"]["pose_source"]["obstacle_frames"]["o1"] > 100


def test_the_emulator_streams_a_path_obstacle_on_its_path_and_refuses_obstacles_without_natnet(tmp_path):
    path = Circle(0.0, 0.0, 0.2, path=((0.0, 1.0, 2.0, 0.5), (1.0, 2.0, 2.0, 0.5)), name="Cart")
    with NatNetServer(host="127.0.0.1", port=0, obstacles=[path]) as srv:
        srv.publish(0.0, 0.0, 0.0, 0.0)
        src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR&obstacles=Cart:circle:0.2").start()
        try:
            time.sleep(1.3)                                  # past the path's last row: held there
            x, y, th, vx, vy = src.obstacle_source().sample(0.0)[0]
            assert (x, y, th) == pytest.approx((2.0, 2.0, 0.5), abs=1e-6) and (vx, vy) == (0.0, 0.0)
        finally:
            src.stop()
    csv_path = tmp_path / "p.csv"
    csv_path.write_text("t,x,y,theta\n0,1,1,0\n")
    for args in (["--obstacle", "circle:1,1,0.2"], ["--obstacle-path", f"Cart={csv_path}"]):
        r = run_cli(["virtual-robot", *args], timeout=60)
        assert r.returncode == 2
        err = r.stderr.strip().splitlines()
        assert len(err) == 1 and "give --natnet" in err[0], r.stderr
