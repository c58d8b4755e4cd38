""""What if from here": run a system step by step, save a point, branch from it.

A save point holds every unit's whole FMU state (serialised with
fmi2GetFMUstate/fmi2SerializeFMUstate, so it is plain bytes) and the
execution's table of outputs.  A branch restores it and runs on, optionally
with other tunable parameters or with inputs forced to other values::

    with BranchingRun(execution, parameters) as run:
        run.advance(5.0)
        here = run.save()
        same = run.branch(here, 20.0, stop_when="b.done")
        other = run.branch(here, 20.0, parameters={"a": {"k": 0.3}}, stop_when="b.done")
        held = run.branch(here, 6.0, inputs={"a.u": 0.0})

Restoring the same point and running the same inputs gives bit-identical rows.  All of
it is :meth:`Execution.save`, :meth:`Execution.restore` and :meth:`Execution.run` with
``resume=True``: a branch steps through the same loop as every other run.
"""

from ..errors import ConfigError
from .execution import SavePoint
from .manipulators import InputOverride

__all__ = ["BranchingRun", "SavePoint"]


class BranchingRun:
    """Steps an :class:`~mamr_cosim.cosim.execution.Execution` along a trunk and branches from saved points.

    Every unit must be able to save its state (``can_save_state``: FMUs that declare
    ``canSerializeFMUstate``, and the in-process model units).  Rows of the trunk are
    kept in :attr:`rows`.

    Parameters
    ----------
    execution : Execution
        The system to step (its units, connections, order, step and coupling).
    parameters : dict, optional
        Unit name -> {parameter: value}, set when the units start.
    start_time : float, optional
        t0 [s].
    """

    def __init__(self, execution, parameters=None, start_time=0.0):
        self.execution = execution
        self.start_time = float(start_time)
        self.parameters = parameters or {}
        self.rows = []

    # ------------------------------------------------------------ lifecycle
    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self):
        """Start and initialise every unit (a failure stops those already started)."""
        ex = self.execution
        for n in ex.order:
            if not ex.units[n].can_save_state:
                raise ConfigError(f"unit '{n}' cannot save its state, so a run cannot branch from it")
        ex.start(self.parameters, self.start_time)
        self.rows = [[ex.time, *ex.values]]

    def close(self):
        """Stop every started unit; safe to call twice."""
        self.execution.stop()

    @property
    def time(self):
        """Time of the current communication point."""
        return self.execution.time

    # ------------------------------------------------------------ stepping
    def _run(self, stop_time, inputs, stop_when):
        overrides = [InputOverride(inputs)] if inputs else []
        return self.execution.run(stop_time, stop_when=stop_when, keep_started=True, resume=True,
                                  manipulators=overrides)

    def advance(self, stop_time, inputs=None, stop_when=None):
        """Run the trunk on to ``stop_time`` (or until ``stop_when`` holds); return how it stopped.

        Parameters
        ----------
        stop_time : float
            Time limit [s] (counted from ``start_time`` in whole steps, as every run).
        inputs : dict, optional
            ``"unit.input"`` -> a value, or a callable of the time, used instead of the connection.
        stop_when : str, optional
            A recorded Boolean output that stops the trunk at the first row where it is true.

        Returns
        -------
        str
            ``"condition"`` or ``"time limit"``.
        """
        result = self._run(stop_time, inputs, stop_when)
        self.rows.extend(result.rows[1:])
        return result.stopped_by

    # ------------------------------------------------------------ save points
    def save(self):
        """A :class:`SavePoint` of the current communication point.

        Returns
        -------
        SavePoint
        """
        return self.execution.save()

    def restore(self, point):
        """Put every unit and the output table back to ``point``.

        Parameters
        ----------
        point : SavePoint
            From :meth:`save` of this run.
        """
        self.execution.restore(point)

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
        ex = self.execution
        for n in parameters or {}:
            if n not in ex.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        trunk = ex.save()
        try:
            ex.restore(point)
            ex.set_parameters(parameters or {})
            return self._run(stop_time, inputs, stop_when)
        finally:
            ex.restore(trunk)


