"""The fault monitor's rules on what one step shows: each compares the motion with what the
commanded pattern makes a healthy robot do (docs/faults.md gives the physics of each).

An :class:`Observation` is what one step shows: the rate estimates now and one
acceleration span ago, and the statistics of the commands over the window. Each rule's
``check(obs, found)`` adds its evidence to ``found`` (fault code -> text; ``"stall"`` ->
``(pattern, text)``); the monitor then asks that the evidence persist
(:class:`~mamr_cosim.model.monitor_verdict.Persistence`).
"""

from .params import Fault

NONE, B1_OFF, B2_OFF, B1_ON, B2_ON, DRIVE_OFF, DRIVE_STUCK = (int(f) for f in Fault)
PATTERN_NAMES = {0: "both off", 1: "1 on", 2: "2 on", 3: "both on"}
#: rounding allowance on times compared with window lengths [s]
_EPS = 1e-9


def direction_of(v):
    """+1 for v >= 0, else -1."""
    return 1.0 if v >= 0.0 else -1.0


class Observation:
    """What one step shows: the commands over the window, what they mean, and the motion.

    Built from the commands alone (:attr:`key` says which rules can judge them); :meth:`see`
    adds the motion, only when a rule will look at it.

    Parameters
    ----------
    p : MonitorParams
        Geometry and thresholds.
    commands : CommandWindow
        The commands over the window (their statistics; the lost-drive rule reads the recent ones).
    mean : float, optional
        The mean drive command, if known already (else the window's, when needed).

    Attributes
    ----------
    pattern, patterns : int or None, frozenset
        The brake pattern held throughout (None: it changed) and the set of those held.
    lo, hi, small, mean : float
        Least, largest and least magnitude of the drive commands and their mean [N] (the mean
        None when a command was inside the driving threshold: then no rule needs it).
    pushing, idle, quiet : bool
        Every command and the mean at least ``F_deadzone + F_margin`` (driving); every one
        inside the dead zone; every one below the driving threshold.
    """

    __slots__ = ("p", "commands", "pattern", "patterns", "lo", "hi", "small", "mean", "on", "pushing",
                 "idle", "quiet", "sign", "t", "t0", "u", "om", "u0", "om0", "v1", "v2", "at_rest",
                 "moving", "a", "along", "straight", "spinning")

    def __init__(self, p, commands, mean=None):
        # read back through self: the fields are typed in the compiled build, the arguments not
        self.p, self.commands = p, commands
        stats = self.commands.statistics()
        self.pattern, self.patterns, self.lo, self.hi, self.small = stats
        lo, hi, small = stats[2:]
        self.on = on = self.p.F_deadzone + self.p.F_margin
        # above the dead zone throughout and on average (the PD's noisy sign may flip)
        if small >= on:
            mean = self.commands.mean() if mean is None else mean
            self.pushing = abs(mean) >= on
        else:
            self.pushing = False
        self.mean = mean
        self.sign = 1.0 if mean is not None and mean >= 0.0 else -1.0
        peak = max(abs(lo), abs(hi))
        self.idle = peak < self.p.F_deadzone
        self.quiet = peak < on

    @property
    def key(self):
        """``(pattern, pushing, idle, quiet)``: what decides which rules judge the step."""
        return self.pattern, self.pushing, self.idle, self.quiet

    def see(self, t, u, omega, t0, u0, omega0):
        """Add the motion: the rate estimates now and one acceleration span ago.

        Parameters
        ----------
        t, u, omega : float
            Time [s] and rate estimates now [m/s, rad/s].
        t0, u0, omega0 : float
            Time and rate estimates one acceleration span ago.

        Returns
        -------
        Observation
            Itself.
        """
        p = self.p
        b = p.b
        self.t, self.t0, self.u, self.om, self.u0, self.om0 = t, t0, u, omega, u0, omega0
        om, om0 = omega, omega0
        self.v1, self.v2 = v1, v2 = u - b * om, u + b * om
        self.at_rest = max(abs(u), abs(b * om), abs(u0), abs(b * om0)) < p.v_rest
        self.moving = abs(u) > p.v_move or abs(b * om) > p.v_move
        # forward acceleration the forces give: the measured one less the gyroscopic term
        # -alpha omega^2 of a body whose axle has no lateral slip (in a pivot the stuck
        # wheel's contact force takes it up instead)
        a = (u - u0) / (t - t0)
        if min(abs(v1), abs(v2)) > p.v_rest + p.pivot_ratio * max(abs(v1), abs(v2)):
            a += p.alpha * 0.25 * (om + om0) ** 2
        self.a = a
        self.along = self.sign * a                 # acceleration along the command
        self.straight = abs(b * om) < p.straight_ratio * abs(u) and abs(om) < p.yaw_min
        self.spinning = max(abs(om), abs(om0)) > p.spin_max
        return self


def free_acceleration(p, F, u):
    """Least acceleration a drive command |F| gives the heaviest robot with both wheels free.

    Parameters
    ----------
    p : MonitorParams
        Thresholds (``m_max``, ``c_roll_max``, ``g``, the drive's ``F_max`` and ``v_noload``).
    F : float
        Magnitude of the drive command [N].
    u : float
        Forward speed [m/s].
    """
    if p.v_noload > 0.0:
        F = min(F, max(0.0, p.F_max * (1.0 - abs(u) / p.v_noload)))
    return max(0.0, F / p.m_max - 2.0 * p.c_roll_max * p.g / 3.0)


class Rule:
    """One rule of the monitor: its thresholds, and :meth:`check` adds what it sees.

    Parameters
    ----------
    params : MonitorParams
        Geometry and thresholds.
    """

    def __init__(self, params):
        self.params = params

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        """Whether the rule can judge a step with these commands (see :attr:`Observation.key`).

        Parameters
        ----------
        pattern : int or None
            The brake pattern held throughout (None: it changed).
        pushing, idle, quiet : bool
            As :class:`Observation`'s.
        """
        return True

    def check(self, obs, found):
        """Add this rule's evidence of one step to ``found``.

        Parameters
        ----------
        obs : Observation
            What the step shows.
        found : dict
            Evidence so far (fault code -> text), added to in place.
        """
        raise NotImplementedError


class IdleOneBrake(Rule):
    """One brake on, no drive, rolling straight: a sliding brake would slow the robot
    (>= mu_k g / 3 = 0.65 m/s^2) and yaw it toward its wheel; coasting on means no brake
    grips, braking straight means both do."""

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return idle and pattern in (1, 2)

    def check(self, obs, found):
        p, u = self.params, obs.u
        if not (obs.idle and obs.pattern in (1, 2) and not obs.spinning and abs(u) > p.v_move
                and obs.straight):
            return
        i, j, s_i = (1, 2, 1.0) if obs.pattern == 1 else (2, 1, -1.0)
        om = obs.om
        gain = s_i * direction_of(u) * (om - obs.om0)
        speeding = direction_of(u) * obs.a
        coast = 2.0 * p.c_roll_max * p.g / 3.0 + 0.5 * p.a_roll
        if gain < p.yaw_gain_min and speeding > -coast:
            found[B1_OFF if i == 1 else B2_OFF] = (
                f"brake {i} on, no drive: coasts straight (u {u:+.3f} m/s, omega {om:+.3f} rad/s, "
                f"{speeding:+.2f} m/s^2): no brake grips")
        elif speeding < -p.a_brake_idle:
            found[B1_ON if j == 1 else B2_ON] = (
                f"brake {i} on, no drive: brakes straight at {speeding:+.2f} m/s^2 (u {u:+.3f} m/s): "
                f"both wheels brake")


class DrivenOneBrake(Rule):
    """One brake on under a drive force: it holds its wheel (a pivot) or, sliding, yaws the
    robot toward it. Rolling straight means no brake grips (it speeds up) or both do (it
    lags the drive); pivoting about the other wheel means that brake grips."""

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return pushing and pattern in (1, 2)

    def check(self, obs, found):
        p = self.params
        if not (obs.pushing and obs.pattern in (1, 2) and not obs.spinning):
            return
        u, om, om0, along = obs.u, obs.om, obs.om0, obs.along
        if obs.pattern == 1:
            i, j, s_i, v_i, v_j = 1, 2, 1.0, obs.v1, obs.v2
        else:
            i, j, s_i, v_i, v_j = 2, 1, -1.0, obs.v2, obs.v1
        gain = s_i * direction_of(v_i) * (om - om0)
        if abs(u) > p.v_move and obs.straight and gain < p.yaw_gain_min:
            # rolling straight with one brake commanded is never healthy; with no brake
            # gripping the drive accelerates the robot at >= a_free, with both gripping
            # their friction takes most of the force
            a_free = free_acceleration(p, obs.small, u)
            lo, hi, t, t0 = obs.lo, obs.hi, obs.t, obs.t0
            if along > max(p.a_roll, 0.6 * a_free):
                found[B1_OFF if i == 1 else B2_OFF] = (
                    f"brake {i} on, drive {lo:+.2f}..{hi:+.2f} N: rolls straight (u {u:+.3f} m/s, "
                    f"omega {om:+.3f} rad/s, yaw gain {gain:+.3f} rad/s in {t - t0:.2f} s, "
                    f"{along:+.2f} m/s^2 along the drive, free rolling >= {a_free:.2f})")
            elif along < 0.4 * a_free - p.a_roll:
                found[B1_ON if j == 1 else B2_ON] = (
                    f"brake {i} on, drive {lo:+.2f}..{hi:+.2f} N: slides straight at {along:+.2f} "
                    f"m/s^2 along the drive (u {u:+.3f} m/s; free rolling >= {a_free:.2f}): "
                    f"both wheels brake")
        elif (abs(v_i) > p.v_move and abs(v_j) < p.v_rest + p.pivot_ratio * abs(v_i)
              and max(abs(om), abs(om0)) < p.pivot_spin_max):
            # pivots about the wheel whose brake is commanded off
            found[B1_ON if j == 1 else B2_ON] = (
                f"brake {i} on, {j} off: pivots about wheel {j} ({v_j:+.3f} m/s, wheel {i} "
                f"{v_i:+.3f} m/s)")


class BothBrakesOn(Rule):
    """Both brakes on, no drive force: a wheel whose brake grips cannot roll on; pivoting
    about one wheel while the other keeps its speed means that other brake is off."""

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return quiet and pattern == 3

    def check(self, obs, found):
        p = self.params
        if not (obs.pattern == 3 and not obs.spinning and max(abs(obs.lo), abs(obs.hi)) < obs.on):
            return
        b, u0, om0, dt = p.b, obs.u0, obs.om0, obs.t - obs.t0
        wheels = ((1, 2, obs.v1, obs.v2, u0 + b * om0), (2, 1, obs.v2, obs.v1, u0 - b * om0))
        for i, j, v_i, v_j, v_j0 in wheels:
            loss = direction_of(v_j) * (v_j - v_j0) / dt
            if (abs(v_j) > p.v_move and abs(v_i) < p.v_rest + p.pivot_ratio * abs(v_j)
                    and loss > -p.a_brake):
                found[B1_OFF if j == 1 else B2_OFF] = (
                    f"both brakes on: pivots about wheel {i} while wheel {j} rolls on at "
                    f"{v_j:+.3f} m/s ({loss:+.2f} m/s^2)")


class BothBrakesOff(Rule):
    """Both brakes off under a drive force: a healthy robot rolls straight; pivoting about a
    wheel means its brake grips."""

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return pushing and pattern == 0

    def check(self, obs, found):
        p = self.params
        if not (obs.pushing and obs.pattern == 0 and not obs.spinning):
            return
        for i, v_i, v_j in ((1, obs.v1, obs.v2), (2, obs.v2, obs.v1)):
            if abs(v_j) > p.v_move and abs(v_i) < p.v_rest + p.pivot_ratio * abs(v_j):
                found[B1_ON if i == 1 else B2_ON] = (
                    f"both brakes off: pivots about wheel {i} ({v_i:+.3f} m/s, the other "
                    f"{v_j:+.3f} m/s)")


class StallEvidence(Rule):
    """At rest under a drive force with one brake (or both) held off throughout: ``"stall"``.

    Only with one brake held off throughout: the sliding law's brake switching every step,
    with engage and release delays, may keep both gripping. What a stall means is
    :class:`~mamr_cosim.model.monitor_stall.StallRule`'s to conclude.
    """

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return pushing and pattern in (0, 1, 2)

    def check(self, obs, found):
        if obs.pushing and obs.pattern in (0, 1, 2) and obs.at_rest:
            names = "/".join([PATTERN_NAMES[q] for q in sorted(obs.patterns)])
            found["stall"] = (obs.pattern, f"drive {obs.lo:+.2f}..{obs.hi:+.2f} N, brakes {names}: "
                                           f"at rest (u {obs.u:+.4f} m/s, omega {obs.om:+.4f} rad/s)")


class AgainstTheMotion(Rule):
    """A drive force against the motion (on average: the PD's sign may flip on noise) that
    does not slow the robot: ``drive_stuck`` while a braked wheel slides (its friction alone
    would slow it, so a force along the motion acts), else ``drive_off`` (a coasting pivot
    loses nothing: the commanded force is not acting)."""

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return pushing

    def check(self, obs, found):
        p, u = self.params, obs.u
        speeding = direction_of(u) * obs.a            # >0: the speed grows
        if not (obs.moving and against(p, obs) and -p.a_against < speeding < p.a_against):
            return
        sliding = (obs.pattern == 1 and abs(obs.v1) > p.v_move or obs.pattern == 2 and abs(obs.v2) > p.v_move)
        code = DRIVE_STUCK if sliding else DRIVE_OFF
        found[code] = (f"drive {obs.lo:+.2f}..{obs.hi:+.2f} N (mean {obs.mean:+.2f}) against the motion "
                       f"(u {u:+.3f} m/s{', a braked wheel sliding' if sliding else ''}): "
                       f"does not decelerate it ({speeding:+.2f} m/s^2)")


def against(p, obs):
    """Whether the drive pushes against the motion with at least ``F_against`` on average.

    Parameters
    ----------
    p : MonitorParams
        Thresholds.
    obs : Observation
        What the step shows.
    """
    return obs.pushing and obs.sign * obs.u < 0.0 and abs(obs.mean) >= p.F_against


class UncommandedAcceleration(Rule):
    """The drive commanded zero (or against the motion) and the robot speeding up: friction
    only decelerates, so a force the controller did not command acts: ``drive_stuck``.

    Only while both wheels move the way the robot does: a braked wheel's friction opposes
    its own ground speed, so in a spin about a point between the wheels (|b omega| > |u|)
    two unequal frictions push the centre either way.
    """

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return idle or pushing

    def check(self, obs, found):
        p, u, b = self.params, obs.u, self.params.b
        if not (obs.moving and (obs.idle or against(p, obs))) or DRIVE_STUCK in found:
            return
        one_way = min(u * obs.v1, u * obs.v2, u * (obs.u0 - b * obs.om0), u * (obs.u0 + b * obs.om0)) > 0.0
        if one_way and direction_of(u) * obs.a > p.a_stuck:
            what = "zero" if obs.idle else f"{obs.lo:+.2f}..{obs.hi:+.2f} N"
            found[DRIVE_STUCK] = f"drive {what}: accelerates at {obs.a:+.2f} m/s^2 (u {u:+.3f} m/s)"


class LostDrive(Rule):
    """A steady slide under one brake at a time (a cruise): its force balances the friction;
    later, a force well above it with the robot slowing means the force does not reach the
    ground: ``drive_off`` (with ``found["lost"]``, which persists ``lost_persist``).

    Parameters
    ----------
    params : MonitorParams
        Geometry and thresholds.

    Attributes
    ----------
    cruise : tuple or None
        ``(t, |F_d|)`` of the last steady slide under the drive.
    """

    def __init__(self, params):
        super().__init__(params)
        self.cruise = None

    @staticmethod
    def judges(pattern, pushing, idle, quiet):
        return pushing

    def check(self, obs, found):
        p, u, along, sign = self.params, obs.u, obs.along, obs.sign
        if not (obs.pushing and obs.patterns <= {1, 2} and not obs.spinning):
            return
        if sign * u > p.v_cruise and abs(obs.a) < p.a_steady:
            self.cruise = (obs.t, abs(obs.mean))
        elif (self.cruise is not None and sign * obs.u0 > p.v_move
              and obs.t - self.cruise[0] <= p.cruise_age + _EPS and self.lost(obs)):
            t_c, F_c = self.cruise
            found[DRIVE_OFF] = (f"drive {obs.lo:+.2f}..{obs.hi:+.2f} N (recent least "
                                f"{self.recent_force(obs):+.2f}, cruise "
                                f"{F_c:.2f} N at t={t_c:.2f} s): slows at "
                                f"{along:+.2f} m/s^2 (u {u:+.3f} m/s): the force does not act")
            found["lost"] = True

    def recent_force(self, obs):
        """Smallest drive command along the mean's sign over the last ``accel_span`` [N].

        Parameters
        ----------
        obs : Observation
            What the step shows.
        """
        return obs.commands.recent_least(obs.t, obs.sign, self.params.accel_span)

    def lost(self, obs):
        """Slowing under a force more than both brakes' friction: the drive is lost.

        At the cruise the force F_c balanced one braked wheel's friction. Both wheels
        gripping (the other brake stuck on, or brake delays) take at most 2 F_c, so a healthy
        drive pushing with F_r > 2 F_c throughout the last ``accel_span`` speeds the robot
        up; slowing down means the force does not reach the ground.

        Parameters
        ----------
        obs : Observation
            What the step shows.
        """
        p = self.params
        F_r, F_c = self.recent_force(obs), self.cruise[1]
        return F_r >= max(F_c + p.F_rise, 2.0 * F_c + p.F_margin) and obs.along < -p.a_lost


def step_rules(params):
    """The rules on one step, in the order they add evidence (a later one may see an earlier one's).

    Parameters
    ----------
    params : MonitorParams
        Geometry and thresholds.
    """
    return (IdleOneBrake(params), DrivenOneBrake(params), BothBrakesOn(params), BothBrakesOff(params),
            StallEvidence(params), AgainstTheMotion(params), UncommandedAcceleration(params),
            LostDrive(params))


def rule_table(rules):
    """The rules that can judge each :attr:`Observation.key`, in their order.

    Parameters
    ----------
    rules : sequence of Rule
        As :func:`step_rules` gives them.

    Returns
    -------
    dict
        ``(pattern, pushing, idle, quiet)`` -> tuple of rules.
    """
    flags = (False, True)
    keys = [(pattern, pushing, idle, quiet) for pattern in (None, 0, 1, 2, 3)
            for pushing in flags for idle in flags for quiet in flags]
    return {key: tuple(r for r in rules if r.judges(*key)) for key in keys}
