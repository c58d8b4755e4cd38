"""Each rule of the fault monitor on one step, from an observation built by hand: what it
concludes, with its numbers, and where its threshold lies (exactly at it, and just beyond).

The parameters are powers of two where a threshold is tested, so that the quantities the
rule compares are exact: ``T`` is just beyond ``T`` on the side the rule fires.
"""

import math
from dataclasses import replace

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
    StallEvidence,
    UncommandedAcceleration,
    free_acceleration,
    rule_table,
    step_rules,
)
from mamr_cosim.model.monitor_windows import CommandWindow
from mamr_cosim.model.params import Fault

# exact thresholds: driving at >= 2 N, at rest below 1/64 m/s, moving above 1/32 m/s
P = MonitorParams(b=0.125, v_rest=2.0 ** -6, v_move=2.0 ** -5, pivot_ratio=0.125, a_roll=0.25,
                  yaw_gain_min=0.125, a_brake_idle=0.5, a_brake=0.25, a_against=0.0625, a_stuck=0.25,
                  F_against=3.0, a_lost=0.5, F_rise=2.0, v_cruise=0.125, a_steady=0.125)
H = 2.0 ** -6
DT = 0.25          # between the two rate estimates


def _up(x):
    return math.nextafter(x, math.inf)


def _down(x):
    return math.nextafter(x, -math.inf)


def window(forces, pattern, n=40, span=0.5, end=1.0):
    """A command window of ``n`` steps up to ``end`` cycling through ``forces`` and ``pattern``."""
    w = CommandWindow(span)
    patterns = [pattern] if isinstance(pattern, int) else pattern
    for k in range(n):
        w.push(end - (n - 1 - k) * H, forces[k % len(forces)], patterns[k % len(patterns)])
    return w


def seen(w, u, om=0.0, u0=None, om0=None, p=P):
    """The observation of window ``w`` with the rates now and DT earlier (default: the same)."""
    return Observation(p, w).see(1.0, u, om, 1.0 - DT, u if u0 is None else u0, om if om0 is None else om0)


def found_by(rule, obs):
    found = {}
    rule(P).check(obs, found)
    return found


# ---------------------------------------------------------------- what a step's commands mean
@pytest.mark.parametrize("F,pushing", [([2.0], True), ([_down(2.0)], False), ([2.0, -2.0, 3.0], False),
                                       ([-2.0], True), ([6.0, 2.0], True)])
def test_driving_is_every_command_and_their_mean_at_least_the_threshold(F, pushing):
    obs = Observation(P, window(F, 0))
    assert P.F_deadzone + P.F_margin == 2.0
    assert obs.pushing is pushing
    assert obs.key[:3] == (0, pushing, False)


@pytest.mark.parametrize("F,idle,quiet", [([1.5], False, True), ([_down(1.5)], True, True),
                                          ([-_down(1.5), 0.0], True, True), ([_down(2.0)], False, True),
                                          ([2.0], False, False)])
def test_idle_is_inside_the_dead_zone_and_quiet_below_the_driving_threshold(F, idle, quiet):
    obs = Observation(P, window(F, 3))
    assert (obs.idle, obs.quiet) == (idle, quiet)


def test_a_changed_brake_pattern_has_none_and_lists_both():
    obs = Observation(P, window([5.0], [1, 1, 2]))
    assert obs.pattern is None and obs.patterns == {1, 2}


@pytest.mark.parametrize("u,om,u0,at_rest,moving", [
    (_down(2.0 ** -6), 0.0, 0.0, True, False), (2.0 ** -6, 0.0, 0.0, False, False),
    (0.0, _down(2.0 ** -3), 0.0, True, False),    # b omega just below v_rest
    (0.0, 0.0, -(2.0 ** -6), False, False),       # one span ago it still moved
    (2.0 ** -5, 0.0, 0.0, False, False), (_up(2.0 ** -5), 0.0, 0.0, False, True),
    (0.0, _up(0.25), 0.0, False, True),           # b omega just above v_move
])
def test_at_rest_below_v_rest_now_and_a_span_ago_and_moving_above_v_move(u, om, u0, at_rest, moving):
    obs = seen(window([0.0], 3), u, om, u0=u0, om0=0.0)
    assert (obs.at_rest, obs.moving) == (at_rest, moving)


def test_the_acceleration_is_the_rate_difference_less_the_gyroscopic_term_when_both_wheels_roll():
    # both wheels roll (0.5 -/+ 0.0625 m/s): a = (0.5 - 0.25) / 0.25 + alpha (omega + omega0)^2 / 4
    obs = seen(window([6.0], 0), 0.5, om=0.5, u0=0.25, om0=0.5)
    assert obs.a == pytest.approx(1.0 + P.alpha * 0.25)
    # a pivot (wheel 2 at rest): the stuck wheel takes the centripetal force up, no correction
    obs = seen(window([6.0], 0), 0.25, om=-2.0, u0=0.0, om0=-2.0)
    assert obs.a == 1.0


def test_the_rule_table_gives_each_command_key_only_the_rules_that_can_judge_it():
    table = rule_table(step_rules(P))
    names = {key: [type(r).__name__ for r in rules] for key, rules in table.items()}
    assert names[(None, False, False, False)] == []            # mixed patterns, neither driving nor idle
    assert names[(2, False, False, False)] == []
    assert names[(1, True, False, False)] == ["DrivenOneBrake", "StallEvidence", "AgainstTheMotion",
                                              "UncommandedAcceleration", "LostDrive"]
    assert names[(1, False, True, True)] == ["IdleOneBrake", "UncommandedAcceleration"]
    assert names[(3, False, False, True)] == ["BothBrakesOn"]
    assert names[(0, True, False, False)] == ["BothBrakesOff", "StallEvidence", "AgainstTheMotion",
                                              "UncommandedAcceleration", "LostDrive"]


# ---------------------------------------------------------------- one brake on, no drive
def test_one_brake_idle_coasting_straight_means_no_brake_grips():
    found = found_by(IdleOneBrake, seen(window([0.0], 1), 0.5))
    assert found == {Fault.BRAKE_1_OFF: "brake 1 on, no drive: coasts straight (u +0.500 m/s, omega +0.000 "
                                        "rad/s, +0.00 m/s^2): no brake grips"}
    assert Fault.BRAKE_2_OFF in found_by(IdleOneBrake, seen(window([0.0], 2), -0.5))


@pytest.mark.parametrize("gain,fires", [(0.125, False), (_down(0.125), True)])
def test_one_brake_idle_yawing_toward_its_wheel_by_yaw_gain_min_is_the_brake_at_work(gain, fires):
    obs = seen(window([0.0], 1), 0.5, om=gain, om0=0.0)
    assert (Fault.BRAKE_1_OFF in found_by(IdleOneBrake, obs)) is fires


@pytest.mark.parametrize("u0,fires", [(0.625, False), (_up(0.625), True)])
def test_one_brake_idle_braking_straight_harder_than_a_brake_idle_means_both_brakes_grip(u0, fires):
    obs = seen(window([0.0], 2), 0.5, u0=u0)         # (0.5 - 0.625) / 0.25 = -0.5 m/s^2
    found = found_by(IdleOneBrake, obs)
    text = found.get(Fault.BRAKE_1_ON, "")
    assert text.startswith("brake 2 on, no drive: brakes straight at -0.50") is fires
    assert Fault.BRAKE_2_OFF not in found


def test_one_brake_idle_judges_only_a_robot_that_moves_straight():
    assert found_by(IdleOneBrake, seen(window([0.0], 1), 2.0 ** -5)) == {}       # not moving
    assert found_by(IdleOneBrake, seen(window([0.0], 1), 0.5, om=0.25)) == {}     # yaw_min 0.2
    assert found_by(IdleOneBrake, seen(window([1.5], 1), 0.5)) == {}              # not idle


# ---------------------------------------------------------------- one brake on, driving
@pytest.mark.parametrize("u0,fires", [(0.4375, False), (_down(0.4375), True)])
def test_one_brake_driven_rolling_straight_faster_than_a_roll_means_no_brake_grips(u0, fires):
    # 2 N on the heaviest robot rolls at >= 0.20 m/s^2 (below a_roll = 0.25): the threshold is a_roll
    assert 0.6 * free_acceleration(P, 2.0, 0.5) < P.a_roll
    obs = seen(window([2.0], 1), 0.5, u0=u0)           # (0.5 - 0.4375) / 0.25 = 0.25 m/s^2
    found = found_by(DrivenOneBrake, obs)
    assert (Fault.BRAKE_1_OFF in found) is fires
    if fires:
        assert found[Fault.BRAKE_1_OFF].startswith("brake 1 on, drive +2.00..+2.00 N: rolls straight (u +0.5")


def test_one_brake_driven_lagging_the_drive_means_the_other_brake_grips_too():
    # 6 N: free rolling >= 0.87 m/s^2; slowing at 1 m/s^2 is below 0.4 * 0.87 - 0.25
    found = found_by(DrivenOneBrake, seen(window([6.0], 2), -0.5, u0=-0.25))
    assert list(found) == [Fault.BRAKE_1_ON]
    assert "slides straight at -1.00 m/s^2 along the drive" in found[Fault.BRAKE_1_ON]


@pytest.mark.parametrize("v_rest,fires", [(2.0 ** -6, False), (2.0 ** -6 + math.ulp(0.046875), True)])
def test_one_brake_driven_pivoting_about_the_other_wheel_means_that_brake_grips(v_rest, fires):
    # wheel 1 (braked) at 0.25 m/s, wheel 2 at 0.046875 = v_rest + pivot_ratio 0.25
    p = replace(P, v_rest=v_rest)
    obs = seen(window([4.0], 1), 0.1484375, om=-0.8125, p=p)
    assert (obs.v1, obs.v2) == (0.25, 0.046875)
    found = {}
    DrivenOneBrake(p).check(obs, found)
    assert found == ({Fault.BRAKE_2_ON: "brake 1 on, 2 off: pivots about wheel 2 (+0.047 m/s, wheel 1 "
                                        "+0.250 m/s)"} if fires else {})


def test_one_brake_driven_pivoting_about_its_own_wheel_is_healthy():
    obs = seen(window([4.0], 1), 0.125, om=1.0)        # wheel 1 at rest, wheel 2 at 0.25 m/s
    assert found_by(DrivenOneBrake, obs) == {}


# ---------------------------------------------------------------- both brakes
@pytest.mark.parametrize("v_j0,fires", [(0.3125, False), (_down(0.3125), True)])
def test_both_brakes_on_one_wheel_rolling_on_means_its_brake_is_off(v_j0, fires):
    # wheel 1 at rest, wheel 2 at 0.25 m/s, losing (v_j0 - 0.25) / 0.25: at 0.3125, a_brake exactly
    u0 = 0.5 * v_j0
    obs = seen(window([0.0], 3), 0.125, om=1.0, u0=u0, om0=u0 / 0.125)
    assert (obs.u0 + P.b * obs.om0, obs.v2) == (v_j0, 0.25)
    found = found_by(BothBrakesOn, obs)
    assert (Fault.BRAKE_2_OFF in found) is fires
    if fires:
        assert found[Fault.BRAKE_2_OFF].startswith("both brakes on: pivots about wheel 1 while wheel 2 rolls")


def test_both_brakes_on_judged_only_without_a_drive_force():
    assert found_by(BothBrakesOn, seen(window([2.0], 3), 0.125, om=1.0)) == {}
    assert Fault.BRAKE_2_OFF in found_by(BothBrakesOn, seen(window([_down(2.0)], 3), 0.125, om=1.0))


@pytest.mark.parametrize("v_rest,fires", [(2.0 ** -6, False), (2.0 ** -6 + math.ulp(0.046875), True)])
def test_both_brakes_off_pivoting_about_a_wheel_means_its_brake_grips(v_rest, fires):
    p = replace(P, v_rest=v_rest)
    obs = seen(window([5.0], 0), 0.1484375, om=0.8125, p=p)      # wheel 1 at 0.046875, wheel 2 at 0.25
    found = {}
    BothBrakesOff(p).check(obs, found)
    assert found == ({Fault.BRAKE_1_ON: "both brakes off: pivots about wheel 1 (+0.047 m/s, the other "
                                        "+0.250 m/s)"} if fires else {})


def test_both_brakes_off_rolling_straight_is_healthy():
    assert found_by(BothBrakesOff, seen(window([5.0], 0), 0.5)) == {}


# ---------------------------------------------------------------- stall evidence
@pytest.mark.parametrize("pattern,count", [(0, True), (1, True), (2, True), (3, False), ([1, 2], False)])
def test_a_stall_is_at_rest_under_a_drive_with_one_brake_held_off_throughout(pattern, count):
    found = found_by(StallEvidence, seen(window([6.0], pattern), 0.0))
    assert ("stall" in found) is count
    if count:
        assert found["stall"][0] == pattern
        assert found["stall"][1].startswith("drive +6.00..+6.00 N, brakes ")
        assert found["stall"][1].endswith(": at rest (u +0.0000 m/s, omega +0.0000 rad/s)")


def test_no_stall_while_it_moves_or_under_too_little_force():
    assert found_by(StallEvidence, seen(window([6.0], 1), 2.0 ** -6)) == {}
    assert found_by(StallEvidence, seen(window([6.0, _down(2.0)], 1), 0.0)) == {}


# ---------------------------------------------------------------- the drive
@pytest.mark.parametrize("u0,code", [(0.5, Fault.DRIVE_OFF), (0.515625, None),
                                     (_down(0.515625), Fault.DRIVE_OFF)])
def test_a_force_against_the_motion_that_does_not_slow_it_means_the_drive_is_off(u0, code):
    # -4 N against 0.5 m/s in a coasting pivot-free roll; slowing by a_against (1/16 m/s^2) acts
    obs = seen(window([-4.0], 0), 0.5, u0=u0)
    found = found_by(AgainstTheMotion, obs)
    assert list(found) == ([] if code is None else [code])


def test_the_same_force_with_a_braked_wheel_sliding_means_the_drive_is_stuck():
    found = found_by(AgainstTheMotion, seen(window([-4.0], 1), 0.5))
    assert found == {Fault.DRIVE_STUCK: "drive -4.00..-4.00 N (mean -4.00) against the motion (u +0.500 m/s, "
                                        "a braked wheel sliding): does not decelerate it (+0.00 m/s^2)"}


@pytest.mark.parametrize("F,acts", [([-3.0], True), ([_up(-3.0)], False)])
def test_the_force_against_the_motion_counts_from_f_against_on_average(F, acts):
    assert bool(found_by(AgainstTheMotion, seen(window(F, 0), 0.5))) is acts


@pytest.mark.parametrize("u0,fires", [(0.4375, False), (_down(0.4375), True)])
def test_speeding_up_with_no_drive_by_more_than_a_stuck_means_the_drive_is_stuck(u0, fires):
    found = found_by(UncommandedAcceleration, seen(window([0.0], 0), 0.5, u0=u0))   # 0.25 m/s^2 exactly
    text = "drive zero: accelerates at +0.25 m/s^2 (u +0.500 m/s)"
    assert found == ({Fault.DRIVE_STUCK: text} if fires else {})


def test_speeding_up_in_a_spin_about_a_point_between_the_wheels_is_not_the_drive():
    # |b omega| > |u|: the wheels move opposite ways, so unequal brake frictions push the centre
    assert found_by(UncommandedAcceleration, seen(window([0.0], 3), 0.5, om=8.0, u0=0.25)) == {}


def test_a_stuck_drive_named_by_the_force_against_the_motion_is_not_named_again():
    found = {Fault.DRIVE_STUCK: "earlier"}
    UncommandedAcceleration(P).check(seen(window([-4.0], 0), 0.5, u0=0.25), found)
    assert found == {Fault.DRIVE_STUCK: "earlier"}


def test_a_lost_drive_is_a_force_well_above_the_cruises_with_the_robot_slowing():
    rule = LostDrive(P)
    found = {}
    rule.check(seen(window([3.0], [1, 2]), 0.25, u0=0.25), found)          # a steady slide: the cruise
    assert rule.cruise == (1.0, 3.0) and found == {}
    # 8 N (>= max(3 + F_rise, 2 * 3 + F_margin) = 6.5) and slowing at 1 m/s^2 (> a_lost)
    obs = Observation(P, window([8.0], [1, 2], end=1.5)).see(1.5, 0.25, 0.0, 1.25, 0.5, 0.0)
    rule.check(obs, found)
    assert found == {Fault.DRIVE_OFF: "drive +8.00..+8.00 N (recent least +8.00, cruise 3.00 N at t=1.00 s): "
                                      "slows at -1.00 m/s^2 (u +0.250 m/s): the force does not act",
                     "lost": True}


@pytest.mark.parametrize("F,fires", [(6.5, True), (_down(6.5), False)])
def test_the_lost_drive_needs_the_recent_force_at_twice_the_cruise_plus_the_margin(F, fires):
    rule = LostDrive(P)
    rule.check(seen(window([3.0], 1), 0.25, u0=0.25), {})
    found = {}
    rule.check(Observation(P, window([F], 1, end=1.5)).see(1.5, 0.25, 0.0, 1.25, 0.5, 0.0), found)
    assert (Fault.DRIVE_OFF in found) is fires


def test_the_cruise_is_forgotten_after_cruise_age():
    rule = LostDrive(P)
    rule.check(seen(window([3.0], 1), 0.25, u0=0.25), {})
    found = {}
    late = 1.0 + P.cruise_age + 0.01
    rule.check(Observation(P, window([8.0], 1, end=late)).see(late, 0.25, 0.0, late - 0.25, 0.5, 0.0), found)
    assert found == {}
    rule.check(Observation(P, window([8.0], 1, end=1.5)).see(1.5, 0.25, 0.0, 1.25, 0.5, 0.0), found)
    assert Fault.DRIVE_OFF in found
