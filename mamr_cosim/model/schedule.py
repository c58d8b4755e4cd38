"""Open-loop command schedules for identification runs (standard library only).

A :class:`CommandSchedule` is a list of parts, each holding the drive-force command and
both brakes constant for its duration.  A controller unit that plays one
(:class:`mamr_cosim.identify.ScheduleControllerUnit`) samples :meth:`CommandSchedule.command_at`
at every communication point, so the plant sees it as the master applies any command:
held over each communication step.  :func:`identify_schedule` is the named schedule
``identify``: every part excites some of the plant parameters (docs/calibration.md).
"""

import csv
import math
from dataclasses import dataclass

from .params import ParameterError


@dataclass(frozen=True)
class SchedulePart:
    """One piece of a schedule: commands held constant for ``duration`` seconds.

    Parameters
    ----------
    duration : float
        How long the part lasts [s] (positive).
    F_d : float
        Drive-force command [N].
    brake_1, brake_2 : bool
        Brake 1 (left) and Brake 2 (right) on.
    label : str, optional
        What the part is for (recorded as the ``part`` output's meaning in the docs).
    """

    duration: float
    F_d: float
    brake_1: bool
    brake_2: bool
    label: str = ""

    def __post_init__(self):
        for name in ("duration", "F_d"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ParameterError(f"schedule part {name} must be a finite number (got {v!r})")
        if not self.duration > 0:
            raise ParameterError(f"schedule part duration must be positive (got {self.duration!r})")


class CommandSchedule:
    """A piecewise-constant command history.

    Parameters
    ----------
    parts : sequence of SchedulePart or of tuples
        ``(duration, F_d, brake_1, brake_2[, label])`` in the order they are played.
    name : str, optional
        Name of the schedule.

    Notes
    -----
    Before the first part and after the last the command is the safe state: no force,
    both brakes on.
    """

    def __init__(self, parts, name="schedule"):
        self.name = name
        self.parts = tuple(p if isinstance(p, SchedulePart) else SchedulePart(*p) for p in parts)
        if not self.parts:
            raise ParameterError("a command schedule needs at least one part")
        self.starts = []
        t = 0.0
        for p in self.parts:
            self.starts.append(t)
            t += p.duration
        self.duration = t

    def index_at(self, t):
        """Index of the part in force at time ``t`` (-1 before the start, len(parts) after the end).

        Parameters
        ----------
        t : float
            Time from the start of the schedule [s].

        Returns
        -------
        int
        """
        # a part starts at its start time; the 1e-9 s allowance absorbs the rounding of k * h
        t = t + 1e-9
        if t < 0.0:
            return -1
        if t >= self.duration:
            return len(self.parts)
        lo, hi = 0, len(self.parts) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self.starts[mid] <= t:
                lo = mid
            else:
                hi = mid - 1
        return lo

    def command_at(self, t):
        """(F_d, brake_1, brake_2) at time ``t``; the safe state outside the schedule.

        Parameters
        ----------
        t : float
            Time from the start of the schedule [s].

        Returns
        -------
        tuple
            ``(float, bool, bool)``.
        """
        i = self.index_at(t)
        if i < 0 or i >= len(self.parts):
            return 0.0, True, True
        p = self.parts[i]
        return float(p.F_d), bool(p.brake_1), bool(p.brake_2)

    def to_csv(self, path):
        """Write the schedule as CSV: ``time,F_d,brake_1,brake_2``, one row per part.

        Each row holds from its ``time`` until the next row's; the last row is the end
        (the safe state: no force, both brakes on).

        Parameters
        ----------
        path : str or Path
        """
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for t, p in zip(self.starts, self.parts, strict=False):
                w.writerow((repr(float(t)), repr(float(p.F_d)), int(p.brake_1), int(p.brake_2)))
            w.writerow((repr(float(self.duration)), "0.0", 1, 1))

    @classmethod
    def from_csv(cls, path, name=None):
        """Read a schedule written by :meth:`to_csv` (or any CSV with its columns).

        Parameters
        ----------
        path : str or Path
            CSV with the header ``time,F_d,brake_1,brake_2`` (extra columns ignored); times
            increasing from 0, the last row the end.
        name : str, optional
            Name of the schedule (default: the file name).

        Returns
        -------
        CommandSchedule

        Raises
        ------
        ParameterError
            For a missing column, an unreadable value or times that do not increase.
        """
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        missing = [c for c in CSV_COLUMNS if rows and c not in rows[0]]
        if not rows or missing:
            raise ParameterError(f"schedule file {path}: needs the columns {','.join(CSV_COLUMNS)} "
                                 f"and at least two rows")
        try:
            values = [(float(r["time"]), float(r["F_d"]), _flag(r["brake_1"]), _flag(r["brake_2"]))
                      for r in rows]
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"schedule file {path}: {exc}") from None
        if len(values) < 2 or abs(values[0][0]) > 1e-12:
            raise ParameterError(f"schedule file {path}: the first row must be at time 0 and a "
                                 f"last row must give the end")
        parts = []
        for (t, F, b1, b2), (t_next, *_) in zip(values, values[1:], strict=False):
            if not t_next > t:
                raise ParameterError(f"schedule file {path}: times must increase (row at {t_next!r} s)")
            parts.append(SchedulePart(t_next - t, F, b1, b2))
        return cls(parts, name if name is not None else str(path).replace("\\", "/").rsplit("/", 1)[-1])


#: the columns of a schedule CSV file
CSV_COLUMNS = ("time", "F_d", "brake_1", "brake_2")


def _flag(text):
    """A brake column's value (0/1, true/false) as a bool."""
    t = str(text).strip().lower()
    if t in ("1", "true", "1.0"):
        return True
    if t in ("0", "false", "0.0"):
        return False
    raise ValueError(f"brake value must be 0 or 1 (got {text!r})")


def _ramp(parts, F_from, F_to, duration, brake_1, brake_2, label, dt=0.01):
    """Append a staircase from ``F_from`` to ``F_to`` in steps of ``dt`` seconds."""
    n = max(1, round(duration / dt))
    for i in range(n):
        parts.append(SchedulePart(duration / n, F_from + (F_to - F_from) * i / max(1, n - 1),
                                  brake_1, brake_2, label))


def identify_schedule(F_max=15.0):
    """The ``identify`` schedule: pivots, straight runs, creeps, hard stops, coasts, break-aways (~30 s).

    Parameters
    ----------
    F_max : float, optional
        Largest force the schedule commands [N] (the break-away ramps end here).

    Returns
    -------
    CommandSchedule
        Parts labelled by what they reveal (docs/calibration.md has the table).

    Notes
    -----
    Forces are chosen for a robot near the defaults (m = 3 kg, mu_k ~ 0.5..0.8): a pivot
    at 4 N stays stuck on the pivot wheel, the ramps to ``F_max`` break it loose from rest
    when mu_s N (1 + m b^2 / (I + m alpha^2)) < F_max, the straight runs stay below 1.4 m/s.
    Every motion is followed by its mirror image, so the robot ends near where it began.
    """
    S = SchedulePart
    parts = [S(0.5, 0.0, True, True, "hold")]
    # pivots about each braked wheel, forward and backward, at two forces:
    # yaw acceleration b F / I^(p) -> I (with m, alpha); the 7 N pivots spin fast enough to
    # break the pivot wheel loose -> mu_s, then mu_k of the sliding wheel
    for b1, b2, tag in ((True, False, "pivot brake 1"), (False, True, "pivot brake 2")):
        for F in (4.0, 7.0):
            parts += [S(0.6, F, b1, b2, f"{tag} +{F:g} N"), S(0.6, 0.0, True, True, "hard stop (rotation)"),
                      S(0.6, -F, b1, b2, f"{tag} -{F:g} N"), S(0.6, 0.0, True, True, "hard stop (rotation)")]
    # straight runs at several forces, each ended by a hard stop with both brakes:
    # acceleration F / m -> m (and the motor's lag and speed limit); the stop 2 mu_k g / 3 -> mu_k
    # of both wheels (their difference turns the robot), and the brake engage delay
    for F in (3.0, 5.0, 8.0):
        stop = S(0.6, 0.0, True, True, "hard stop (straight)")
        parts += [S(0.5, F, False, False, f"straight +{F:g} N"), stop,
                  S(0.5, -F, False, False, f"straight -{F:g} N"), stop]
    # creep: a slow ramp from below the dead zone, brakes off; the robot starts to move when the
    # command reaches F_deadzone
    for sign in (1.0, -1.0):
        _ramp(parts, sign * 0.5, sign * 3.0, 1.0, False, False, f"creep ramp {'+' if sign > 0 else '-'}")
        parts.append(SchedulePart(0.6, 0.0, True, True, "hard stop (straight)"))
    # a push, a coast with no force and no brake (rolling resistance), a hard stop
    parts += [S(0.4, 6.0, False, False, "push"), S(1.0, 0.0, False, False, "coast"),
              S(0.8, 0.0, True, True, "hard stop (straight)"),
              S(0.4, -6.0, False, False, "push"), S(1.0, 0.0, False, False, "coast"),
              S(0.8, 0.0, True, True, "hard stop (straight)")]
    # break-away: a fast ramp on one brake until the pivot wheel slips (mu_s), then the
    # sliding pivot and the hard stop (mu_k of that wheel)
    for b1, b2, tag in ((True, False, "break-away brake 1"), (False, True, "break-away brake 2")):
        for sign in (1.0, -1.0):
            _ramp(parts, sign * 8.0, sign * F_max, 0.35, b1, b2, f"{tag} {'+' if sign > 0 else '-'}")
            parts.append(S(0.8, 0.0, True, True, "hard stop (rotation)"))
    parts.append(S(0.5, 0.0, True, True, "hold"))
    return CommandSchedule(parts, "identify")


#: named schedules: name -> function returning the CommandSchedule
SCHEDULES = {"identify": identify_schedule}
