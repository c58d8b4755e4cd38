""""What if from here": run a system step by step, save a point, branch from it.

A save point holds every unit's whole FMU state (serialised with
fmi2GetFMUstate/fmi2SerializeFMUstate, so it is plain bytes) and the
master's table of outputs.  A branch restores it and runs on, optionally
with other tunable parameters or with inputs forced to other values::

    with BranchingRun(master, parameters) as run:
        run.advance(5.0)
        here = run.save()
        same = run.branch(here, 60.0, stop_when="controller.parked")
        icy = run.branch(here, 60.0, parameters={"plant": {"mu_k": 0.3, "mu_s": 0.4}},
                         stop_when="controller.parked")
        coast = run.branch(here, 6.0, inputs={"plant.F_d": 0.0})

Restoring the same point and running the same inputs gives bit-identical rows.
"""

import math
from dataclasses import dataclass

from .errors import ConfigError
from .master import RunResult


@dataclass(frozen=True)
class SavePoint:
    """A saved communication point: step index, time, the output table and each unit's state.

    Parameters
    ----------
    step : int
        Index k of the communication point (time ``t0 + k h``).
    time : float
        Its time [s].
    values : tuple
        Every unit's outputs at that point, laid out as the columns after ``time``.
    states : dict
        Unit name -> its serialised state (bytes from ``get_state()``).
    """

    step: int
    time: float
    values: tuple
    states: dict


class BranchingRun:
    """Steps a :class:`~mamr_cosim.master.Master`'s system one communication step at a time.

    Every unit must offer ``get_state()``/``set_state()`` (FMUs that declare
    ``canSerializeFMUstate``).  Rows of the trunk are kept in :attr:`rows`.

    Parameters
    ----------
    master : Master
        The system to step (its units, connections, order, step and coupling).
    parameters : dict, optional
        Unit name -> {parameter: value}, set when the units start.
    start_time : float, optional
        t0 [s].
    """

    def __init__(self, master, parameters=None, start_time=0.0):
        self.master = master
        self.start_time = float(start_time)
        self.parameters = parameters or {}
        self.rows = []
        self._values = None
        self._k = 0
        self._started = []

    # ------------------------------------------------------------ lifecycle
    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self):
        """Start and initialise every unit (a failure stops those already started)."""
        m = self.master
        for n in self.parameters:
            if n not in m.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        for n in m.order:
            if not hasattr(m.units[n], "get_state"):
                raise ConfigError(f"unit '{n}' cannot save its state, so a run cannot branch from it")
        try:
            for n in m.order:
                unit = m.units[n]
                self._started.append(unit)
                unit.start(self.start_time, self.parameters.get(n, {}))
                unit.bind(m.inputs[n], m.outputs[n])
        except BaseException:
            self.close()
            raise
        self._values = []
        for n in m.order:
            self._values.extend(m.units[n].get_outputs())
        self._k = 0
        self.rows = [[self.start_time, *self._values]]

    def close(self):
        """Stop every started unit; safe to call twice."""
        for unit in reversed(self._started):
            unit.stop()
        self._started = []

    @property
    def time(self):
        """Time of the current communication point."""
        return self.start_time + self._k * self.master.step

    # ------------------------------------------------------------ stepping
    def _plan_inputs(self, inputs):
        """{"unit.input": value or callable(t)} -> {unit: {position: source}}."""
        m = self.master
        plan = {}
        for ref, source in (inputs or {}).items():
            unit, _, var = ref.partition(".")
            if unit not in m.units or var not in m.inputs[unit]:
                raise ConfigError(f"input override '{ref}' is not a connected input of the system")
            plan.setdefault(unit, {})[m.inputs[unit].index(var)] = source
        return plan

    def _run(self, stop_time, rows, inputs=None, stop_when=None):
        m = self.master
        stop_col = None
        if stop_when:
            if stop_when not in m.columns:
                raise ConfigError(f"stop condition '{stop_when}' is not a recorded output")
            stop_col = m.columns.index(stop_when) - 1
        plan = m.step_plan(self._plan_inputs(inputs))
        n_steps = max(0, math.ceil((stop_time - self.start_time) / m.step - 1e-9))
        while self._k < n_steps:
            m.step_all(plan, self._values, self.time)
            self._k += 1
            rows.append([self.time, *self._values])
            if stop_col is not None and self._values[stop_col]:
                return "condition"
        return "time limit"

    def advance(self, stop_time, inputs=None, stop_when=None):
        """Run the trunk on to ``stop_time`` (or until ``stop_when`` holds); return how it stopped.

        Parameters
        ----------
        stop_time : float
            Time limit [s] (counted from ``start_time`` in whole steps, as in :meth:`Master.run`).
        inputs : dict, optional
            ``"unit.input"`` -> a value, or a callable of the time, used instead of the connection.
        stop_when : str, optional
            A recorded Boolean output that stops the trunk at the first row where it is true.

        Returns
        -------
        str
            ``"condition"`` or ``"time limit"``.
        """
        return self._run(stop_time, self.rows, inputs, stop_when)

    # ------------------------------------------------------------ save points
    def save(self):
        """A :class:`SavePoint` of the current communication point.

        Returns
        -------
        SavePoint
        """
        m = self.master
        return SavePoint(self._k, self.time, tuple(self._values),
                         {n: m.units[n].get_state() for n in m.order})

    def restore(self, point):
        """Put every unit and the output table back to ``point``.

        Parameters
        ----------
        point : SavePoint
            From :meth:`save` of this run.
        """
        m = self.master
        for n in m.order:
            m.units[n].set_state(point.states[n])
        self._values = list(point.values)
        self._k = point.step

    def branch(self, point, stop_time, parameters=None, inputs=None, stop_when=None):
        """Run from ``point`` to ``stop_time`` with other tunable ``parameters`` and forced ``inputs``.

        Parameters
        ----------
        point : SavePoint
            Where to branch from (:meth:`save`).
        stop_time : float
            Time limit [s].
        parameters : dict, optional
            Unit name -> {tunable parameter: value}, applied at the branch point.
        inputs : dict, optional
            ``"unit.input"`` -> a value, or a callable of the time, used instead of the connection.
        stop_when : str, optional
            A recorded Boolean output that ends the branch when true.

        Returns
        -------
        RunResult
            Rows from the branch point (included) on.  The trunk is put back where it was
            (state and parameters), so :meth:`advance` goes on as if no branch had run.
        """
        m = self.master
        for n in parameters or {}:
            if n not in m.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        trunk = self.save()
        try:
            self.restore(point)
            for n, values in (parameters or {}).items():
                m.units[n].set_parameters(values)
            rows = [[point.time, *point.values]]
            result = RunResult(m.columns, rows)
            result.stopped_by = self._run(stop_time, rows, inputs, stop_when)
            result.metadata = {n: m.units[n].metadata() for n in m.order}
        finally:
            self.restore(trunk)
        return result
