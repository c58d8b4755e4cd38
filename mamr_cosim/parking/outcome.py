"""How a parking run ended: one :class:`Outcome`, built by one observer (:class:`OutcomeRecorder`).

The summary a run folder keeps (``summary.json``), the command line's ``--json`` line and a
sweep's row (:meth:`Outcome.as_row`) are views of the same outcome.  This is where the
robot's variables are read by name (the plant's pose, the controller's ``parked``, ``phase``,
brakes and fault): the co-simulation core below knows none of them.
"""

import math
from dataclasses import dataclass, field
from operator import itemgetter

from ..cosim.execution import Observer
from ..model import Phase, wrap_angle
from ..model.params import FAULTS

__all__ = ["ROW_COLUMNS", "Outcome", "OutcomeRecorder"]

#: the columns of a sweep row that :meth:`Outcome.as_row` fills, in order
ROW_COLUMNS = ("parked", "position_error", "heading_error_deg", "time_to_park", "final_x", "final_y",
               "final_deg", "sim_time", "brake_switches", "phases", "stopped_by", "fault", "fault_time")
#: decimals of the summary's times [s]: far below any step, so k * step reads as it was meant
TIME_DIGITS = 9


@dataclass
class Outcome:
    """One run's outcome: final pose and errors, time to park, phases, brakes, the fault concluded.

    Attributes
    ----------
    run : str
        The manoeuvre's name.
    start, target : list
        Its start pose and final waypoint ``[x, y, deg]``.
    final_pose : list
        ``[x, y, deg]`` of the plant at the last row.
    position_error : float
        Distance of the final position from the target [m].
    heading_error_deg : float
        Final heading minus the target's, wrapped [deg].
    parked : bool
        The controller declared the robot parked.
    time_to_park : float or None
        When it did [s].
    sim_time : float
        Time of the last row [s].
    wall_time : float
        Seconds the run took.
    phases : list of str
        The controller's phases in the order they were entered (``INIT`` left out).
    brake_switches : int
        Rows where the commanded brakes changed.
    stopped_by : str
        Why the run ended.
    fault : str
        The fault the controller concluded (``"none"``).
    fault_time : float or None
        When it concluded it [s] (None when none).
    csv : str or None
        The ``trajectory.csv`` written as the run went.
    units : dict
        Unit name -> what produced its results.
    model_hash : str
        Hash of the plant's model code.
    fault_code : int
        The concluded fault as the controller's code (0: none); not in the summary.
    extra : dict
        What the run adds to the summary after these (``system``, ``link``, ``error``, ...).
    """

    run: str
    start: list
    target: list
    final_pose: list
    position_error: float
    heading_error_deg: float
    parked: bool
    time_to_park: float
    sim_time: float
    wall_time: float
    phases: list
    brake_switches: int
    stopped_by: str
    fault: str
    fault_time: float
    csv: str
    units: dict
    model_hash: str
    fault_code: int = 0
    extra: dict = field(default_factory=dict)

    _SUMMARY = ("run", "start", "target", "final_pose", "position_error", "heading_error_deg", "parked",
                "time_to_park", "sim_time", "wall_time", "phases", "brake_switches", "stopped_by", "fault",
                "fault_time", "csv", "units", "model_hash")

    def as_summary(self):
        """The run summary (``summary.json``, ``run --json``): the fields in order, then :attr:`extra`.

        Times on the communication grid (``time_to_park``, ``sim_time``, ``fault_time``) are
        rounded to :data:`TIME_DIGITS` decimals, as a person reads them (``10.04``, not
        ``10.040000000000001``); :meth:`as_row` keeps them as computed.

        Returns
        -------
        dict
        """
        out = {k: getattr(self, k) for k in self._SUMMARY}
        for k in ("time_to_park", "sim_time", "fault_time"):
            if isinstance(out[k], float):
                out[k] = round(out[k], TIME_DIGITS)
        out.update(self.extra)
        return out

    def as_row(self):
        """The outcome columns of a sweep row (:data:`ROW_COLUMNS`; None written as ``""``).

        Returns
        -------
        dict
        """
        fx, fy, fdeg = self.final_pose
        return {"parked": self.parked, "position_error": self.position_error,
                "heading_error_deg": self.heading_error_deg,
                "time_to_park": self.time_to_park if self.time_to_park is not None else "",
                "final_x": fx, "final_y": fy, "final_deg": fdeg, "sim_time": self.sim_time,
                "brake_switches": self.brake_switches, "phases": ">".join(self.phases),
                "stopped_by": self.stopped_by, "fault": self.fault,
                "fault_time": self.fault_time if self.fault_time is not None else ""}


def _index(columns, name):
    return columns.index(name) - 1 if name in columns else None


class OutcomeRecorder(Observer):
    """Builds the :class:`Outcome` of one manoeuvre as the execution steps it.

    It reads the plant's ``x``, ``y``, ``theta`` and the controller's ``parked``, ``phase``,
    ``brake_1``, ``brake_2``, ``fault`` and ``fault_time`` at every row.  A controller
    without ``parked`` or ``phase`` (a command schedule) never parks and has no phases.

    Parameters
    ----------
    manoeuvre : Manoeuvre
        The run's manoeuvre (its name, start and target).
    """

    def __init__(self, manoeuvre):
        self.manoeuvre = manoeuvre

    def started(self, execution):
        """Find the columns and take the first row.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        cols = execution.columns
        self._pose = [_index(cols, f"plant.{n}") for n in ("x", "y", "theta")]
        self._i_parked = _index(cols, "controller.parked")
        self._i_phase = _index(cols, "controller.phase")
        self._i_brakes = (_index(cols, "controller.brake_1"), _index(cols, "controller.brake_2"))
        self._i_fault = (_index(cols, "controller.fault"), _index(cols, "controller.fault_time"))
        self.time_to_park = None
        self.phases = []
        self.switches = 0
        self._phase = None
        self._brakes = None
        kept = (*self._pose, *self._i_fault)
        if None in kept:
            self._kept = lambda v: [v[i] if i is not None else None for i in kept]
        else:
            self._kept = itemgetter(*kept)
        self._take(execution)

    def stepped(self, execution):
        """Take the row of the point the step ended at.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        self._take(execution)

    def _take(self, execution):
        v = execution.values
        t = execution.time
        if self._i_parked is not None and self.time_to_park is None and v[self._i_parked]:
            self.time_to_park = t
        if self._i_phase is not None:
            code = int(v[self._i_phase])
            if code != self._phase:
                self._phase = code
                name = Phase(code).name
                if name != "INIT" and (not self.phases or self.phases[-1] != name):
                    self.phases.append(name)
        i1, i2 = self._i_brakes
        brakes = (bool(v[i1]), bool(v[i2])) if i1 is not None and i2 is not None else None
        if self._brakes is not None and brakes != self._brakes:
            self.switches += 1
        self._brakes = brakes
        # the last row, kept as values (the execution's table is overwritten in place)
        self._last = (t, *self._kept(v))

    def outcome(self, result, wall_time):
        """The :class:`Outcome` of the rows seen, with ``result``'s stop reason, record and metadata.

        Parameters
        ----------
        result : RunResult
            What the execution returned (or the partial result of a failed run).
        wall_time : float
            Seconds the run took.

        Returns
        -------
        Outcome

        Raises
        ------
        KeyError
            When the plant's pose is not recorded.
        """
        t, x, y, th, code, fault_time = self._last
        if x is None or y is None or th is None:
            raise KeyError("plant.x")
        man = self.manoeuvre
        xf, yf, degf = man.target
        code = int(code or 0)
        meta = result.metadata
        return Outcome(
            run=man.name, start=list(man.start), target=list(man.target), final_pose=[x, y, math.degrees(th)],
            position_error=math.hypot(x - xf, y - yf),
            heading_error_deg=math.degrees(wrap_angle(th - math.radians(degf))),
            parked=self.time_to_park is not None, time_to_park=self.time_to_park, sim_time=t,
            wall_time=wall_time, phases=list(self.phases), brake_switches=self.switches,
            stopped_by=result.stopped_by, fault=FAULTS[code] if 0 <= code < len(FAULTS) else str(code),
            fault_time=fault_time if code else None, csv=str(result.csv_path) if result.csv_path else None,
            units=meta, model_hash=meta.get("plant", {}).get("model_hash", ""), fault_code=code)
