"""Phases of the parking controller, the events between them and the one table of changes.

Every mode the controller can be in is a :class:`Phase`; every change of phase is a row
of :data:`ROWS`, ``(phases it leaves, event) -> phase it enters``.  The supervisor, the
planner and the phase steps only name events (:class:`Event`); the controller looks the
next phase up here (:func:`next_phase`).  docs/controller.md draws the table.

A row is *fresh* when the phase it enters begins a new primitive: the control laws'
memory (error rate, integrals, speed reference, the pivot's anchor) starts again.  The
other rows keep it (a halt inside a slide, a settle inside a pivot, a supervisor's halt).
"""

import enum


class Phase(enum.IntEnum):
    """Phase of the parking controller (the ``phase`` output of the FMU: :data:`REPORTED`).

    The first six are the paper's; the others name what the robot does outside its
    sequence (docs/controller.md, "Phases and events").
    """

    INIT = 0
    REACH_S1 = 1        # pivot about one brake until the heading points along S1
    SLIDE_S1 = 2        # slide along the frozen line S1, brakes switched by sgn(S1)
    REACH_S2 = 3        # pivot about one brake to the final heading
    STOP_S2 = 4         # slide on S2 under the stopping law
    PARKED = 5          # F_d = 0, both brakes on
    HALT_S1 = 6         # both brakes at the stop point of S1 until at rest (reported SLIDE_S1)
    HALT_S2 = 7         # both brakes at the stop point of S2 until at rest (reported STOP_S2)
    SETTLE_S1 = 8       # the REACH_S1 pivot wheel slipped: both brakes until at rest
    SETTLE_S2 = 9       # the same in REACH_S2
    LEG = 10            # planning a leg (never an output: the planner enters a phase at once)
    TURN_PIVOT = 11     # turning in place: one pivot of at most _TURN_STEP
    TURN_SETTLE = 12    # that pivot's wheel slipped: both brakes until at rest
    TURN_WAIT = 13      # between two pivots of the turn: both brakes until at rest
    RECOVER = 14        # supervisor halt (too fast, spinning, heading lost, a brake fault)
    STOPPING = 15       # giving up: both brakes until at rest, then stop_reason
    STOPPED = 16        # stop_reason reported: both brakes for good
    STUCK_AIM = 17      # a brake stuck on: a leg of that strategy begins
    STUCK_PIVOT = 18    # pivot about the stuck wheel to aim the launch
    STUCK_SETTLE = 19   # that pivot slipped: both brakes until at rest
    STUCK_LAUNCH = 20   # F_max, other brake off, until the stuck wheel slides
    STUCK_SLIDE = 21    # sliding on both brakes under a speed law
    STUCK_HALT = 22     # both brakes until at rest
    STUCK_FINAL = 23    # final pivot about the stuck wheel to the target heading
    STUCK_FINAL_SETTLE = 24  # that pivot slipped: both brakes until at rest


#: the ``phase`` output of each phase: a halt at a stop point is the end of its slide (the
#: paper's SLIDE_S1 and STOP_S2 end there); every other phase reports itself
REPORTED = {Phase.HALT_S1: Phase.SLIDE_S1, Phase.HALT_S2: Phase.STOP_S2}

#: the paper's phase each phase belongs to: the guards and the stuck-brake leg read it
PAPER = {Phase.HALT_S1: Phase.SLIDE_S1, Phase.HALT_S2: Phase.STOP_S2,
         Phase.SETTLE_S1: Phase.REACH_S1, Phase.SETTLE_S2: Phase.REACH_S2,
         Phase.TURN_PIVOT: Phase.REACH_S2, Phase.TURN_SETTLE: Phase.REACH_S2,
         Phase.TURN_WAIT: Phase.REACH_S2,
         Phase.STUCK_AIM: Phase.REACH_S1, Phase.STUCK_PIVOT: Phase.REACH_S1,
         Phase.STUCK_SETTLE: Phase.REACH_S1, Phase.STUCK_LAUNCH: Phase.SLIDE_S1,
         Phase.STUCK_SLIDE: Phase.SLIDE_S1, Phase.STUCK_HALT: Phase.SLIDE_S1,
         Phase.STUCK_FINAL: Phase.REACH_S2, Phase.STUCK_FINAL_SETTLE: Phase.REACH_S2}

#: the pivots (the supervisor's spin guard watches them), settles and waits included
PIVOTING = frozenset(p for p in Phase if PAPER.get(p, p) in (Phase.REACH_S1, Phase.REACH_S2))
#: the stuck-brake leg's phases
STUCK = frozenset(p for p in Phase if p.name.startswith("STUCK_"))
#: the phases in which the supervisor's guards, faults and stop reasons apply
RUNNING = frozenset(Phase) - {Phase.INIT, Phase.LEG, Phase.PARKED, Phase.RECOVER, Phase.STOPPING,
                              Phase.STOPPED}


class Event(enum.Enum):
    """What happened in an update: the supervisor's, the planner's and the phase steps' findings."""

    PLAN = "plan a leg"                     # a leg begins (a waypoint, a re-plan)
    START_S1 = "pivot to S1"                # planner: the leg starts with S1
    START_S2 = "pivot to the final heading"  # planner: on the final line, pivot first
    START_SLIDE_S2 = "slide on S2"          # planner: on the final line and aligned
    START_TURN = "turn in place"            # planner: the target is under the robot
    START_STUCK = "stuck-brake leg"         # planner: a brake is stuck on
    ALIGNED = "pivot at its heading"
    SLIPPED = "pivot wheel slipped"
    AT_STOP = "at the stop point"
    STOPPED = "at rest"
    TURN_DONE = "turned to the final heading"
    HEADING_OFF = "halted off the final heading"
    SHORT = "halted short of the target"
    OFF_LINE = "halted beside the final line"
    ARRIVED = "parked at the waypoint"
    APPROACH_REACHED = "at the approach point"
    HOLD_OVER = "hold at the waypoint over"
    GUARD = "too fast, spinning or heading lost"
    BRAKE_FAULT = "a brake concluded dead or stuck on"
    DRIVE_FAULT = "a drive fault concluded"
    GIVE_UP = "no progress, pivot cannot hold, drive too weak"
    AT_REST = "at rest with a stop reason"
    AIM_PIVOT = "stuck leg: pivot to aim"
    FINAL_PIVOT = "stuck leg: final pivot"
    LAUNCH = "stuck leg: launch"
    DRIVE = "stuck leg: slide on both brakes"
    HALT = "stuck leg: halt"


def members(enumeration):
    """The members of an enumeration as the plain class attributes of a namespace class.

    A member read as an attribute of an enum class goes through the metaclass's
    ``__getattr__`` hook (about 0.2 us a read in CPython 3.11, several times per control
    update); read from this namespace it is an ordinary class attribute.  The members are
    the same objects.
    """
    return type(f"{enumeration.__name__}Members", (), dict(enumeration.__members__))


#: :class:`Phase` and :class:`Event` members, read fast (``PHASE.SLIDE_S1 is Phase.SLIDE_S1``)
PHASE, EVENT = members(Phase), members(Event)

P, E = Phase, Event
_ARRIVING = (P.HALT_S2, *sorted(STUCK))     # (the stuck-brake leg: at the end of any stage)


def _stuck(event, target):
    # the stuck-brake leg: one update may pass through several stages (a halt at rest aims
    # the next launch, an aim already at its heading and at rest launches at once), so any
    # stage may lead to any other; a new primitive begins where the paper's phase changes
    # or a pivot begins (a launch going over into the slide, the slide into its halt, keep
    # the memory)
    settled = {P.STUCK_SETTLE: P.STUCK_PIVOT, P.STUCK_FINAL_SETTLE: P.STUCK_FINAL}
    return tuple(((s,), event, target, PAPER[s] != PAPER[target] or target in (P.STUCK_PIVOT, P.STUCK_FINAL))
                 for s in sorted(STUCK) if settled.get(s, s) != target)


#: (phases left, event, phase entered, fresh): every phase change there is
ROWS = (
    ((P.INIT, P.TURN_WAIT), E.PLAN, P.LEG, False),
    ((P.LEG,), E.START_S1, P.REACH_S1, True),
    ((P.LEG,), E.START_S2, P.REACH_S2, True),
    ((P.LEG,), E.START_SLIDE_S2, P.STOP_S2, True),
    ((P.LEG,), E.START_TURN, P.TURN_PIVOT, True),
    ((P.LEG,), E.START_STUCK, P.STUCK_AIM, True),
    ((P.REACH_S1,), E.ALIGNED, P.SLIDE_S1, True),
    ((P.REACH_S1,), E.SLIPPED, P.SETTLE_S1, False),
    ((P.SETTLE_S1,), E.STOPPED, P.REACH_S1, False),
    ((P.SLIDE_S1,), E.AT_STOP, P.HALT_S1, False),
    ((P.HALT_S1,), E.STOPPED, P.REACH_S2, True),
    ((P.REACH_S2,), E.ALIGNED, P.STOP_S2, True),
    ((P.REACH_S2,), E.SLIPPED, P.SETTLE_S2, False),
    ((P.SETTLE_S2,), E.STOPPED, P.REACH_S2, False),
    ((P.STOP_S2,), E.AT_STOP, P.HALT_S2, False),
    ((P.HALT_S2,), E.HEADING_OFF, P.REACH_S2, True),
    ((P.HALT_S2,), E.SHORT, P.STOP_S2, True),
    ((P.HALT_S2,), E.OFF_LINE, P.LEG, False),
    (_ARRIVING, E.ARRIVED, P.PARKED, True),
    (_ARRIVING, E.APPROACH_REACHED, P.LEG, False),
    ((P.TURN_PIVOT,), E.ALIGNED, P.TURN_WAIT, False),
    ((P.TURN_PIVOT,), E.SLIPPED, P.TURN_SETTLE, False),
    ((P.TURN_SETTLE,), E.STOPPED, P.TURN_PIVOT, False),
    ((P.TURN_WAIT,), E.TURN_DONE, P.STOP_S2, True),
    ((P.PARKED,), E.HOLD_OVER, P.LEG, False),
    (tuple(sorted(RUNNING)), E.GUARD, P.RECOVER, False),
    (tuple(sorted(RUNNING | {P.RECOVER})), E.BRAKE_FAULT, P.RECOVER, False),
    ((P.STOPPING,), E.BRAKE_FAULT, P.STOPPING, False),
    ((P.STOPPED,), E.BRAKE_FAULT, P.STOPPED, False),
    (tuple(sorted(RUNNING | {P.RECOVER, P.PARKED, P.STOPPING})), E.DRIVE_FAULT, P.STOPPING, False),
    ((P.STOPPED,), E.DRIVE_FAULT, P.STOPPED, False),
    (tuple(sorted(RUNNING | {P.RECOVER})), E.GIVE_UP, P.STOPPING, False),
    ((P.STOPPING,), E.AT_REST, P.STOPPED, False),
    ((P.RECOVER,), E.STOPPED, P.LEG, False),
    ((P.STUCK_PIVOT,), E.SLIPPED, P.STUCK_SETTLE, False),
    ((P.STUCK_SETTLE,), E.STOPPED, P.STUCK_PIVOT, False),
    ((P.STUCK_FINAL,), E.SLIPPED, P.STUCK_FINAL_SETTLE, False),
    ((P.STUCK_FINAL_SETTLE,), E.STOPPED, P.STUCK_FINAL, False),
    *_stuck(E.AIM_PIVOT, P.STUCK_PIVOT),
    *_stuck(E.FINAL_PIVOT, P.STUCK_FINAL),
    *_stuck(E.LAUNCH, P.STUCK_LAUNCH),
    *_stuck(E.DRIVE, P.STUCK_SLIDE),
    *_stuck(E.HALT, P.STUCK_HALT),
)

#: (phase, event) -> (phase entered, fresh)
TABLE = {}
for _sources, _event, _target, _fresh in ROWS:
    for _p in _sources:
        if (_p, _event) in TABLE:
            raise AssertionError(f"two rows for ({_p.name}, {_event.name})")
        TABLE[(_p, _event)] = (_target, _fresh)


class TransitionError(RuntimeError):
    """An event the table has no row for in the current phase (a bug, not a user error)."""


def next_phase(phase, event):
    """``(phase entered, fresh)`` for ``event`` in ``phase``; :class:`TransitionError` if none."""
    try:
        return TABLE[(phase, event)]
    except KeyError:
        raise TransitionError(f"no phase change for {event.name} in {phase.name}") from None


PHASE_DESCRIPTION = "; ".join(f"{p.value}={p.name}" for p in Phase if p != Phase.LEG
                              and p not in REPORTED)
