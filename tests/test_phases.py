"""Phase-level harness: a controller put in one phase and pose, one update, the event and the command.

Each case builds the controller's declared state (:mod:`mamr_cosim.model.state`) for a phase,
a pose and a speed, calls ``update`` once and asserts the phase changes it made
(``controller.transitions``), the phase it ends in and its command ``(F_d, brake_left,
brake_right)`` in numbers.  The last test checks that the cases reach every row of the
phase table (:data:`mamr_cosim.model.phases.ROWS`).
"""

import math

import pytest

from mamr_cosim.model import ControllerParams, SmcController
from mamr_cosim.model.controller import monitor_params
from mamr_cosim.model.degraded import BRAKE_ON_FAULTS, degraded_params
from mamr_cosim.model.fault_monitor import FaultMonitor
from mamr_cosim.model.geometry import body_point
from mamr_cosim.model.phases import ROWS, STUCK, TABLE, Event, Phase, TransitionError, next_phase
from mamr_cosim.model.stuck_brake import StuckBrakeDriver

P = ControllerParams()
H = 0.01
T = 1.0
TARGET = (2.0, 0.0, 0.0, 0)
DEG = math.radians(1.0)
#: the sliding law's first command from rest: F_slide + K2 (a_ramp h), one brake
FIRST_SLIDE = P.F_slide + P.K2 * P.a_ramp * H
E, Ph = Event, Phase


class Concluding(FaultMonitor):
    """The fault monitor with its conclusion given: ``code`` from its next update on."""

    def __init__(self, code):
        super().__init__(monitor_params(P))
        self.code = code

    def update(self, t, x, y, theta, F_d, brake_1, brake_2):
        super().update(t, x, y, theta, F_d, brake_1, brake_2)
        self.fault, self.fault_time = self.code, t
        return self.code


def robot(phase, pose, speed=0.0, yaw_rate=0.0, waypoints=(TARGET,), fault=0, concluding=None, **parts):
    """A controller in ``phase`` whose last pose (one step ago) was ``pose`` moved back by
    ``speed`` along the heading and ``yaw_rate`` in heading; ``parts``: state fields by part."""
    c = SmcController(P, list(waypoints))
    c.mode.phase = phase
    x, y, th = pose
    prev = (x - speed * H * math.cos(th), y - speed * H * math.sin(th), th - yaw_rate * H)
    c.est.prev_pose = prev
    c.est.u, c.est.om = speed, yaw_rate
    c.est.window = [(T - H, *prev)]
    if fault:
        c.mode.fault = fault
        c.params = degraded_params(fault, P)
        if fault in BRAKE_ON_FAULTS:
            c.stuck = StuckBrakeDriver(fault, P)
    if fault or concluding:
        c.monitor = Concluding(concluding or fault)
    for part, values in parts.items():
        for k, v in values.items():
            setattr(getattr(c, part) if part != "stuck" else c.stuck, k, v)
    return c


def fresh(pose, waypoints=(TARGET,)):
    """A controller that has seen nothing yet."""
    return SmcController(P, list(waypoints)), pose


def stuck_pose(th, target=TARGET, side=1.0):
    """The pose at heading ``th`` whose stuck wheel (``side``) stands where the final pivot starts."""
    wx, wy = body_point(target[0], target[1], target[2], P.alpha, side * P.b)
    c, s = math.cos(th), math.sin(th)
    return wx - (c * P.alpha - s * side * P.b), wy - (s * P.alpha + c * side * P.b), th


FAR = (5.0, 5.0, 0.0)  # an anchor (ground point, heading) the pivot wheel has left: it slipped
#: held (both brakes, no force) for a second, the pose unchanged for HOLD_REST: at rest by the
#: test a stop and PARKED wait for (tracker.at_rest)
HELD = {"cmd": {"hold_since": T - 1.0}, "est": {"held": 0.05}}
TURN = [(2.0, 0.0, math.pi / 2, 0)]


def pd(e):
    """The pivot PD's first force for heading error ``e`` from rest (edot 0, one step of integral)."""
    e_sat = max(-P.pivot_error_max, min(P.pivot_error_max, e))
    e_int = max(-P.pivot_band, min(P.pivot_band, e)) * H
    return P.Kp * (e_sat + e_int / P.pivot_integral_time)


# name: a builder of (controller, pose), the transitions expected, the phase after,
# (F_d, left, right) (None: not checked)
CASES = {
    "first leg: S1": (
        lambda: fresh((0.0, 1.0, math.radians(30.0))),
        [(Ph.INIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_S1, Ph.REACH_S1)], Ph.REACH_S1,
        (pd(math.atan2(-1.0, 2.0) - math.radians(30.0)) * -1.0, False, True)),
    "first leg: on the final line, pivot first": (
        lambda: fresh((2.0, 0.0, DEG)),
        [(Ph.INIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_S2, Ph.REACH_S2)], Ph.REACH_S2,
        (0.0, False, True)),          # the PD's 0.28 N below F_min: no pulse yet (sigma-delta)
    "first leg: on the final line, aligned: slide": (
        lambda: fresh((1.0, 0.0, 0.0)),
        [(Ph.INIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_SLIDE_S2, Ph.STOP_S2)], Ph.STOP_S2,
        (FIRST_SLIDE, True, False)),
    "first leg: target under the axle: turn in place": (
        lambda: fresh((2.0 - P.alpha, 0.0, 0.0), TURN),
        [(Ph.INIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_TURN, Ph.TURN_PIVOT)], Ph.TURN_PIVOT,
        None),
    "first leg: a brake stuck on": (
        lambda: (robot(Ph.INIT, (0.0, 1.0, math.radians(30.0)), fault=3), (0.0, 1.0, math.radians(30.0))),
        [(Ph.INIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_STUCK, Ph.STUCK_AIM),
         (Ph.STUCK_AIM, E.AIM_PIVOT, Ph.STUCK_PIVOT)], Ph.STUCK_PIVOT, None),
    "REACH_S1 aligned: S1 frozen, the slide begins": (
        lambda: (robot(Ph.REACH_S1, (0.0, 0.0, 0.0)), (0.0, 0.0, 0.0)),
        [(Ph.REACH_S1, E.ALIGNED, Ph.SLIDE_S1)], Ph.SLIDE_S1, (FIRST_SLIDE, True, False)),
    "REACH_S1 slipped": (
        lambda: (robot(Ph.REACH_S1, (0.0, 1.0, 0.5), leg={"pivot": -1.0, "anchor": FAR}), (0.0, 1.0, 0.5)),
        [(Ph.REACH_S1, E.SLIPPED, Ph.SETTLE_S1)], Ph.SETTLE_S1, (0.0, True, True)),
    "SETTLE_S1 at rest": (
        lambda: (robot(Ph.SETTLE_S1, (0.0, 1.0, 0.5), leg={"pivot": -1.0, "anchor": FAR}), (0.0, 1.0, 0.5)),
        [(Ph.SETTLE_S1, E.STOPPED, Ph.REACH_S1)], Ph.REACH_S1, (0.0, True, True)),
    "SLIDE_S1 at its stop point": (
        lambda: (robot(Ph.SLIDE_S1, (2.0, 0.0, 0.0), speed=0.3, leg={"line": (0.0, 2.0, 0.0)}),
         (2.0, 0.0, 0.0)),
        [(Ph.SLIDE_S1, E.AT_STOP, Ph.HALT_S1)], Ph.SLIDE_S1, (0.0, True, True)),   # reported SLIDE_S1
    "HALT_S1 at rest: the final pivot": (
        lambda: (robot(Ph.HALT_S1, (2.0, 0.0, -20 * DEG), leg={"line": (0.0, 2.0, 0.0)}),
         (2.0, 0.0, -20 * DEG)),
        [(Ph.HALT_S1, E.STOPPED, Ph.REACH_S2)], Ph.REACH_S2, (pd(20 * DEG), True, False)),
    "REACH_S2 aligned: the slide on S2": (
        lambda: (robot(Ph.REACH_S2, (1.5, 0.0, 0.0)), (1.5, 0.0, 0.0)),
        [(Ph.REACH_S2, E.ALIGNED, Ph.STOP_S2)], Ph.STOP_S2, (FIRST_SLIDE, True, False)),
    "REACH_S2 slipped": (
        lambda: (robot(Ph.REACH_S2, (1.5, 0.0, 0.3), leg={"pivot": 1.0, "anchor": FAR}), (1.5, 0.0, 0.3)),
        [(Ph.REACH_S2, E.SLIPPED, Ph.SETTLE_S2)], Ph.SETTLE_S2, (0.0, True, True)),
    "SETTLE_S2 at rest": (
        lambda: (robot(Ph.SETTLE_S2, (1.5, 0.0, 0.3), leg={"pivot": 1.0, "anchor": FAR}), (1.5, 0.0, 0.3)),
        [(Ph.SETTLE_S2, E.STOPPED, Ph.REACH_S2)], Ph.REACH_S2, None),
    "STOP_S2 at the target": (
        lambda: (robot(Ph.STOP_S2, (2.0, 0.0, 0.0), speed=0.3), (2.0, 0.0, 0.0)),
        [(Ph.STOP_S2, E.AT_STOP, Ph.HALT_S2)], Ph.STOP_S2, (0.0, True, True)),     # reported STOP_S2
    "HALT_S2 at rest on the target: parked": (
        lambda: (robot(Ph.HALT_S2, (2.0, 0.0, 0.0), **HELD), (2.0, 0.0, 0.0)),
        [(Ph.HALT_S2, E.ARRIVED, Ph.PARKED)], Ph.PARKED, (0.0, True, True)),
    "HALT_S2 stopped on the target, not yet held long enough: waits": (
        lambda: (robot(Ph.HALT_S2, (2.0, 0.0, 0.0), cmd={"hold_since": T - 0.01}, est={"held": 0.05}),
                 (2.0, 0.0, 0.0)),
        [], Ph.STOP_S2, (0.0, True, True)),     # HALT_S2, reported STOP_S2
    "HALT_S2 accepted before, now at rest: parked, not judged again": (
        lambda: (robot(Ph.HALT_S2, (2.0, 0.0, 3 * DEG), mode={"arriving": True}, **HELD),
                 (2.0, 0.0, 3 * DEG)),      # 3 deg off: judged now, it would pivot again
        [(Ph.HALT_S2, E.ARRIVED, Ph.PARKED)], Ph.PARKED, (0.0, True, True)),
    "HALT_S2 off the final heading": (
        lambda: (robot(Ph.HALT_S2, (2.0, 0.0, 3 * DEG)), (2.0, 0.0, 3 * DEG)),
        [(Ph.HALT_S2, E.HEADING_OFF, Ph.REACH_S2)], Ph.REACH_S2, (0.0, False, True)),
    "HALT_S2 short of the target": (
        lambda: (robot(Ph.HALT_S2, (1.95, 0.0, 0.0)), (1.95, 0.0, 0.0)),
        [(Ph.HALT_S2, E.SHORT, Ph.STOP_S2)], Ph.STOP_S2,
        (0.0, False, False)),      # rolling free on the last stretch; K2 a_ramp h = 0.4 N: no pulse yet
    "HALT_S2 beside the final line: an approach point": (
        lambda: (robot(Ph.HALT_S2, (2.0, 0.05, 0.0)), (2.0, 0.05, 0.0)),
        [(Ph.HALT_S2, E.OFF_LINE, Ph.LEG), (Ph.LEG, E.START_S1, Ph.REACH_S1)], Ph.REACH_S1, None),
    "HALT_S2 at the approach point": (
        lambda: (robot(Ph.HALT_S2, (1.6, 0.0, 0.0), leg={"approach": (1.6, 0.0, 0.0, 0)}), (1.6, 0.0, 0.0)),
        [(Ph.HALT_S2, E.APPROACH_REACHED, Ph.LEG), (Ph.LEG, E.START_SLIDE_S2, Ph.STOP_S2)], Ph.STOP_S2,
        (FIRST_SLIDE, True, False)),
    "HALT_S2 after max_attempts: give up": (
        lambda: (robot(Ph.HALT_S2, (1.95, 0.0, 0.0), mode={"attempts": int(P.max_attempts)}),
         (1.95, 0.0, 0.0)),
        [(Ph.HALT_S2, E.GIVE_UP, Ph.STOPPING)], Ph.STOPPING, (0.0, True, True)),
    "TURN_PIVOT at its goal": (
        lambda: (robot(Ph.TURN_PIVOT, (2.1, 0.0, 0.0), waypoints=TURN, leg={"turning": 1.0}),
         (2.1, 0.0, 0.0)),
        [(Ph.TURN_PIVOT, E.ALIGNED, Ph.TURN_WAIT)], Ph.TURN_WAIT, (0.0, True, True)),
    "TURN_PIVOT slipped": (
        lambda: (robot(Ph.TURN_PIVOT, (2.1, 0.0, 0.0), waypoints=TURN,
               leg={"turning": 1.0, "turn_goal": 0.17, "pivot": 1.0, "anchor": FAR}), (2.1, 0.0, 0.0)),
        [(Ph.TURN_PIVOT, E.SLIPPED, Ph.TURN_SETTLE)], Ph.TURN_SETTLE, (0.0, True, True)),
    "TURN_SETTLE at rest": (
        lambda: (robot(Ph.TURN_SETTLE, (2.1, 0.0, 0.0), waypoints=TURN,
               leg={"turning": 1.0, "turn_goal": 0.17, "pivot": 1.0, "anchor": FAR}), (2.1, 0.0, 0.0)),
        [(Ph.TURN_SETTLE, E.STOPPED, Ph.TURN_PIVOT)], Ph.TURN_PIVOT, (0.0, True, True)),
    "TURN_WAIT at rest, turned: S2 backs the CoM onto the target": (
        lambda: (robot(Ph.TURN_WAIT, (2.0, 0.1, math.pi / 2), waypoints=TURN,
               leg={"turning": 1.0, "turn_goal": math.pi / 2}), (2.0, 0.1, math.pi / 2)),
        [(Ph.TURN_WAIT, E.TURN_DONE, Ph.STOP_S2)], Ph.STOP_S2, (-FIRST_SLIDE, False, True)),
    "TURN_WAIT at rest, not turned yet: the next pivot": (
        lambda: (robot(Ph.TURN_WAIT, (2.1, 0.0, 0.0), waypoints=TURN, leg={"turning": 1.0}), (2.1, 0.0, 0.0)),
        [(Ph.TURN_WAIT, E.PLAN, Ph.LEG), (Ph.LEG, E.START_TURN, Ph.TURN_PIVOT)], Ph.TURN_PIVOT, None),
    "PARKED at a via point, hold over: the next leg": (
        lambda: (robot(Ph.PARKED, (2.0, 0.0, 0.0), waypoints=(TARGET, (3.0, 1.0, 0.0, 0)),
               mode={"hold_until": T - 0.1}), (2.0, 0.0, 0.0)),
        [(Ph.PARKED, E.HOLD_OVER, Ph.LEG), (Ph.LEG, E.START_S1, Ph.REACH_S1)], Ph.REACH_S1, None),
    "guard: too fast": (
        lambda: (robot(Ph.SLIDE_S1, (1.0, 0.0, 0.0), speed=P.v_max + P.v_guard + 0.05,
                       leg={"line": (0.0, 2.0, 0.0)}),
         (1.0, 0.0, 0.0)),
        [(Ph.SLIDE_S1, E.GUARD, Ph.RECOVER)], Ph.RECOVER, (0.0, True, True)),
    "guard: spinning in a pivot": (
        lambda: (robot(Ph.REACH_S1, (0.0, 1.0, 0.5), yaw_rate=P.omega_guard + 0.5), (0.0, 1.0, 0.5)),
        [(Ph.REACH_S1, E.GUARD, Ph.RECOVER)], Ph.RECOVER, (0.0, True, True)),
    "guard: the slide's heading lost": (
        lambda: (robot(Ph.STOP_S2, (1.5, 0.0, 1.2), speed=0.3, leg={"sigma": -1.0}), (1.5, 0.0, 1.2)),
        [(Ph.STOP_S2, E.GUARD, Ph.RECOVER)], Ph.RECOVER, (0.0, True, True)),
    "RECOVER at rest: plan again": (
        lambda: (robot(Ph.RECOVER, (0.0, 1.0, 0.5)), (0.0, 1.0, 0.5)),
        [(Ph.RECOVER, E.STOPPED, Ph.LEG), (Ph.LEG, E.START_S1, Ph.REACH_S1)], Ph.REACH_S1, (0.0, True, True)),
    "RECOVER at rest after max_replans: give up": (
        lambda: (robot(Ph.RECOVER, (0.0, 1.0, 0.5), mode={"replans": int(P.max_replans) + 1}),
         (0.0, 1.0, 0.5)),
        [(Ph.RECOVER, E.GIVE_UP, Ph.STOPPING)], Ph.STOPPING, (0.0, True, True)),
    "STOPPING at rest: the stop reason": (
        lambda: (robot(Ph.STOPPING, (0.0, 1.0, 0.5), mode={"stopping": 3}, **HELD), (0.0, 1.0, 0.5)),
        [(Ph.STOPPING, E.AT_REST, Ph.STOPPED)], Ph.STOPPED, (0.0, True, True)),
    "STOPPING stopped, the hold just begun: no stop reason yet": (
        lambda: (robot(Ph.STOPPING, (0.0, 1.0, 0.5), mode={"stopping": 3}, est={"held": 0.05}),
                 (0.0, 1.0, 0.5)),
        [], Ph.STOPPING, (0.0, True, True)),
    "a dead brake concluded mid-slide: the drive brakes": (
        lambda: (robot(Ph.SLIDE_S1, (1.0, 0.0, 0.0), speed=0.3, leg={"line": (0.0, 2.0, 0.0)}, concluding=1),
         (1.0, 0.0, 0.0)),
        [(Ph.SLIDE_S1, E.BRAKE_FAULT, Ph.RECOVER)], Ph.RECOVER, (-P.K2 * 0.3, False, False)),
    "a stuck brake concluded in RECOVER": (
        lambda: (robot(Ph.RECOVER, (1.0, 0.0, 0.0), speed=0.3, concluding=3), (1.0, 0.0, 0.0)),
        [(Ph.RECOVER, E.BRAKE_FAULT, Ph.RECOVER)], Ph.RECOVER, (0.0, True, True)),
    "a brake fault concluded while STOPPING": (
        lambda: (robot(Ph.STOPPING, (1.0, 0.0, 0.0), speed=0.3, mode={"stopping": 3}, concluding=2),
         (1.0, 0.0, 0.0)),
        [(Ph.STOPPING, E.BRAKE_FAULT, Ph.STOPPING)], Ph.STOPPING,
        (-P.K2 * 0.3, False, False)),    # a halt with one brake dead: the drive brakes (one_brake_halt)
    "a brake fault concluded once STOPPED": (
        lambda: (robot(Ph.STOPPED, (1.0, 0.0, 0.0), mode={"stop_reason": 3}, concluding=2), (1.0, 0.0, 0.0)),
        [(Ph.STOPPED, E.BRAKE_FAULT, Ph.STOPPED)], Ph.STOPPED, (0.0, True, False)),  # the good brake
    "a drive fault concluded mid-slide": (
        lambda: (robot(Ph.SLIDE_S1, (1.0, 0.0, 0.0), speed=0.3, leg={"line": (0.0, 2.0, 0.0)}, concluding=5),
         (1.0, 0.0, 0.0)),
        [(Ph.SLIDE_S1, E.DRIVE_FAULT, Ph.STOPPING)], Ph.STOPPING, (0.0, True, True)),
    "a drive fault concluded while parked at rest": (
        lambda: (robot(Ph.PARKED, (2.0, 0.0, 0.0), concluding=5, mode={"parked": True}, **HELD),
                 (2.0, 0.0, 0.0)),
        [(Ph.PARKED, E.DRIVE_FAULT, Ph.STOPPING), (Ph.STOPPING, E.AT_REST, Ph.STOPPED)], Ph.STOPPED,
        (0.0, True, True)),
    "a drive fault concluded once STOPPED": (
        lambda: (robot(Ph.STOPPED, (1.0, 0.0, 0.0), mode={"stop_reason": 3}, concluding=5), (1.0, 0.0, 0.0)),
        [(Ph.STOPPED, E.DRIVE_FAULT, Ph.STOPPED)], Ph.STOPPED, (0.0, True, True)),
    "stuck: the aim pivot slipped": (
        lambda: (robot(Ph.STUCK_PIVOT, (0.0, 1.0, 0.5), fault=3, stuck={"aim": 0.0},
               leg={"pivot": 1.0, "anchor": FAR}), (0.0, 1.0, 0.5)),
        [(Ph.STUCK_PIVOT, E.SLIPPED, Ph.STUCK_SETTLE)], Ph.STUCK_SETTLE, (0.0, True, True)),
    "stuck: settled after the slip": (
        lambda: (robot(Ph.STUCK_SETTLE, (0.0, 1.0, 0.5), fault=3, stuck={"aim": 0.0},
               leg={"pivot": 1.0, "anchor": FAR}), (0.0, 1.0, 0.5)),
        [(Ph.STUCK_SETTLE, E.STOPPED, Ph.STUCK_PIVOT)], Ph.STUCK_PIVOT, (0.0, True, True)),
    "stuck: the final pivot slipped": (
        lambda: (robot(Ph.STUCK_FINAL, stuck_pose(0.5), fault=3,
               leg={"pivot": 1.0, "anchor": FAR}), stuck_pose(0.5)),
        [(Ph.STUCK_FINAL, E.SLIPPED, Ph.STUCK_FINAL_SETTLE)], Ph.STUCK_FINAL_SETTLE, (0.0, True, True)),
    "stuck: settled after the final slip": (
        lambda: (robot(Ph.STUCK_FINAL_SETTLE, stuck_pose(0.5), fault=3,
               leg={"pivot": 1.0, "anchor": FAR}), stuck_pose(0.5)),
        [(Ph.STUCK_FINAL_SETTLE, E.STOPPED, Ph.STUCK_FINAL)], Ph.STUCK_FINAL, (0.0, True, True)),
    "stuck: halted where the final pivot starts": (
        lambda: (robot(Ph.STUCK_HALT, stuck_pose(0.5), fault=3, stuck={}), stuck_pose(0.5)),
        [(Ph.STUCK_HALT, E.FINAL_PIVOT, Ph.STUCK_FINAL)], Ph.STUCK_FINAL, None),
    "stuck: aimed and at rest: the launch": (
        lambda: (robot(Ph.STUCK_PIVOT, (0.0, 0.0, 0.0), fault=3, stuck={"aim": 0.0}),
         (0.0, 0.0, 0.0)),
        [(Ph.STUCK_PIVOT, E.LAUNCH, Ph.STUCK_LAUNCH)], Ph.STUCK_LAUNCH, (P.F_max, True, False)),
    "stuck: a leg that begins aimed and at rest launches at once": (
        lambda: (robot(Ph.STUCK_AIM, (0.0, 0.0, 0.0), fault=3), (0.0, 0.0, 0.0)),
        [(Ph.STUCK_AIM, E.LAUNCH, Ph.STUCK_LAUNCH)], Ph.STUCK_LAUNCH, (P.F_max, True, False)),
    "stuck: halted at rest, aimed: the next launch": (
        lambda: (robot(Ph.STUCK_HALT, (0.0, 0.0, 0.0), fault=3), (0.0, 0.0, 0.0)),
        [(Ph.STUCK_HALT, E.LAUNCH, Ph.STUCK_LAUNCH)], Ph.STUCK_LAUNCH, (P.F_max, True, False)),
    "stuck: the stuck wheel slides: the slide on both brakes": (
        lambda: (robot(Ph.STUCK_LAUNCH, (0.0, 0.0, 0.0), speed=0.3, fault=3,
               stuck={"launch_wheel": FAR, "launch_heading": 0.0}), (0.0, 0.0, 0.0)),
        [(Ph.STUCK_LAUNCH, E.DRIVE, Ph.STUCK_SLIDE)], Ph.STUCK_SLIDE, (P.F_max, True, True)),
    "stuck: near the goal: the halt": (
        lambda: (robot(Ph.STUCK_SLIDE, (1.99, 0.0, 0.0), speed=0.3, fault=3),
         (1.99, 0.0, 0.0)),
        [(Ph.STUCK_SLIDE, E.HALT, Ph.STUCK_HALT)], Ph.STUCK_HALT, (0.0, True, True)),
    "stuck: the final pivot done: parked": (
        lambda: (robot(Ph.STUCK_FINAL, stuck_pose(0.0), fault=3, **HELD), stuck_pose(0.0)),
        [(Ph.STUCK_FINAL, E.ARRIVED, Ph.PARKED)], Ph.PARKED, (0.0, True, True)),
}


def run(case):
    c, pose = case[0]()
    command = c.update(T, *pose, H)
    return c, command


@pytest.mark.parametrize("name", list(CASES))
def test_one_update_of_a_phase(name):
    case = CASES[name]
    _, transitions, phase, command = case
    c, got = run(case)
    assert c.transitions == transitions
    assert c.phase == phase
    if command is not None:
        assert got == pytest.approx(command, abs=1e-9)


def test_the_cases_reach_every_row_of_the_table():
    """Every row, from at least one of the phases it leaves (the rows of the stuck-brake leg,
    one per stage left, count as one per event: any stage may lead to any other)."""
    reached = set()
    for case in CASES.values():
        c, _ = run(case)
        reached.update((a, e) for a, e, _ in c.transitions)
    rows = {}
    for sources, event, target, _ in ROWS:
        key = (event, target) if target in STUCK and event != E.START_STUCK else (event, sources)
        rows.setdefault(key, set()).update(sources)
    missing = [(event.name, sorted(p.name for p in sources)) for (event, _), sources in rows.items()
               if not any((p, event) in reached for p in sources)]
    assert missing == []
    # and with the fresh rule of each: a stuck stage's primitive is new where the paper's phase
    # changes or a pivot begins (a halt going over into the next launch keeps the memory)
    assert TABLE[(Ph.STUCK_AIM, E.LAUNCH)] == (Ph.STUCK_LAUNCH, True)
    assert TABLE[(Ph.STUCK_HALT, E.LAUNCH)] == (Ph.STUCK_LAUNCH, False)


def test_what_the_cases_also_show():
    # the S1 line and its stop point for the final pivot (right wheel, y_p = -b; no half turn)
    c, _ = run(CASES["REACH_S1 aligned: S1 frozen, the slide begins"])
    assert c.leg.line == (0.0, 2.0, 0.0) and c.leg.s_pivot == pytest.approx(-P.alpha)
    # a slip lowers that wheel's force cap to slip_factor of it, after a full stop
    c, _ = run(CASES["REACH_S1 slipped"])
    assert c.adapt.F_pivot == [P.F_reach_max, P.slip_factor * P.F_reach_max] and c.mode.slips == 1
    c, _ = run(CASES["SETTLE_S1 at rest"])
    assert c.leg.pivot == 0.0 and c.leg.anchor is None
    # the halt remembers where it began (its deceleration is learnt at rest)
    c, _ = run(CASES["SLIDE_S1 at its stop point"])
    assert c.adapt.halt_start == pytest.approx((2.0, 0.0, 0.3))     # the pose of this update
    c, _ = run(CASES["HALT_S2 at rest on the target: parked"])
    assert c.parked and c.mode.hold_until == pytest.approx(T + P.hold_time)
    c, _ = run(CASES["HALT_S2 stopped on the target, not yet held long enough: waits"])
    assert c.mode.arriving and not c.parked      # accepted; PARKED once at rest
    c, _ = run(CASES["HALT_S2 beside the final line: an approach point"])
    assert c.target == pytest.approx((2.0 - P.approach_distance, 0.0, 0.0, 0))
    for name in ("guard: too fast", "guard: spinning in a pivot", "guard: the slide's heading lost"):
        c, _ = run(CASES[name])
        assert c.mode.replans == 1
    assert c.leg.no_back           # that slide was backward: backward legs here cruise slower
    c, _ = run(CASES["STOPPING at rest: the stop reason"])
    assert c.stop_reason == 3
    c, _ = run(CASES["a dead brake concluded mid-slide: the drive brakes"])
    assert c.fault == 1 and c.fault_time == T and c.params.max_attempts == 3.0 * P.max_attempts
    c, _ = run(CASES["a stuck brake concluded in RECOVER"])
    assert c.fault == 3 and c.stuck is not None
    c, _ = run(CASES["a drive fault concluded while parked at rest"])
    assert c.stop_reason == 4
    c, _ = run(CASES["stuck: the final pivot done: parked"])
    assert c.parked


def test_turn_in_place_plans_a_pivot_of_at_most_turn_step_on_the_wheel_that_keeps_the_axle_on_target():
    from mamr_cosim.model.planner import TURN_STEP

    c, _ = run(CASES["first leg: target under the axle: turn in place"])
    assert c.leg.turn_goal == pytest.approx(TURN_STEP) and c.leg.turning == 1.0
    F, left, right = c.F_d, c.brake_left, c.brake_right
    assert left != right and abs(F) == pytest.approx(pd(TURN_STEP))


def test_with_one_brake_dead_every_pivot_is_on_the_other():
    # sigma sgn(e) asks for the left wheel (Brake 1); with brake_1_off the pivot is on the right,
    # force reversed (the same turn)
    c = robot(Ph.REACH_S2, (1.5, 0.0, -20 * DEG), fault=1)
    assert c.update(T, 1.5, 0.0, -20 * DEG, H) == pytest.approx((-pd(20 * DEG), False, True))
    assert c.leg.pivot == -1.0


def test_an_event_the_table_does_not_have_is_an_error():
    assert next_phase(Ph.REACH_S1, E.ALIGNED) == (Ph.SLIDE_S1, True)
    assert next_phase(Ph.SLIDE_S1, E.AT_STOP) == (Ph.HALT_S1, False)
    assert (Ph.PARKED, E.GUARD) not in TABLE
    with pytest.raises(TransitionError, match="no phase change for GUARD in PARKED"):
        next_phase(Ph.PARKED, E.GUARD)
