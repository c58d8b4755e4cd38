"""Actuator-fault detection from the measured pose alone (issue 14, part 2).

The controller has no wheel sensors: it knows the pose the motion capture gives, the
commands it sent (``F_d``, ``brake_1``, ``brake_2``) and the geometry (``alpha``, ``b``).
:class:`FaultMonitor` estimates the body velocities from the pose (a least-squares line
over a short window, which averages the mocap noise) and compares what the robot does
with what each command pattern makes a healthy robot do:

* one brake commanded on, the other off: a healthy robot pivots about the braked wheel
  (its ground speed ``u -/+ b omega`` is zero) or, if that wheel slides, yaws toward it and
  loses speed to its friction. Rolling straight instead means no brake grips
  (``brake_i_off``: it speeds up under the drive, or coasts on with none), or both do (the
  other stuck on: it lags the drive, or brakes straight); pivoting about the other wheel
  means that one grips (``brake_j_on``).
* both brakes commanded off, a drive force: a healthy robot rolls straight (both wheels at
  the same speed). Pivoting about one wheel means that brake grips: ``brake_i_on``.
* a drive force with at least one brake off and the robot at rest: a healthy drive always
  moves the robot (a free wheel rolls, so it can at least pivot): ``drive_off``, or, with
  one brake commanded on, the other brake stuck on (both hold it). This stall is
  ambiguous; see :attr:`FaultMonitor.suspects` and docs/faults.md for how it is resolved.
* a drive force against the motion that does not slow the robot: ``drive_off`` in a
  coasting pivot, ``drive_stuck`` while a braked wheel slides (its friction alone would
  slow it, so a force along the motion acts).
* the drive commanded zero (or opposite) and the robot accelerating along (against) it:
  friction only decelerates, so a force the controller did not command is acting:
  ``drive_stuck``.

Every rule needs its command pattern held for long enough that brake delays, motor lag
and mocap latency have passed (``settle``) and the velocity windows see only that pattern,
then its evidence must persist (``persist``): normal transients (a pivot starting, a slip,
the sliding law switching the brakes every step) never last that long. The fault codes are
:class:`~mamr_cosim.model.params.Fault` (the index in ``FAULTS``). docs/faults.md gives
the physics of each rule, the thresholds and the measured detection delays.
"""

from dataclasses import dataclass, fields

from .monitor_rules import Observation, direction_of, rule_table, step_rules
from .monitor_stall import StallRule
from .monitor_verdict import Persistence, Verdict
from .monitor_windows import EPS, CommandWindow, PoseWindow, RateHistory
from .params import ParameterError, check_value

__all__ = ["FaultMonitor", "MonitorParams", "direction_of"]


@dataclass(frozen=True)
class MonitorParams:
    """Thresholds of the fault monitor.

    Parameters
    ----------
    alpha, b : float
        Robot geometry the controller assumes [m] (axle x, half track).
    F_deadzone : float
        Drive dead zone the controller assumes [N].
    F_margin : float
        A drive command counts as "driving" when |F_d| >= F_deadzone + F_margin [N].
    window : float
        Length of the least-squares window of the velocity estimate [s].
    accel_span : float
        Time between the two velocity estimates whose difference is the acceleration [s].
    settle : float
        Time a command pattern must have been held before the velocity windows may count:
        brake delay + motor lag + mocap latency [s].
    persist : float
        Time the evidence of a brake or drive-stuck rule must hold without a break [s].
    stall_persist : float
        Time the robot must stay at rest under a drive command before a stall counts [s].
    resolve_time : float
        An ambiguous stall (drive off, or the other brake stuck on) not resolved by other
        evidence within this time is concluded as ``drive_off`` [s]; ``inf``: never.
    v_move : float
        Speed above which the robot (a wheel) moves [m/s].
    v_rest : float
        Speed below which the robot counts as at rest (u and b omega) [m/s].
    pivot_ratio : float
        A wheel is at rest in a pivot when its speed is below v_rest + pivot_ratio times the
        other wheel's [-].
    yaw_min : float
        Yaw rate below which the robot does not turn (rolls straight, with straight_ratio)
        [rad/s].
    yaw_gain_min : float
        Change of that yaw rate over accel_span below which the brake gives no torque [rad/s].
    a_stuck : float
        Acceleration along a motion with no drive command (or against the command) above which
        the drive is stuck [m/s^2].
    straight_ratio : float
        The robot rolls straight when |b omega| < straight_ratio |u| (and |omega| < yaw_min) [-].
    a_brake : float
        Deceleration against a drive command above which both wheels brake [m/s^2].
    a_roll : float
        Acceleration along the drive above which a straight roll under one commanded brake
        means no brake grips (F_d >= 2 N on a 6 kg robot gives >= 0.28 m/s^2) [m/s^2].
    a_brake_idle : float
        With no drive and one brake commanded, a straight deceleration above this means both
        wheels brake (one sliding brake alone would yaw the robot) [m/s^2].
    m_max : float
        Heaviest robot the monitor allows for [kg].
    c_roll_max : float
        Largest rolling resistance of a free wheel it allows for [-].
    F_max, v_noload : float
        The drive's force limit [N] and no-load speed [m/s] (0: no speed limit), as the plant's.
    g : float
        Gravity [m/s^2].
    spin_max : float
        Above this yaw rate the robot spins (a runaway, where the gyroscopic coupling moves
        the instantaneous centre of rotation anywhere): no brake is judged [rad/s].
    pivot_spin_max : float
        "Pivots about the wheel whose brake is commanded off" counts only below this yaw
        rate: a slippery robot sliding backward on one brake yaws up toward 3 rad/s, and its
        free wheel then passes through rest for a while [rad/s].
    F_against : float
        Smallest |F_d| against the motion for the drive-off test while moving [N].
    a_against : float
        A drive force against the motion that decelerates it by less than this is not acting
        [m/s^2].
    v_cruise : float
        Speed above which a steady slide under the drive is a cruise: the force that holds
        it balances the friction [m/s].
    a_steady : float
        A cruise's acceleration stays below this [m/s^2].
    cruise_age : float
        How long a cruise's force stays the reference of the lost-drive rule [s].
    F_rise : float
        The lost-drive rule needs the mean drive force over the last ``accel_span`` this much
        above the cruise's [N].
    a_lost : float
        Deceleration along that raised drive force above which the force does not reach
        the ground (drive_off) [m/s^2]; at least what both brakes gripping, each with the
        friction the cruise force balanced, would give the lightest robot.
    m_min : float
        Lightest robot the monitor allows for [kg].
    lost_persist : float
        Time the lost-drive evidence must hold [s].
    hold_rest : float
        A pose repeated exactly is a sensor holding its last frame (a stream that paused or
        stopped), not evidence, until it has been held this long; then it is a robot at rest
        (a noise-free sensor). Longer than the pose source's own timeout (a HIL link's
        ``link_timeout``, up to 1 s), so that a stopped stream ends the run as a lost link
        before it can look like a stalled drive [s].
    """

    alpha: float = -0.10
    b: float = 0.12
    F_deadzone: float = 1.5
    F_margin: float = 0.5
    window: float = 0.2
    accel_span: float = 0.2
    settle: float = 0.08
    persist: float = 0.15
    stall_persist: float = 0.15
    resolve_time: float = 1.0
    v_move: float = 0.03
    v_rest: float = 0.012
    pivot_ratio: float = 0.08
    yaw_min: float = 0.2
    yaw_gain_min: float = 0.15
    a_stuck: float = 0.2
    straight_ratio: float = 0.25
    a_brake: float = 0.3
    a_roll: float = 0.15
    a_brake_idle: float = 0.5
    m_max: float = 6.0
    c_roll_max: float = 0.02
    F_max: float = 15.0
    v_noload: float = 0.0
    g: float = 9.81
    spin_max: float = 3.0
    pivot_spin_max: float = 2.0
    F_against: float = 3.0
    a_against: float = 0.08
    v_cruise: float = 0.1
    a_steady: float = 0.15
    cruise_age: float = 1.0
    F_rise: float = 2.0
    a_lost: float = 0.5
    m_min: float = 2.0
    lost_persist: float = 0.08
    hold_rest: float = 1.2

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "alpha":
                check_value(f.name, value, lambda v: True, "a number")
            elif f.name == "resolve_time":
                if isinstance(value, bool) or not (isinstance(value, (int, float)) and value > 0):
                    raise ParameterError(f"parameter resolve_time must be positive or inf (got {value!r})")
            elif f.name in ("settle", "F_margin", "F_deadzone", "v_noload", "c_roll_max"):
                check_value(f.name, value, lambda v: v >= 0, "zero or positive")
            else:
                check_value(f.name, value, lambda v: v > 0, "positive")


def _pattern(brake_1, brake_2):
    return (1 if brake_1 else 0) | (2 if brake_2 else 0)


class FaultMonitor:
    """Detects one actuator fault from the measured pose and the commands sent.

    Call :meth:`update` once per communication step with the pose measured at ``t`` and
    the commands the controller set for ``[t, t + h]``. The first fault concluded is
    latched in :attr:`fault` (a :class:`~mamr_cosim.model.params.Fault` code) with the time
    :attr:`fault_time` and the measured quantities behind it in :attr:`evidence`.

    The parts: the windows (:mod:`~mamr_cosim.model.monitor_windows`: commands, poses, rate
    estimates, each with running aggregates), the rules on one step
    (:mod:`~mamr_cosim.model.monitor_rules`), the stall rule
    (:mod:`~mamr_cosim.model.monitor_stall`) and the persistence and latched verdict
    (:mod:`~mamr_cosim.model.monitor_verdict`).

    Parameters
    ----------
    params : MonitorParams, optional
        Geometry and thresholds.
    """

    def __init__(self, params=None):
        self.params = params if params is not None else MonitorParams()
        self.reset()

    def reset(self):
        """Forget all history: no fault, no estimate."""
        p = self.params
        self.u = 0.0                # estimated forward speed [m/s]
        self.omega = 0.0            # estimated yaw rate [rad/s]
        self.estimate_ready = False
        self._verdict = Verdict()
        self._commands = CommandWindow(p.window + p.accel_span + p.settle)
        self._poses = PoseWindow(p.window)
        self._rates = RateHistory(p.accel_span)
        rules = step_rules(p)
        self._lost = rules[-1]
        self._table = rule_table(rules)
        self._persistence = Persistence(p)
        self._stall = StallRule(p)
        self._last_pose = None      # (x, y, theta) as measured last, and when it was new
        self._new_since = 0.0

    # ------------------------------------------------------------------ the verdict
    # (attributes as before: read from the verdict, and settable, e.g. by a test's subclass)
    @property
    def fault(self):
        """The fault code concluded (0: none): a :class:`~mamr_cosim.model.params.Fault`."""
        return self._verdict.fault

    @fault.setter
    def fault(self, value):
        self._verdict.fault = value

    @property
    def fault_time(self):
        """When :attr:`fault` was concluded [s] (nan: none yet)."""
        return self._verdict.fault_time

    @fault_time.setter
    def fault_time(self, value):
        self._verdict.fault_time = value

    @property
    def evidence(self):
        """The measured quantities behind :attr:`fault`."""
        return self._verdict.evidence

    @evidence.setter
    def evidence(self, value):
        self._verdict.evidence = value

    @property
    def suspects(self):
        """Candidate codes of an unresolved stall (a dead drive, or a brake stuck on)."""
        return self._verdict.suspects

    @suspects.setter
    def suspects(self, value):
        self._verdict.suspects = value

    # ------------------------------------------------------------------ state
    def get_state(self):
        """All internal state as a dict of plain values (lists, numbers, strings; JSON-safe)."""
        v, s = self._verdict, self._stall
        cruise = self._lost.cruise
        return {
            "fault": v.fault, "fault_time": v.fault_time, "evidence": v.evidence,
            "suspects": list(v.suspects), "revisable": v.revisable,
            "u": self.u, "omega": self.omega, "estimate_ready": self.estimate_ready,
            "poses": self._poses.get_state(), "estimates": self._rates.get_state(),
            "commands": self._commands.get_state(),
            "since": [[k, t] for k, t in self._persistence.since.items()],
            "stall_since": s.since, "stall": s.stall, "stall_patterns": sorted(s.patterns),
            "moved_since_stall": sorted(s.moved), "run_pattern": s.run_pattern,
            "run_start": s.run_start, "stall_text": s.text,
            "cruise": None if cruise is None else list(cruise),
            "last_pose": None if self._last_pose is None else list(self._last_pose),
            "new_since": self._new_since,
        }

    def set_state(self, state):
        """Restore a dict from :meth:`get_state` (also after a JSON round trip).

        Parameters
        ----------
        state : dict
            As :meth:`get_state` gave it.
        """
        self.reset()
        v, s = self._verdict, self._stall
        v.fault = int(state["fault"])
        v.fault_time = float(state["fault_time"])
        v.evidence = state["evidence"]
        v.suspects = tuple(int(c) for c in state["suspects"])
        v.revisable = state["revisable"]
        self.u, self.omega = state["u"], state["omega"]
        self.estimate_ready = state["estimate_ready"]
        self._poses.set_state(state["poses"])
        self._rates.set_state(state["estimates"])
        self._commands.set_state(state["commands"])
        self._persistence.since = {int(k): t for k, t in state["since"]}
        s.since, s.stall = state["stall_since"], state["stall"]
        s.patterns, s.moved = set(state["stall_patterns"]), set(state["moved_since_stall"])
        s.run_pattern, s.run_start, s.text = state["run_pattern"], state["run_start"], state["stall_text"]
        self._lost.cruise = None if state["cruise"] is None else tuple(state["cruise"])
        self._last_pose = None if state["last_pose"] is None else tuple(state["last_pose"])
        self._new_since = state["new_since"]

    # ------------------------------------------------------------------ interface
    def update(self, t, x, y, theta, F_d, brake_1, brake_2):
        """Take one communication step; return the fault code (0 until one is concluded).

        Parameters
        ----------
        t : float
            Time of the measured pose [s].
        x, y, theta : float
            Measured pose [m, m, rad].
        F_d : float
            Drive force the controller commands for the step starting at ``t`` [N].
        brake_1, brake_2 : bool
            Brake commands for that step (Brake 1 left, Brake 2 right).

        Returns
        -------
        int
            :attr:`fault`.
        """
        verdict = self._verdict
        self._commands.push(t, float(F_d), _pattern(brake_1, brake_2))
        self._poses.add(t, x, y, theta)
        pose = (x, y, theta)
        if pose != self._last_pose:
            self._last_pose, self._new_since = pose, t
        elif t - self._new_since < self.params.hold_rest - EPS:
            return verdict.fault            # a held frame: no new evidence (yet)
        rates = self._poses.rates()
        if rates is None:
            return verdict.fault
        self.u, self.omega = rates
        self.estimate_ready = True
        if not self._rates.push(t, *rates):
            return verdict.fault
        if verdict.open:
            self._judge(t)
        return verdict.fault

    # ------------------------------------------------------------------ rules
    def _judge(self, t):
        """Every rule on this step; the persisting evidence concluded; then the stall rule."""
        found = {}
        if self._commands.covers(t):
            obs = Observation(self.params, self._commands)
            rules = self._table[obs.key]
            if rules:
                obs.see(t, self.u, self.omega, *self._rates.oldest)
                for rule in rules:
                    rule.check(obs, found)
            self._stall.observe(t, obs)
        verdict = self._verdict
        self._persistence.update(t, found, verdict)
        if verdict.open:
            self._stall.update(t, found.get("stall"), verdict)
