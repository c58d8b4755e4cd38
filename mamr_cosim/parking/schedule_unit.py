"""Identification runs: a command schedule in the controller slot (``mamr-cosim identify``).

:class:`ScheduleControllerUnit` plays a :class:`~mamr_cosim.model.schedule.CommandSchedule`
open loop: it has the controller's inputs (the pose, not used) and its commands, so it runs
through the normal path (master, run folder, any plant unit: FMU, model, or the robot
behind the HIL adapter).  Its ``done`` output turns true once the schedule has played; the
run's stop condition :data:`SCHEDULE_DONE` ends the run there (it does not claim to park).
"""

from ..cosim.units import Unit, Variable, input_positions
from ..errors import ConfigError
from ..model import ParameterError
from ..model.params import WAYPOINTS
from ..model.schedule import SCHEDULES

__all__ = ["SCHEDULE_DONE", "SCHEDULE_PLAYED", "ScheduleControllerUnit", "get_schedule", "is_schedule",
           "load_schedule_file", "schedule_system"]

#: the stop condition of a schedule run: the schedule in the controller slot has played
SCHEDULE_DONE = "controller.done"
#: the stop reason of a run that played its schedule to the end
SCHEDULE_PLAYED = "schedule played"


def is_schedule(name):
    """True when ``name`` is a named command schedule (e.g. ``identify``).

    Parameters
    ----------
    name : str or None

    Returns
    -------
    bool
    """
    return name in SCHEDULES


def get_schedule(name, **options):
    """The named schedule (see :data:`mamr_cosim.model.schedule.SCHEDULES`).

    Parameters
    ----------
    name : str
        Schedule name.
    **options
        Passed to the schedule's function (e.g. ``F_max``).

    Returns
    -------
    CommandSchedule
    """
    try:
        return SCHEDULES[name](**options)
    except KeyError:
        raise ConfigError(f"unknown command schedule '{name}'; known: {', '.join(SCHEDULES)}") from None
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def load_schedule_file(path):
    """A schedule CSV file (``time,F_d,brake_1,brake_2``, e.g. from ``mamr-cosim optimal``) to play.

    Parameters
    ----------
    path : str or Path
        The file (``run --controller schedule:FILE`` names it).

    Returns
    -------
    CommandSchedule

    Raises
    ------
    ConfigError
        One line, when the file cannot be read or is not a schedule.
    """
    from ..model.schedule import CommandSchedule

    try:
        return CommandSchedule.from_csv(path)
    except OSError as exc:
        raise ConfigError(f"schedule file {path}: {exc.strerror or exc}") from None
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


class ScheduleControllerUnit(Unit):
    """A command schedule as the controller unit.

    Parameters
    ----------
    schedule : CommandSchedule
        What to play; time 0 of the schedule is the run's start time.
    name : str, optional
        Instance name (default ``"controller"``).
    """

    can_reset = True
    _VARIABLES = (
        Variable(WAYPOINTS.name, "String", "parameter", "",
                 "ignored (the schedule does not steer to a target)"),
        Variable("x", "Real", "input", "m"), Variable("y", "Real", "input", "m"),
        Variable("theta", "Real", "input", "rad"),
        Variable("F_d", "Real", "output", "N", "drive-force command"),
        Variable("brake_1", "Boolean", "output", "", "Brake 1 (left) on"),
        Variable("brake_2", "Boolean", "output", "", "Brake 2 (right) on"),
        Variable("part", "Integer", "output", "", "index of the schedule part played (-1 before, n after)"),
        Variable("done", "Boolean", "output", "", "the schedule has played to its end"),
    )

    def __init__(self, schedule, name="controller"):
        self.schedule = schedule
        self.name = name
        self._t0 = 0.0
        self._reset()

    def _reset(self):
        self._cmd = (0.0, True, True)
        self._part = -1
        self._done = False

    def start(self, start_time, parameters):
        """Begin the schedule at ``start_time``.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s] (time 0 of the schedule).
        parameters : dict
            Only ``waypoints`` (ignored) is accepted.

        Raises
        ------
        ConfigError
            For any other parameter name.
        """
        for k in parameters:
            if k != WAYPOINTS.name:
                raise ConfigError(f"unit '{self.name}' has no parameter named '{k}'")
        self._t0 = float(start_time)
        self._reset()

    def reset(self, start_time, parameters):
        """Play the schedule again from ``start_time``.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            As in :meth:`start`.
        """
        self.start(start_time, parameters)

    def variables(self):
        """The controller's inputs and outputs (and ``part``), by name.

        Returns
        -------
        dict of str to Variable
        """
        return {v.name: v for v in self._VARIABLES}

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names among ``x``, ``y``, ``theta`` (read and ignored).
        outputs : sequence of str
            Names among ``F_d``, ``brake_1``, ``brake_2``, ``part``, ``done``.
        """
        self.check_names(inputs, "input")
        self.check_names(outputs, "output")
        super().bind(inputs, outputs)
        self._slots = input_positions(inputs, ("x", "y", "theta"))
        getters = {"F_d": lambda: self._cmd[0], "brake_1": lambda: int(self._cmd[1]),
                   "brake_2": lambda: int(self._cmd[2]),
                   "part": lambda: self._part, "done": lambda: int(self._done)}
        self._getters = [getters[n] for n in outputs]

    def set_inputs(self, values):
        """Take the pose (not used: the schedule is open loop).

        Parameters
        ----------
        values : sequence of float
        """

    def do_step(self, t, h):
        """Set the command for [t, t + h) from the schedule.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step [s].
        """
        s = self.schedule
        rel = t - self._t0
        self._cmd = s.command_at(rel)
        self._part = s.index_at(rel)
        self._done = rel + h >= s.duration - 1e-9

    def get_outputs(self):
        """Values of the bound outputs, in the order given to :meth:`bind`.

        Returns
        -------
        list
        """
        return [g() for g in self._getters]

    def metadata(self):
        """What produced the commands: the schedule's name, parts and duration.

        Returns
        -------
        dict
        """
        return {"kind": "command schedule", "schedule": self.schedule.name, "parts": len(self.schedule.parts),
                "duration": self.schedule.duration}


def schedule_system(system, schedule):
    """``system`` set up to play ``schedule`` in its controller slot: (system, manipulators).

    The run has no ``parked`` to stop on: it ends when the schedule has played (the
    manipulator's stop reason :data:`SCHEDULE_PLAYED`), or at the system's stop time if sooner.

    Parameters
    ----------
    system : SystemDescription
    schedule : CommandSchedule

    Returns
    -------
    tuple
        The system (no stop condition, stop time at most the schedule's end) and the list of
        manipulators to run it with.
    """
    from ..cosim.manipulators import StopWhen

    system = system.replace(stop_when=None, stop_time=min(system.stop_time, schedule.duration + system.step))
    return system, [StopWhen(SCHEDULE_DONE, SCHEDULE_PLAYED)]
