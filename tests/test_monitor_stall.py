"""A stall and what it says (the drive dead, or the other brake stuck on), the persistence of
evidence and the latched verdict: their thresholds exactly and just beyond, and the whole
monitor stalled under Brake 1 alone and then Brake 2 alone (issue 20: that rule disabled
passed every test)."""

import math

import pytest

from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.model.fault_monitor import FaultMonitor, MonitorParams
from mamr_cosim.model.monitor_stall import StallRule, drive_dead, suspects_of
from mamr_cosim.model.monitor_verdict import Persistence, Verdict
from mamr_cosim.model.params import Fault

H = 2.0 ** -6
P = MonitorParams(settle=0.125, window=0.25, stall_persist=0.125, persist=0.125, lost_persist=0.0625,
                  resolve_time=1.0)


class _Obs:
    """The part of an observation the stall rule reads."""

    def __init__(self, pattern, pushing=True, moving=False):
        self.pattern, self.pushing, self.moving = pattern, pushing, moving


def _stall(pattern):
    return pattern, f"stall under {pattern}"


# ---------------------------------------------------------------- what the patterns say
@pytest.mark.parametrize("patterns,dead", [(set(), False), ({0}, True), ({1}, False), ({2}, False),
                                           ({1, 2}, True), ({0, 1}, True)])
def test_the_drive_is_dead_after_a_stall_with_both_off_or_under_each_single_brake(patterns, dead):
    assert drive_dead(patterns) is dead


def test_a_stall_under_one_brake_suspects_the_drive_and_the_other_brake():
    assert suspects_of({1}) == (Fault.DRIVE_OFF, Fault.BRAKE_2_ON)
    assert suspects_of({2}) == (Fault.DRIVE_OFF, Fault.BRAKE_1_ON)
    assert suspects_of(set()) == (Fault.DRIVE_OFF,)


def _run(rule, verdict, steps, pattern, stall=True, t0=0.0, moving=False):
    """``steps`` steps of H from t0 under one pattern (stall evidence at each if ``stall``)."""
    t = t0
    for k in range(steps):
        t = t0 + k * H
        rule.observe(t, _Obs(pattern, moving=moving))
        if verdict.open:
            rule.update(t, _stall(pattern) if stall else None, verdict)
    return t


# ---------------------------------------------------------------- the stall rule's timing
@pytest.mark.parametrize("steps,counts", [(8, True), (7, False)])
def test_a_stall_counts_after_stall_persist(steps, counts):
    """Evidence from t = 0: at 8 H = stall_persist it counts (the suspects are set)."""
    rule, verdict = StallRule(P), Verdict()
    _run(rule, verdict, steps + 1, 1)
    assert (rule.stall == 8 * H) is counts
    assert bool(verdict.suspects) is counts


@pytest.mark.parametrize("steps,counted", [(24, True), (23, False)])
def test_a_pattern_counts_once_held_for_settle_plus_window(steps, counted):
    """Brake 1 held from t = 0: at 24 H = settle + window its stall pattern counts."""
    rule, verdict = StallRule(P), Verdict()
    _run(rule, verdict, steps + 1, 1)
    assert (rule.patterns == {1}) is counted
    assert verdict.suspects == ((Fault.DRIVE_OFF, Fault.BRAKE_2_ON) if counted else (Fault.DRIVE_OFF,))


def test_stalls_under_brake_1_alone_and_then_brake_2_alone_conclude_a_dead_drive():
    rule, verdict = StallRule(P), Verdict()
    t = _run(rule, verdict, 30, 1)
    assert rule.patterns == {1} and verdict.fault == Fault.NONE
    t = _run(rule, verdict, 10, None, stall=False, t0=t + H)          # changing over: no stall
    t = _run(rule, verdict, 30, 2, t0=t + H)
    assert verdict.fault == Fault.DRIVE_OFF and verdict.suspects == ()
    assert verdict.evidence == "stall under 2; a single stuck brake cannot hold it"
    assert verdict.fault_time == (30 + 10 + 24) * H       # the second pattern held for settle + window


@pytest.mark.parametrize("steps,resolved", [(8 + 64, True), (8 + 63, False)])
def test_an_unresolved_stall_is_concluded_drive_off_after_resolve_time(steps, resolved):
    rule, verdict = StallRule(P), Verdict()
    _run(rule, verdict, steps + 1, 2)
    assert verdict.fault == (Fault.DRIVE_OFF if resolved else Fault.NONE)
    if resolved:
        assert verdict.revisable and verdict.suspects == (Fault.DRIVE_OFF, Fault.BRAKE_1_ON)
        assert verdict.evidence == "stall under 2; unresolved for 1 s" and verdict.fault_time == 72 * H


def test_moving_with_the_other_brake_alone_clears_the_drive_and_names_the_stuck_brake():
    rule, verdict = StallRule(P), Verdict()
    t = _run(rule, verdict, 30, 2)                    # Brake 2 commanded: held (Brake 1 stuck on?)
    t = _run(rule, verdict, 5, 1, stall=False, t0=t + H, moving=True)
    assert verdict.fault == Fault.BRAKE_1_ON and verdict.suspects == ()
    assert verdict.evidence == "stall under 2; moves with brake 1 alone"


def test_moving_with_the_same_brake_clears_nothing():
    rule, verdict = StallRule(P), Verdict()
    t = _run(rule, verdict, 30, 2)
    _run(rule, verdict, 5, 2, stall=False, t0=t + H, moving=True)
    assert verdict.fault == Fault.NONE and verdict.suspects == (Fault.DRIVE_OFF, Fault.BRAKE_1_ON)


# ---------------------------------------------------------------- persistence and the verdict
@pytest.mark.parametrize("steps,concluded", [(8, True), (7, False)])
def test_evidence_is_concluded_once_it_held_for_persist(steps, concluded):
    pers, verdict = Persistence(P), Verdict()
    for k in range(steps + 1):
        pers.update(k * H, {Fault.BRAKE_2_OFF: f"at {k}"}, verdict)
    assert verdict.fault == (Fault.BRAKE_2_OFF if concluded else Fault.NONE)
    if concluded:
        assert (verdict.fault_time, verdict.evidence) == (8 * H, "at 8")


def test_a_break_in_the_evidence_starts_its_persistence_again():
    pers, verdict = Persistence(P), Verdict()
    for k in range(8):
        pers.update(k * H, {Fault.BRAKE_1_ON: "x"} if k != 4 else {}, verdict)
    assert verdict.fault == Fault.NONE and pers.since == {Fault.BRAKE_1_ON: 5 * H}


@pytest.mark.parametrize("steps,concluded", [(4, True), (3, False)])
def test_the_lost_drive_persists_lost_persist(steps, concluded):
    pers, verdict = Persistence(P), Verdict()
    for k in range(steps + 1):
        pers.update(k * H, {Fault.DRIVE_OFF: "lost", "lost": True}, verdict)
    assert (verdict.fault == Fault.DRIVE_OFF) is concluded


def test_of_several_persisting_codes_the_first_in_code_order_is_concluded():
    pers, verdict = Persistence(P), Verdict()
    for k in range(9):
        pers.update(k * H, {Fault.DRIVE_STUCK: "stuck", Fault.BRAKE_1_OFF: "off"}, verdict)
    assert (verdict.fault, verdict.evidence) == (Fault.BRAKE_1_OFF, "off")


def test_the_first_fault_is_latched_unless_revisable_and_then_only_by_a_suspect():
    v = Verdict()
    v.conclude(Fault.BRAKE_1_OFF, 1.0, "a")
    assert (v.fault, v.fault_time, v.open) == (Fault.BRAKE_1_OFF, 1.0, False)
    v = Verdict()
    v.suspects = (Fault.DRIVE_OFF, Fault.BRAKE_1_ON)
    v.conclude(Fault.DRIVE_OFF, 2.0, "unresolved", revisable=True)
    assert v.open and v.suspects == (Fault.DRIVE_OFF, Fault.BRAKE_1_ON)
    v.conclude(Fault.BRAKE_2_OFF, 3.0, "not a suspect")
    assert (v.fault, v.evidence) == (Fault.DRIVE_OFF, "unresolved")
    v.conclude(Fault.BRAKE_1_ON, 4.0, "resolved")
    assert (v.fault, v.fault_time, v.suspects, v.open) == (Fault.BRAKE_1_ON, 4.0, (), False)


# ---------------------------------------------------------------- the whole monitor (issue 20)
def _drive(plant_params, commands, monitor, h=0.01):
    """Plant and monitor through [(duration, F, b1, b2)], t = k h exactly."""
    plant, mon, k = Plant(plant_params), FaultMonitor(monitor), 0
    history = []
    for duration, F, b1, b2 in commands:
        for _ in range(round(duration / h)):
            t = k * h
            mon.update(t, plant.x, plant.y, plant.theta, F, b1, b2)
            history.append((t, mon.fault, mon.suspects))
            plant.step(F, b1, b2, h)
            k += 1
    return mon, history


@pytest.mark.parametrize("resolve_time", [math.inf, 1.0])
def test_a_dead_drive_stalled_under_brake_1_alone_then_brake_2_alone_is_drive_off(resolve_time):
    """The robot stands under 8 N with Brake 1 alone (the drive dead, or Brake 2 stuck on),
    then with Brake 2 alone (dead, or Brake 1 stuck on): no single stuck brake holds it under
    both, so the drive is dead, with no suspect left open (also after the unresolved first
    stall was concluded drive_off, revisably, at 1.63 s)."""
    params = MonitorParams(hold_rest=0.25, resolve_time=resolve_time)
    mon, history = _drive(PlantParams(fault="drive_off"), [(1.2, 8.0, True, False), (1.2, 8.0, False, True)],
                          params)
    assert mon.fault == Fault.DRIVE_OFF and mon.suspects == ()
    assert mon.evidence == ("drive +8.00..+8.00 N, brakes 2 on: at rest (u +0.0000 m/s, omega +0.0000 "
                            "rad/s); a single stuck brake cannot hold it")
    # Brake 2 alone over the span (0.48 s and the command before it) from 1.69 s: its run has
    # held settle + window = 0.28 s at 1.97 s
    assert mon.fault_time == pytest.approx(1.97, abs=1e-9)
    at = {round(t, 2): (fault, suspects) for t, fault, suspects in history}
    # the span covered from 0.48 s, a stall from 0.63 s, Brake 1's run counted at 0.76 s: suspects
    assert at[0.75] == (Fault.NONE, (Fault.DRIVE_OFF,))
    assert at[0.76] == (Fault.NONE, (Fault.DRIVE_OFF, Fault.BRAKE_2_ON))
    unresolved = Fault.DRIVE_OFF if resolve_time == 1.0 else Fault.NONE
    assert at[1.96] == (unresolved, (Fault.DRIVE_OFF, Fault.BRAKE_2_ON))


def test_a_stall_under_one_brake_alone_stays_ambiguous():
    mon, _ = _drive(PlantParams(fault="drive_off"), [(2.0, 8.0, True, False)],
                    MonitorParams(hold_rest=0.25, resolve_time=math.inf))
    assert mon.fault == Fault.NONE and mon.suspects == (Fault.DRIVE_OFF, Fault.BRAKE_2_ON)


def test_the_monitors_conclusion_attributes_can_be_set_as_before():
    """``fault``, ``fault_time``, ``evidence`` and ``suspects`` stay plain attributes to a
    caller (a test's monitor with its conclusion given sets them); a set fault is latched."""
    mon = FaultMonitor()
    mon.fault, mon.fault_time, mon.evidence, mon.suspects = Fault.DRIVE_OFF, 2.0, "given", ()
    assert mon.update(0.0, 0.0, 0.0, 0.0, 5.0, False, False) == Fault.DRIVE_OFF
    assert (mon.fault, mon.fault_time, mon.evidence, mon.suspects) == (Fault.DRIVE_OFF, 2.0, "given", ())
    assert mon.get_state()["fault"] == Fault.DRIVE_OFF
