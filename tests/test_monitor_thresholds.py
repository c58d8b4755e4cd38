"""Every comparison of the monitor's rules at its threshold and one float beyond it.

Each case is a rule, a command window and two motions: one that puts the compared quantity
exactly on the threshold (the rule must not fire, or fire as stated) and one a float past
it. The quantities are exact on the power-of-two parameters of ``P`` (b = 1/8, v_rest =
1/64, v_move = 1/32, ...), so turning a strict comparison into a loose one, or back, fails
a case here. (A mutation run that flips each comparison in monitor_rules.py,
monitor_stall.py and monitor_verdict.py in turn, against these tests and those of
test_monitor_rules.py and test_monitor_stall.py, leaves only the five time comparisons
with their 1e-9 s rounding allowance, which no float time reaches, and the sign of a zero
mean force, which no rule reads: a zero mean is never driving.)
"""

import math

import pytest

from mamr_cosim.model.fault_monitor import MonitorParams
from mamr_cosim.model.monitor_rules import (
    AgainstTheMotion,
    BothBrakesOff,
    BothBrakesOn,
    DrivenOneBrake,
    IdleOneBrake,
    LostDrive,
    Observation,
    UncommandedAcceleration,
    direction_of,
)
from mamr_cosim.model.monitor_windows import CommandWindow
from mamr_cosim.model.params import Fault as F

BASE = dict(b=0.125, v_rest=2.0 ** -6, v_move=2.0 ** -5, pivot_ratio=0.125, a_roll=0.25,
            yaw_gain_min=0.125, a_brake_idle=0.5, a_brake=0.25, a_against=0.0625, a_stuck=0.25,
            F_against=3.0, a_lost=0.5, F_rise=2.0, v_cruise=0.125, a_steady=0.125)
P = MonitorParams(**BASE)
H = 2.0 ** -6
V1 = 2.0 ** -5                      # v_move
TINY = math.ulp(2.0 ** -5)          # one float above v_move, as a wheel speed


def _up(x):
    return math.nextafter(x, math.inf)


def _down(x):
    return math.nextafter(x, -math.inf)


def _window(force, pattern, end=1.0, n=40):
    w = CommandWindow(0.5)
    for k in range(n):
        w.push(end - (n - 1 - k) * H, force, pattern)
    return w


def _obs(p, force, pattern, motion, t=1.0):
    u, om, u0, om0 = motion
    return Observation(p, _window(force, pattern, end=t)).see(t, u, om, t - 0.25, u0, om0)


def test_direction_of_zero_is_forward():
    assert (direction_of(0.0), direction_of(-0.0), direction_of(_down(0.0))) == (1.0, 1.0, -1.0)


# ---------------------------------------------------------------- the observation's quantities
@pytest.mark.parametrize("name,over,motion,attr,value", [
    ("b omega at v_move", {}, (0.0, 0.25, 0.0, 0.0), "moving", False),
    ("b omega past v_move", {}, (0.0, _up(0.25), 0.0, 0.0), "moving", True),
    ("u at v_move", {}, (V1, 0.0, 0.0, 0.0), "moving", False),
    ("u past v_move", {}, (_up(V1), 0.0, 0.0, 0.0), "moving", True),
    ("b omega at straight_ratio u", {"yaw_min": 2.0}, (0.5, 1.0, 0.5, 0.0), "straight", False),
    ("b omega inside straight_ratio u", {"yaw_min": 2.0}, (0.5, _down(1.0), 0.5, 0.0), "straight", True),
    ("omega at yaw_min", {}, (1.0, 0.2, 1.0, 0.0), "straight", False),
    ("omega inside yaw_min", {}, (1.0, _down(0.2), 1.0, 0.0), "straight", True),
    ("omega at spin_max", {}, (0.0, 3.0, 0.0, 0.0), "spinning", False),
    ("omega past spin_max", {}, (0.0, _up(3.0), 0.0, 0.0), "spinning", True),
    ("omega0 past spin_max", {}, (0.0, 0.0, 0.0, -_up(3.0)), "spinning", True),
])
def test_the_observations_motion_flags(name, over, motion, attr, value):
    obs = _obs(MonitorParams(**{**BASE, **over}), 0.0, 0, motion)
    assert getattr(obs, attr) is value, name


@pytest.mark.parametrize("v_rest,corrected", [(2.0 ** -6, False), (2.0 ** -6 - math.ulp(0.046875), True)])
def test_the_gyroscopic_term_applies_only_while_both_wheels_roll_past_the_pivot_threshold(v_rest, corrected):
    # wheels at 0.046875 and 0.25 m/s: the slower one exactly at v_rest + pivot_ratio 0.25 (a pivot)
    obs = _obs(MonitorParams(**{**BASE, "v_rest": v_rest}), 6.0, 0, (0.1484375, 0.8125, 0.0859375, 0.8125))
    assert (obs.v1, obs.v2) == (0.046875, 0.25)
    assert obs.a == (0.25 + BASE.get("alpha", -0.1) * 0.25 * 1.625 ** 2 if corrected else 0.25)


# ---------------------------------------------------------------- each rule
C0 = {"c_roll_max": 0.0}
CASES = [
    # rule, parameter overrides, force, pattern, motion at the threshold, found there, one beyond, found
    ("idle: coasting no slower than the rolling loss", IdleOneBrake, C0, 0.0, 1,
     (0.5, 0.0, 0.53125, 0.0), set(), (0.5, 0.0, _down(0.53125), 0.0), {F.BRAKE_1_OFF}),
    ("driven: rolling straight needs |u| > v_move", DrivenOneBrake, {}, 2.0, 1,
     (V1, 0.0, V1 - 0.125, 0.0), set(), (_up(V1), 0.0, V1 - 0.125, 0.0), {F.BRAKE_1_OFF}),
    ("driven: rolling straight needs the yaw gain below yaw_gain_min", DrivenOneBrake, {}, 2.0, 1,
     (0.5, 0.125, 0.375, 0.0), set(), (0.5, _down(0.125), 0.375, 0.0), {F.BRAKE_1_OFF}),
    ("driven: lagging the drive below 0.4 a_free - a_roll", DrivenOneBrake,
     {"c_roll_max": 0.0, "m_max": 4.0, "a_roll": 0.125}, 2.5, 2,
     (0.5, 0.0, 0.46875, 0.0), set(), (0.5, 0.0, _up(0.46875), 0.0), {F.BRAKE_1_ON}),
    ("driven: the pivot needs the braked wheel past v_move", DrivenOneBrake, {}, 4.0, 1,
     (2.0 ** -6, -0.125, 2.0 ** -6, -0.125), set(),
     (2.0 ** -6 + TINY, -0.125, 2.0 ** -6, -0.125), {F.BRAKE_2_ON}),
    ("driven: the pivot counts below pivot_spin_max", DrivenOneBrake, {}, 4.0, 1,
     (0.25, -2.0, 0.25, -2.0), set(), (0.25, -_down(2.0), 0.25, -_down(2.0)), {F.BRAKE_2_ON}),
    ("both on: the rolling wheel past v_move", BothBrakesOn, {}, 0.0, 3,
     (2.0 ** -6, 0.125, 2.0 ** -6, 0.125), set(), (2.0 ** -6 + TINY, 0.125, 2.0 ** -6 + TINY, 0.125),
     {F.BRAKE_2_OFF}),
    ("both off: the rolling wheel past v_move", BothBrakesOff, {}, 5.0, 0,
     (2.0 ** -6, 0.125, 2.0 ** -6, 0.125), set(), (2.0 ** -6 + TINY, 0.125, 2.0 ** -6, 0.125),
     {F.BRAKE_1_ON}),
    ("against: speeding up by less than a_against", AgainstTheMotion, {}, -4.0, 0,
     (0.5, 0.0, 0.484375, 0.0), set(), (0.5, 0.0, _up(0.484375), 0.0), {F.DRIVE_OFF}),
    ("against: a braked wheel slides past v_move (Brake 1)", AgainstTheMotion, {}, -4.0, 1,
     (0.5, 3.75, 0.5, 3.75), {F.DRIVE_OFF}, (0.5, _down(3.75), 0.5, _down(3.75)), {F.DRIVE_STUCK}),
    ("against: a braked wheel slides past v_move (Brake 2)", AgainstTheMotion, {}, -4.0, 2,
     (0.5, -3.75, 0.5, -3.75), {F.DRIVE_OFF}, (0.5, -_down(3.75), 0.5, -_down(3.75)), {F.DRIVE_STUCK}),
    ("against: the force must oppose a motion, not rest", AgainstTheMotion, {}, -4.0, 0,
     (0.0, 1.0, 0.0, -1.0), set(), (5e-324, 1.0, 0.0, -1.0), {F.DRIVE_OFF}),
    ("uncommanded: both wheels the robot's way", UncommandedAcceleration, {}, 0.0, 0,
     (0.5, 4.0, 0.375, 0.0), set(), (0.5, _down(4.0), 0.375, 0.0), {F.DRIVE_STUCK}),
]


@pytest.mark.parametrize("name,rule,over,force,pattern,at,found_at,beyond,found_beyond", CASES,
                         ids=[c[0] for c in CASES])
def test_each_rule_at_its_threshold_and_one_float_beyond(name, rule, over, force, pattern, at, found_at,
                                                         beyond, found_beyond):
    p = MonitorParams(**{**BASE, **over})
    for motion, expected in ((at, found_at), (beyond, found_beyond)):
        found = {}
        rule(p).check(_obs(p, force, pattern, motion), found)
        assert set(found) == expected, (name, motion)


@pytest.mark.parametrize("v_rest,fires", [(2.0 ** -6, False), (2.0 ** -6 + math.ulp(0.046875), True)])
def test_both_brakes_on_the_held_wheel_below_v_rest_plus_pivot_ratio_of_the_other(v_rest, fires):
    p = MonitorParams(**{**BASE, "v_rest": v_rest})
    found = {}
    BothBrakesOn(p).check(_obs(p, 0.0, 3, (0.1484375, 0.8125, 0.1484375, 0.8125)), found)  # 0.046875, 0.25
    assert set(found) == ({F.BRAKE_2_OFF} if fires else set())


# ---------------------------------------------------------------- the lost drive
def _cruised(u=0.25, u0=0.25):
    rule = LostDrive(P)
    rule.check(_obs(P, 3.0, 1, (u, 0.0, u0, 0.0)), {})
    return rule


@pytest.mark.parametrize("u,cruise", [(0.125, False), (_up(0.125), True)])
def test_a_cruise_is_faster_than_v_cruise(u, cruise):
    assert (_cruised(u, u).cruise is not None) is cruise


@pytest.mark.parametrize("u0,cruise", [(0.21875, False), (_up(0.21875), True)])
def test_a_cruise_accelerates_less_than_a_steady(u0, cruise):
    assert (_cruised(0.25, u0).cruise is not None) is cruise


@pytest.mark.parametrize("u0,fires", [(V1, False), (_up(V1), True)])
def test_the_lost_drive_needs_a_motion_along_the_drive_a_span_ago(u0, fires):
    rule, found = _cruised(), {}
    rule.check(_obs(P, 8.0, 1, (-0.125, 0.0, u0, 0.0), t=1.5), found)     # slowing at 0.625 m/s^2
    assert (F.DRIVE_OFF in found) is fires


@pytest.mark.parametrize("u0,fires", [(0.375, False), (_up(0.375), True)])
def test_the_lost_drive_slows_faster_than_a_lost(u0, fires):
    rule, found = _cruised(), {}
    obs = _obs(P, 8.0, 1, (0.25, 0.0, u0, 0.0), t=1.5)                   # (0.25 - 0.375) / 0.25 = -0.5
    rule.check(obs, found)
    assert (F.DRIVE_OFF in found) is fires and rule.lost(obs) is fires
