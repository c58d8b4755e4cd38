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

import math
from collections import deque
from dataclasses import dataclass, fields

from .params import Fault, ParameterError, check_value

_NONE, _B1_OFF, _B2_OFF, _B1_ON, _B2_ON, _DRIVE_OFF, _DRIVE_STUCK = (int(f) for f in Fault)
_PATTERN_NAMES = {0: "both off", 1: "1 on", 2: "2 on", 3: "both on"}
# rounding allowance on times compared with window lengths [s]
_EPS = 1e-9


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
        self.fault = _NONE
        self.fault_time = math.nan
        self.evidence = ""
        self.suspects = ()          # candidate codes of an unresolved stall
        self.u = 0.0                # estimated forward speed [m/s]
        self.omega = 0.0            # estimated yaw rate [rad/s]
        self.estimate_ready = False
        self._poses = deque()       # (t, x, y, theta unwrapped)
        self._theta = None          # unwrapped heading of the last pose [rad]
        self._theta_raw = 0.0       # that pose's heading as measured [rad]
        self._estimates = deque()   # (t, u, omega) of past steps
        self._commands = deque()    # (t, F, pattern) of the steps the windows may cover
        self._since = {}            # rule -> time its evidence began
        self._stall = None          # time the current stall began [s]
        self._stall_patterns = set()
        self._moved_since_stall = set()
        self._run_pattern, self._run_start = None, 0.0
        self._revisable = False     # an unresolved stall concluded as drive_off
        self._stall_text = ""
        self._cruise = None         # (t, |F_d|) of the last steady slide under the drive
        self._last_pose = None      # (x, y, theta) as measured last, and when it was new
        self._new_since = 0.0

    # ------------------------------------------------------------------ state
    def get_state(self):
        """All internal state as a dict of plain values (lists, numbers, strings; JSON-safe)."""
        return {
            "fault": self.fault, "fault_time": self.fault_time, "evidence": self.evidence,
            "suspects": list(self.suspects), "u": self.u, "omega": self.omega,
            "estimate_ready": self.estimate_ready, "poses": [list(q) for q in self._poses],
            "theta": self._theta, "theta_raw": self._theta_raw,
            "estimates": [list(q) for q in self._estimates],
            "commands": [list(q) for q in self._commands],
            "since": [[str(k), v] for k, v in self._since.items()], "stall": self._stall,
            "stall_patterns": sorted(self._stall_patterns),
            "moved_since_stall": sorted(self._moved_since_stall),
            "run_pattern": self._run_pattern, "run_start": self._run_start,
            "revisable": self._revisable, "stall_text": self._stall_text,
            "cruise": None if self._cruise is None else list(self._cruise),
            "last_pose": None if self._last_pose is None else list(self._last_pose),
            "new_since": self._new_since,
        }

    def set_state(self, state):
        """Restore a dict from :meth:`get_state` (also after a JSON round trip)."""
        self.fault = int(state["fault"])
        self.fault_time = float(state["fault_time"])
        self.evidence = state["evidence"]
        self.suspects = tuple(int(c) for c in state["suspects"])
        self.u, self.omega = state["u"], state["omega"]
        self.estimate_ready = state["estimate_ready"]
        self._poses = deque(tuple(q) for q in state["poses"])
        self._theta, self._theta_raw = state["theta"], state["theta_raw"]
        self._estimates = deque(tuple(q) for q in state["estimates"])
        self._commands = deque(tuple(q) for q in state["commands"])
        self._since = {(k if k == "stall" else int(k)): v for k, v in state["since"]}
        self._stall = state["stall"]
        self._stall_patterns = set(state["stall_patterns"])
        self._moved_since_stall = set(state["moved_since_stall"])
        self._run_pattern, self._run_start = state["run_pattern"], state["run_start"]
        self._revisable, self._stall_text = state["revisable"], state["stall_text"]
        self._cruise = None if state["cruise"] is None else tuple(state["cruise"])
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
        p = self.params
        span = p.window + p.accel_span + p.settle
        cmds = self._commands
        cmds.append((t, float(F_d), _pattern(brake_1, brake_2)))
        while len(cmds) > 2 and cmds[1][0] <= t - span - _EPS:
            cmds.popleft()
        self._add_pose(t, x, y, theta)
        pose = (x, y, theta)
        if pose != self._last_pose:
            self._last_pose, self._new_since = pose, t
        elif t - self._new_since < p.hold_rest - _EPS:
            return self.fault            # a held frame: no new evidence (yet)
        if not self._estimate(t):
            return self.fault
        if self.fault == _NONE or self._revisable:
            self._judge(t)
        return self.fault

    # ------------------------------------------------------------------ estimation
    def _add_pose(self, t, x, y, theta):
        if self._theta is None:
            th = theta
        else:
            d = theta - self._theta_raw
            d = math.atan2(math.sin(d), math.cos(d))
            th = self._theta + d
        self._theta, self._theta_raw = th, theta
        poses = self._poses
        poses.append((t, x, y, th))
        while poses and poses[0][0] < t - self.params.window - _EPS:
            poses.popleft()

    def _estimate(self, t):
        """Least-squares velocities over the window; keep the history for accelerations."""
        p = self.params
        poses = self._poses
        if len(poses) < 3 or poses[-1][0] - poses[0][0] < p.window - 0.5 * (poses[1][0] - poses[0][0]) - _EPS:
            return False
        n = len(poses)
        tm = xm = ym = thm = 0.0        # (one pass, the same sums in the same order as sum())
        for tk, xk, yk, thk in poses:
            tm += tk
            xm += xk
            ym += yk
            thm += thk
        tm, xm, ym, thm = tm / n, xm / n, ym / n, thm / n
        stt = sxt = syt = stht = 0.0
        for tk, xk, yk, thk in poses:
            dt = tk - tm
            stt += dt * dt
            sxt += dt * (xk - xm)
            syt += dt * (yk - ym)
            stht += dt * (thk - thm)
        if stt <= 0.0:
            return False
        vx, vy, om = sxt / stt, syt / stt, stht / stt
        c, s = math.cos(thm), math.sin(thm)
        self.u = vx * c + vy * s
        self.omega = om
        self.estimate_ready = True
        est = self._estimates
        est.append((t, self.u, om))
        while len(est) > 2 and est[1][0] <= t - p.accel_span - _EPS:
            est.popleft()
        return est[-1][0] - est[0][0] >= p.accel_span - _EPS

    # ------------------------------------------------------------------ rules
    def _held(self, t):
        """What the commands did over the span the velocity windows (and settling) cover.

        Returns ``(pattern, F_lo, F_hi, patterns, F_small, F_mean)``: the brake pattern (bit 0
        Brake 1, bit 1 Brake 2) if one pattern held throughout (else None), the range of F_d,
        the set of patterns seen, the smallest |F_d| and the mean F_d; None if the history is
        shorter than the span.
        """
        p = self.params
        start = t - (p.window + p.accel_span + p.settle)
        cmds = self._commands
        if cmds[0][0] > start + _EPS:
            return None
        lo, hi, small, total, n = math.inf, -math.inf, math.inf, 0.0, 0
        patterns = set()
        first, oldest, last = True, start - _EPS, None
        # (comparisons, not min/max calls, and a pattern added when it changes: this runs over
        # ~100 commands at every step, and was a third of a whole in-process run)
        for tk, F, pat in cmds:
            if tk < oldest and not first:
                continue
            first = False
            if pat != last:
                patterns.add(pat)
                last = pat
            if F < lo:
                lo = F
            if F > hi:
                hi = F
            a = abs(F)
            if a < small:
                small = a
            total += F
            n += 1
        pattern = cmds[-1][2] if len(patterns) == 1 else None
        return pattern, lo, hi, patterns, small, total / n

    def _judge(self, t):
        p = self.params
        held = self._held(t)
        t0, u0, om0 = self._estimates[0]
        u, om, b = self.u, self.omega, p.b
        v1, v2 = u - b * om, u + b * om
        at_rest = max(abs(u), abs(b * om), abs(u0), abs(b * om0)) < p.v_rest
        moving = abs(u) > p.v_move or abs(b * om) > p.v_move
        found = {}
        if held is not None:
            pattern, lo, hi, patterns, small, mean = held
            on = p.F_deadzone + p.F_margin
            # above the dead zone throughout and on average (the PD's noisy sign may flip)
            pushing = small >= on and abs(mean) >= on
            idle = max(abs(lo), abs(hi)) < p.F_deadzone
            sign = 1.0 if mean >= 0.0 else -1.0
            # forward acceleration the forces give: the measured one less the gyroscopic
            # term -alpha omega^2 of a body whose axle has no lateral slip (in a pivot the
            # stuck wheel's contact force takes it up instead)
            a = (u - u0) / (t - t0)
            if min(abs(v1), abs(v2)) > p.v_rest + p.pivot_ratio * max(abs(v1), abs(v2)):
                a += p.alpha * 0.25 * (om + om0) ** 2
            along = sign * a                      # acceleration along the command
            straight = abs(b * om) < p.straight_ratio * abs(u) and abs(om) < p.yaw_min
            spinning = max(abs(om), abs(om0)) > p.spin_max
            if idle and pattern in (1, 2) and not spinning and abs(u) > p.v_move and straight:
                # one brake on, no drive, rolling straight: a sliding brake would decelerate the
                # robot (>= mu_k g / 3 = 0.65 m/s^2) and yaw it toward its wheel
                i, j, s_i = (1, 2, 1.0) if pattern == 1 else (2, 1, -1.0)
                gain = s_i * direction_of(u) * (om - om0)
                speeding = direction_of(u) * a
                coast = 2.0 * p.c_roll_max * p.g / 3.0 + 0.5 * p.a_roll
                if gain < p.yaw_gain_min and speeding > -coast:
                    found[_B1_OFF if i == 1 else _B2_OFF] = (
                        f"brake {i} on, no drive: coasts straight (u {u:+.3f} m/s, omega {om:+.3f} rad/s, "
                        f"{speeding:+.2f} m/s^2): no brake grips")
                elif speeding < -p.a_brake_idle:
                    found[_B1_ON if j == 1 else _B2_ON] = (
                        f"brake {i} on, no drive: brakes straight at {speeding:+.2f} m/s^2 (u {u:+.3f} m/s): "
                        f"both wheels brake")
            if pushing and pattern in (1, 2) and not spinning:
                # one brake on: it holds its wheel (pivot) or, sliding, yaws the robot toward it
                i, j, s_i, v_i, v_j = (1, 2, 1.0, v1, v2) if pattern == 1 else (2, 1, -1.0, v2, v1)
                gain = s_i * direction_of(v_i) * (om - om0)
                if abs(u) > p.v_move and straight and gain < p.yaw_gain_min:
                    # rolling straight with one brake commanded is never healthy; with no brake
                    # gripping the drive accelerates the robot at >= a_free, with both gripping
                    # their friction takes most of the force
                    a_free = self._free_acceleration(small, u)
                    if along > max(p.a_roll, 0.6 * a_free):
                        found[_B1_OFF if i == 1 else _B2_OFF] = (
                            f"brake {i} on, drive {lo:+.2f}..{hi:+.2f} N: rolls straight (u {u:+.3f} m/s, "
                            f"omega {om:+.3f} rad/s, yaw gain {gain:+.3f} rad/s in {t - t0:.2f} s, "
                            f"{along:+.2f} m/s^2 along the drive, free rolling >= {a_free:.2f})")
                    elif along < 0.4 * a_free - p.a_roll:
                        found[_B1_ON if j == 1 else _B2_ON] = (
                            f"brake {i} on, drive {lo:+.2f}..{hi:+.2f} N: slides straight at {along:+.2f} "
                            f"m/s^2 along the drive (u {u:+.3f} m/s; free rolling >= {a_free:.2f}): "
                            f"both wheels brake")
                elif (abs(v_i) > p.v_move and abs(v_j) < p.v_rest + p.pivot_ratio * abs(v_i)
                      and max(abs(om), abs(om0)) < p.pivot_spin_max):
                    # pivots about the wheel whose brake is commanded off
                    found[_B1_ON if j == 1 else _B2_ON] = (
                        f"brake {i} on, {j} off: pivots about wheel {j} ({v_j:+.3f} m/s, wheel {i} "
                        f"{v_i:+.3f} m/s)")
            if pattern == 3 and not spinning and max(abs(lo), abs(hi)) < on:
                # both brakes on: a wheel whose brake grips cannot roll on; pivoting about one
                # wheel while the other keeps its speed means that other brake is off
                for i, j, v_i, v_j, v_j0 in ((1, 2, v1, v2, u0 + b * om0), (2, 1, v2, v1, u0 - b * om0)):
                    loss = direction_of(v_j) * (v_j - v_j0) / (t - t0)
                    if (abs(v_j) > p.v_move and abs(v_i) < p.v_rest + p.pivot_ratio * abs(v_j)
                            and loss > -p.a_brake):
                        found[_B1_OFF if j == 1 else _B2_OFF] = (
                            f"both brakes on: pivots about wheel {i} while wheel {j} rolls on at "
                            f"{v_j:+.3f} m/s ({loss:+.2f} m/s^2)")
            if pushing and pattern == 0 and not spinning:
                # both off: a healthy robot rolls straight; pivoting about a wheel = its brake grips
                for i, v_i, v_j in ((1, v1, v2), (2, v2, v1)):
                    if abs(v_j) > p.v_move and abs(v_i) < p.v_rest + p.pivot_ratio * abs(v_j):
                        found[_B1_ON if i == 1 else _B2_ON] = (
                            f"both brakes off: pivots about wheel {i} ({v_i:+.3f} m/s, the other "
                            f"{v_j:+.3f} m/s)")
            # a stall counts only with one brake held off throughout: the sliding law's brake
            # switching every step, with engage and release delays, may keep both gripping
            if pushing and pattern in (0, 1, 2) and at_rest:
                found["stall"] = (pattern, f"drive {lo:+.2f}..{hi:+.2f} N, brakes "
                                           f"{'/'.join(_PATTERN_NAMES[q] for q in sorted(patterns))}: "
                                           f"at rest (u {u:+.4f} m/s, omega {om:+.4f} rad/s)")
            # the drive pushing against the motion (on average: the PD's sign may flip on noise)
            against = pushing and sign * u < 0.0 and abs(mean) >= p.F_against
            speeding = direction_of(u) * a           # >0: the speed grows
            if moving and against and -p.a_against < speeding < p.a_against:
                # a braked wheel that slides takes energy (mu_k N |v|) even with no drive: if
                # the speed still holds, a force along the motion acts (the drive is stuck);
                # a coasting pivot (the braked wheel at rest) loses nothing: the drive is off
                sliding = (pattern == 1 and abs(v1) > p.v_move or pattern == 2 and abs(v2) > p.v_move)
                code = _DRIVE_STUCK if sliding else _DRIVE_OFF
                found[code] = (f"drive {lo:+.2f}..{hi:+.2f} N (mean {mean:+.2f}) against the motion "
                               f"(u {u:+.3f} m/s{', a braked wheel sliding' if sliding else ''}): "
                               f"does not decelerate it ({speeding:+.2f} m/s^2)")
            # (only while both wheels move the way the robot does: a braked wheel's friction
            # opposes its own ground speed, so in a spin about a point between the wheels
            # (|b omega| > |u|) two unequal frictions push the centre either way)
            one_way = min(u * v1, u * v2, u * (u0 - b * om0), u * (u0 + b * om0)) > 0.0
            if moving and (idle or against) and one_way and speeding > p.a_stuck \
                    and _DRIVE_STUCK not in found:
                what = "zero" if idle else f"{lo:+.2f}..{hi:+.2f} N"
                found[_DRIVE_STUCK] = f"drive {what}: accelerates at {a:+.2f} m/s^2 (u {u:+.3f} m/s)"
            # a steady slide under one brake at a time: the force balances the friction; later,
            # a force no smaller with the robot slowing means the force does not reach the ground
            sliding_law = pushing and patterns <= {1, 2} and not spinning
            if sliding_law and sign * u > p.v_cruise and abs(a) < p.a_steady:
                self._cruise = (t, abs(mean))
            elif (sliding_law and self._cruise is not None and sign * u0 > p.v_move
                  and t - self._cruise[0] <= p.cruise_age + _EPS and along < -p.a_lost
                  and self._lost(t, sign, along)):
                found[_DRIVE_OFF] = (f"drive {lo:+.2f}..{hi:+.2f} N (recent least "
                                     f"{self._recent_force(t, sign):+.2f}, cruise "
                                     f"{self._cruise[1]:.2f} N at t={self._cruise[0]:.2f} s): slows at "
                                     f"{along:+.2f} m/s^2 (u {u:+.3f} m/s): the force does not act")
                found["lost"] = True
            if pushing and pattern in (1, 2) and moving:
                self._moved_since_stall.add(pattern)
            self._track_run(t, pattern if pushing else None)
        self._persist(t, found)
        if self.fault == _NONE or self._revisable:
            self._stall_rule(t, found.get("stall"))

    def _lost(self, t, sign, along):
        """Slowing at ``along`` under a force more than both brakes' friction: the drive is lost.

        At the cruise the force F_c balanced one braked wheel's friction. Both wheels gripping
        (the other brake stuck on, or brake delays) take at most 2 F_c, so a healthy drive
        pushing with F_r > 2 F_c throughout the last ``accel_span`` speeds the robot up;
        slowing down means the force does not reach the ground.
        """
        p = self.params
        F_r, F_c = self._recent_force(t, sign), self._cruise[1]
        return F_r >= max(F_c + p.F_rise, 2.0 * F_c + p.F_margin) and along < -p.a_lost

    def _recent_force(self, t, sign):
        """Smallest drive command along ``sign`` over the last ``accel_span`` [N]."""
        least = math.inf
        for tk, F, _ in reversed(self._commands):
            if tk < t - self.params.accel_span - _EPS:
                break
            least = min(least, sign * F)
        return least

    def _free_acceleration(self, F, u):
        """Least acceleration a drive command |F| gives the heaviest robot with both wheels free."""
        p = self.params
        if p.v_noload > 0.0:
            F = min(F, max(0.0, p.F_max * (1.0 - abs(u) / p.v_noload)))
        return max(0.0, F / p.m_max - 2.0 * p.c_roll_max * p.g / 3.0)

    def _track_run(self, t, pattern):
        """Start of the current run of one brake pattern under a drive command."""
        if pattern != self._run_pattern:
            self._run_pattern, self._run_start = pattern, t

    def _persist(self, t, found):
        p = self.params
        for code in (_B1_OFF, _B2_OFF, _B1_ON, _B2_ON, _DRIVE_OFF, _DRIVE_STUCK):
            if code in found:
                since = self._since.setdefault(code, t)
                need = p.lost_persist if code == _DRIVE_OFF and "lost" in found else p.persist
                if t - since >= need - _EPS:
                    self._conclude(code, t, found[code])
                    return
            else:
                self._since.pop(code, None)

    def _stall_rule(self, t, stall):
        """At rest under a drive command: drive off, or with one brake on the other stuck on."""
        p = self.params
        if stall is None:
            self._since.pop("stall", None)
        else:
            pattern, text = stall
            since = self._since.setdefault("stall", t)
            if t - since < p.stall_persist - _EPS:
                return
            if self._stall is None:
                self._stall = t
                self._stall_patterns = set()
                self._moved_since_stall = set()
            run = self._run_pattern
            if run is not None and t - self._run_start >= p.settle + p.window - _EPS:
                self._stall_patterns.add(run)
            if 0 in self._stall_patterns or self._stall_patterns >= {1, 2}:
                # a single stuck brake would let the robot pivot about it: the drive is dead
                self._conclude(_DRIVE_OFF, t, text + "; a single stuck brake cannot hold it")
                return
            self.suspects = (_DRIVE_OFF,) + tuple(_B2_ON if q == 1 else _B1_ON
                                                  for q in sorted(self._stall_patterns))
            self._stall_text = text
        if self._stall is None:
            return
        # resolve an ambiguous stall: with brake j commanded (i off) the drive is dead or
        # brake i stuck on; the drive moving the robot with brake i alone clears the drive
        for pat in self._moved_since_stall:
            if pat not in self._stall_patterns and self._stall_patterns:
                self._conclude(_B1_ON if pat == 1 else _B2_ON, t,
                               self._stall_text + f"; moves with brake {pat} alone")
                return
        if t - self._stall >= p.resolve_time - _EPS:
            if not self._revisable:
                self._conclude(_DRIVE_OFF, t, self._stall_text + f"; unresolved for {p.resolve_time:g} s",
                               revisable=True)

    def _conclude(self, code, t, text, revisable=False):
        if self._revisable and code not in self.suspects:
            return      # after an unresolved stall only the stuck brake it suspected may follow
        self._revisable = revisable
        self.fault = code
        self.fault_time = t
        self.evidence = text
        if not revisable:
            self.suspects = ()


def direction_of(v):
    """+1 for v >= 0, else -1."""
    return 1.0 if v >= 0.0 else -1.0
