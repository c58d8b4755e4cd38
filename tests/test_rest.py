"""The rest test a stop waits for (issue 20: "a stop reason before the robot is at rest").

:func:`mamr_cosim.model.tracker.at_rest` fits a line through the new poses of the last
``REST_WINDOW`` and calls the robot at rest when the fitted speed and yaw rate are below
``REST_SIGMAS`` standard errors of the envelope's top pose noise (1 mm, 0.3 deg).  Here:
under that noise (the model motion-capture sensor, seeded, 120 Hz frames), a robot moving
at twice the thresholds is never declared at rest, a braked robot never while it still
moves at 1 mm/s, a robot at rest always within the window and a step, and in closed loop
no stop reason or PARKED is published while the true robot moves (docs/controller.md,
"A stop only at rest").
"""

import importlib.util
import math
from pathlib import Path

import pytest

from mamr_cosim.model import tracker
from mamr_cosim.model.params import SensorParams
from mamr_cosim.model.sensor import MocapSensor
from mamr_cosim.model.state import Estimates, LawMemory

NOISE_XY = 1e-3
NOISE_THETA = math.radians(0.3)
STEPS = (0.005, 0.01, 0.02, 0.05)
#: the largest standard error of a window's fitted rate per unit of noise, by step [1/s]
#: (docs/controller.md's table: 25 poses at 5 ms ... 5 at 50 ms)
SE_MAX = {0.005: 3.34, 0.01: 3.61, 0.02: 4.77, 0.05: 6.33}


def _run(h, motion, seed, duration, hold_since=0.0):
    """Feed the estimates the sensor's view of ``motion(t) -> (x, y, theta)``; at_rest per step.

    The robot is held (both brakes, no force) from ``hold_since``.
    """
    sensor = MocapSensor(SensorParams(noise_xy=NOISE_XY, noise_theta=NOISE_THETA, seed=seed))
    est, laws = Estimates(), LawMemory()
    out = []
    for k in range(int(round(duration / h)) + 1):
        t = k * h
        x, y, th = sensor.update(t, *motion(t))
        est.dt, est.t = h, t
        tracker.estimate_rates(est, laws, x, y, th, h, 0.04)
        tracker.rest_window(est, t, x, y, th)
        out.append((t, tracker.at_rest(est, hold_since)))
    return out


@pytest.mark.parametrize("h", STEPS)
def test_the_thresholds_are_the_stated_standard_errors(h):
    # the window at each step holds the poses the docs' table says, and its standard error
    # is at most SE_MAX: the thresholds 5.5 sigma are 18-35 mm/s and 0.10-0.18 rad/s
    est = Estimates()
    sensor = MocapSensor(SensorParams(seed=3))
    laws = LawMemory()
    ses = []
    for k in range(int(round(1.0 / h))):
        t = k * h
        x, y, th = sensor.update(t, 1e-6 * k, 0.0, 0.0)
        est.dt = h
        tracker.estimate_rates(est, laws, x, y, th, h, 0.04)
        tracker.rest_window(est, t, x, y, th)
        if t >= 0.5:
            ses.append(tracker.window_fit(est.rest)[2])
    assert max(ses) <= SE_MAX[h]
    assert max(ses) >= 0.97 * SE_MAX[h]


@pytest.mark.parametrize("h", STEPS)
def test_a_robot_moving_at_twice_the_threshold_is_never_at_rest(h):
    # each update is a trial (a false pass 1.9e-8 by the bound): 0 of 47000 at 5 ms ... 4700 at 50 ms
    v = 2.0 * tracker.REST_SIGMAS * NOISE_XY * SE_MAX[h]
    om = 2.0 * tracker.REST_SIGMAS * NOISE_THETA * SE_MAX[h]
    trials = passes = 0
    for seed in range(4):
        for motion in (lambda t: (v * t, 0.0, 0.0), lambda t: (0.0, 0.0, om * t),
                       lambda t: (0.7 * v * t, -0.7 * v * t, 0.0)):
            res = [r for t, r in _run(h, motion, seed, 20.0) if t >= tracker.REST_WINDOW]
            trials += len(res)
            passes += sum(res)
    assert trials == 12 * sum(1 for k in range(int(round(20.0 / h)) + 1) if k * h >= tracker.REST_WINDOW)
    assert passes == 0


@pytest.mark.parametrize("h", STEPS)
def test_a_braked_robot_is_not_at_rest_while_it_moves(h):
    # halting from 0.3 m/s at the envelope's weakest deceleration (mu_k 0.2: 2 mu_k g / 3 =
    # 1.31 m/s^2): at every step while it still moves at >= 1 mm/s the test says "moving";
    # held from the start, at rest within REST_WINDOW + 2 frames of stopping; 200 seeded
    # noise sequences
    a, v0 = 2.0 * 0.2 * 9.81 / 3.0, 0.3
    t_stop = v0 / a

    def motion(t):
        s = min(t, t_stop)
        return v0 * s - 0.5 * a * s * s, 0.0, 0.0

    latest = 0.0
    for seed in range(200 if h >= 0.02 else 60):
        res = _run(h, motion, seed, t_stop + 0.5)
        for t, r in res:
            if v0 - a * t >= 1e-3:
                assert not r, (seed, t)
        first = next(t for t, r in res if r)
        latest = max(latest, first - t_stop)
        assert all(r for t, r in res if t >= first)     # and it stays at rest
    assert latest <= tracker.REST_WINDOW + 2.0 / 120.0 + h


@pytest.mark.parametrize("h", STEPS)
def test_a_robot_at_rest_is_declared_at_rest_within_the_window(h):
    # 300 seeded noise sequences, held from t = 0: at rest once the window's poses all show
    # the hold (REST_WINDOW + REST_DELAY, + one step), and at every update after
    for seed in range(300 if h >= 0.02 else 100):
        res = _run(h, lambda t: (1.0, 2.0, 0.5), seed, 1.0)
        first = next(t for t, r in res if r)
        assert tracker.REST_WINDOW + tracker.REST_DELAY - 1e-9 <= first
        assert first <= tracker.REST_WINDOW + tracker.REST_DELAY + h + 1e-9
        assert all(r for t, r in res if t >= first)


def test_a_held_pose_is_rest_only_under_a_hold():
    est, laws = Estimates(), LawMemory()
    for k in range(8):
        est.dt, est.t = 0.01, 0.01 * k
        tracker.estimate_rates(est, laws, 1.0, 0.0, 0.0, 0.01, 0.04)
        tracker.rest_window(est, est.t, 1.0, 0.0, 0.0)
    assert est.held == pytest.approx(0.07)
    assert len(est.rest) == 1                     # held frames are not new poses
    # 50 ms of the same pose (no noise) is rest, once a pose taken under the hold is among them
    assert tracker.at_rest(est, 0.07 - tracker.REST_LATENCY)
    assert not tracker.at_rest(est, 0.07 - tracker.REST_LATENCY + 0.01)
    assert not tracker.at_rest(est, None)         # no hold: never at rest (a drive pulse may act)


def test_the_poses_before_the_hold_do_not_count():
    # a robot at rest whose hold began at 0.5 s (before, a drive pulse may have kicked it:
    # the pivot's last pulse left 3.5 mm/s in closed loop, poses at rest): not at rest until
    # the window holds only poses REST_DELAY after the hold began, then at once
    h = 0.01
    res = _run(h, lambda t: (1.0, 0.0, 0.0), 5, 1.0, hold_since=0.5)
    ready = 0.5 + tracker.REST_WINDOW + tracker.REST_DELAY - 1e-9
    assert not any(r for t, r in res if t < ready)
    assert all(r for t, r in res if t >= ready)


def _benchmark():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "rest_at_stop.py"
    spec = importlib.util.spec_from_file_location("rest_at_stop", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: manoeuvres of benchmarks/rest_at_stop.py that published a stop while the robot moved
#: before the rest test (3.5-9.4 mm/s, 0.03-0.08 rad/s; PARKED at waypoints, a drive fault)
CLOSED_LOOP = ("zigzag h=20ms #0", "drive off at 3 s h=50ms #0", "rig exp1 h=20ms #0",
               "turn 180 h=20ms #1", "zigzag h=10ms #2")


def test_closed_loop_no_stop_is_published_while_the_robot_moves():
    bench = _benchmark()
    items = dict(bench.hard(20, 3))
    events = []
    for name in CLOSED_LOOP:
        events += bench.run((name, items[name]))[1]
    assert len(events) >= 9
    assert {k for k, *_ in events} == {"parked", "stop_reason 4"}
    for kind, t, u, om in events:
        assert u < bench.U_MOVING and om < bench.OMEGA_MOVING, (kind, t, u, om)
