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


from .monitor_rules import Observation, direction_of, rule_table, step_rules
from .monitor_stall import StallRule
from .monitor_verdict import Persistence, Verdict
from .monitor_windows import EPS, CommandWindow, PoseWindow, RateHistory
from .params import MonitorParams

__all__ = ["FaultMonitor", "MonitorParams", "direction_of"]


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
        self._commands.push(t, float(F_d), (1 if brake_1 else 0) | (2 if brake_2 else 0))  # brake pattern
        self._poses.add(t, x, y, theta)
        pose = (x, y, theta)
        if pose != self._last_pose:
            self._last_pose, self._new_since = pose, t
        elif t - self._new_since < self.params.hold_rest - EPS:
            return verdict.fault            # a held frame: no new evidence (yet)
        rates = self._poses.rates()
        if rates is None:
            return verdict.fault
        self.u, self.omega = u, omega = rates
        self.estimate_ready = True
        if not self._rates.push(t, u, omega):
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
            rules = self._table[obs.pattern, obs.pushing, obs.idle, obs.quiet]     # obs.key
            if rules:
                t0, u0, omega0 = self._rates.oldest
                obs.see(t, self.u, self.omega, t0, u0, omega0)
                for rule in rules:
                    rule.check(obs, found)
            self._stall.observe(t, obs)
        verdict = self._verdict
        self._persistence.update(t, found, verdict)
        if verdict.open:
            self._stall.update(t, found.get("stall"), verdict)
