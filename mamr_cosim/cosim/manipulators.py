"""What may change a run besides the units: stop conditions and input overrides (libcosim's manipulators).

An :class:`~mamr_cosim.cosim.execution.Observer` only watches a run.  A :class:`Manipulator`
is consulted after every step and may act on it: end it there (its :meth:`Manipulator.stepped`
returns a reason, or raises) or feed some inputs other values than the connections give.  The
execution calls the manipulators after the observers, in the order given; when several give a
reason at the same step, the last one's is the run's ``stopped_by``.
"""

import time

from ..errors import ConfigError, CosimError

__all__ = ["InputOverride", "Manipulator", "StopWhen", "WallClockLimit"]


class Manipulator:
    """Something a run consults at its start, after every step and at its end, and that may act on it.

    Subclasses override what they need; none of the hooks is required.
    """

    def started(self, execution):
        """The units are started and the first row (``execution.time``, ``execution.values``) is there.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """

    def stepped(self, execution):
        """A step ended at ``execution.time``; return a reason (str) to stop the run there.

        Parameters
        ----------
        execution : Execution
            The running execution.

        Returns
        -------
        str or None
            A reason to stop, or None to go on.
        """
        return None

    def finished(self, execution, stopped_by):
        """The run ended (also after an error: ``stopped_by`` starts with ``"error"``).

        Parameters
        ----------
        execution : Execution
            The execution that ran.
        stopped_by : str
            Why it ended.
        """


class StopWhen(Manipulator):
    """Stops the run at the first row where a recorded Boolean output is true.

    Parameters
    ----------
    column : str
        ``"unit.variable"``, one of the execution's columns.
    reason : str, optional
        The run's ``stopped_by`` then (default ``"condition"``).
    """

    def __init__(self, column, reason="condition"):
        self.column = column
        self.reason = reason

    def started(self, execution):
        """Find the column.

        Parameters
        ----------
        execution : Execution
            The running execution.

        Raises
        ------
        ConfigError
            When the column is not recorded.
        """
        if self.column not in execution.columns:
            raise ConfigError(f"stop condition '{self.column}' is not a recorded output")
        self._i = execution.columns.index(self.column) - 1

    def stepped(self, execution):
        """:attr:`reason` when the output is true.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        return self.reason if execution.values[self._i] else None


class WallClockLimit(Manipulator):
    """Fails the run (:class:`CosimError`) once it has taken more than ``seconds`` of wall time.

    Parameters
    ----------
    seconds : float or None
        The limit; None for none.
    """

    def __init__(self, seconds):
        self.seconds = seconds

    def started(self, execution):
        """Start the clock.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        self._deadline = None if self.seconds is None else time.perf_counter() + self.seconds

    def stepped(self, execution):
        """Raise when the limit is passed.

        Parameters
        ----------
        execution : Execution
            The running execution.

        Raises
        ------
        CosimError
            When the run took longer than the limit.
        """
        if self._deadline is not None and time.perf_counter() > self._deadline:
            raise CosimError(f"wall-clock limit of {self.seconds:g} s exceeded at t={execution.time:.2f} s")


class InputOverride(Manipulator):
    """Feeds some connected inputs other values than the connections give, for the whole run.

    Parameters
    ----------
    inputs : dict
        ``"unit.input"`` -> a value, or a callable of the time.
    """

    def __init__(self, inputs):
        self.inputs = dict(inputs or {})

    def started(self, execution):
        """Force the inputs (:meth:`~mamr_cosim.cosim.execution.Execution.force_inputs`).

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        execution.force_inputs(self.inputs)

    def finished(self, execution, stopped_by):
        """Give the inputs back to their connections.

        Parameters
        ----------
        execution : Execution
            The execution that ran.
        stopped_by : str
            Why it ended (not used).
        """
        execution.force_inputs(None)
