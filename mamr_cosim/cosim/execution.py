"""One execution core: a system of N named units stepped at a fixed communication step.

An :class:`Execution` holds the units, the connection table and the coupling.  Its
lifecycle is ``start`` (instantiate, set parameters, initialise; or reset units kept
from an earlier run), ``step`` (one communication step), ``save``/``restore`` (every
unit's FMU state and the table of outputs), and ``stop``.  Time is ``t0 + k h``.
The coupling is an algorithm object (:mod:`mamr_cosim.cosim.coupling`): Gauss-Seidel (the
default) steps the units in the given order, each on the newest outputs of those before it;
Jacobi steps every unit on the outputs of the previous communication point.

What a run needs beyond stepping plugs in: an :class:`Observer` only watches (the
in-memory and the CSV recorder, the progress bar); a
:class:`~mamr_cosim.cosim.manipulators.Manipulator` may act on the run (a stop condition,
a wall-clock limit, an input override).  :meth:`Execution.run` is the one loop every run
goes through.  The core knows no robot: units, variables and columns are names it is given.
"""

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..defaults import COUPLING, COUPLINGS, STEP
from ..errors import ConfigError
from ..record import CsvWriter
from . import interrupt
from .coupling import coupling as coupling_of
from .manipulators import InputOverride, Manipulator, StopWhen, WallClockLimit

__all__ = ["COUPLINGS", "Connection", "CsvRecorder", "Execution", "InputOverride", "Manipulator",
           "MemoryRecorder", "Observer", "ProgressBar", "RunResult", "SavePoint", "StopWhen",
           "WallClockLimit"]


@dataclass(frozen=True)
class Connection:
    """``source`` output of one unit feeds ``target`` input of another ("unit.variable").

    Parameters
    ----------
    source : str
        ``"unit.output"``, e.g. ``"a.y"``.
    target : str
        ``"unit.input"``, e.g. ``"b.u"``.
    """

    source: str
    target: str

    @staticmethod
    def parse(text):
        """Parse ``"a.y -> b.u"`` (or a 2-sequence).

        Parameters
        ----------
        text : str or sequence of str
            ``"unit.output -> unit.input"``, or the two references as a pair.

        Returns
        -------
        Connection

        Raises
        ------
        ConfigError
            When ``text`` is not two ``unit.variable`` references.
        """
        if isinstance(text, str):
            parts = [p.strip() for p in text.split("->")]
        else:
            parts = list(text)
        if len(parts) != 2 or not all(isinstance(p, str) and "." in p for p in parts):
            raise ConfigError(f"connection {text!r} must look like 'unit.output -> unit.input'")
        return Connection(*parts)


def _split(ref):
    unit, _, var = ref.partition(".")
    return unit, var


@dataclass
class RunResult:
    """What a run produced.

    Attributes
    ----------
    columns : list of str
        ``time`` then ``unit.variable`` for every recorded output.
    rows : list of list
        One row per communication point.
    csv_path : Path or None
        Where the record was written.
    stopped_by : str
        ``"condition"`` (the stop condition held), ``"time limit"``, the reason an
        observer stopped the run, or ``"error: ..."``.
    wall_time : float
        Seconds spent in the stepping loop.
    metadata : dict
        Unit name -> what produced its results (kind, path, version, model hash).
    """

    columns: list
    rows: list
    csv_path: Path = None
    stopped_by: str = ""
    wall_time: float = 0.0
    metadata: dict = field(default_factory=dict)

    def column(self, name):
        """One recorded column as a numpy array.

        Parameters
        ----------
        name : str
            ``"time"`` or ``"unit.variable"``, one of :attr:`columns`.

        Returns
        -------
        numpy.ndarray
            The column as floats, one value per row.

        Raises
        ------
        ValueError
            When ``name`` is not a recorded column.
        """
        import numpy as np

        i = self.columns.index(name)
        return np.array([r[i] for r in self.rows], dtype=float)

    def as_arrays(self):
        """All columns as numpy arrays, by name.

        Returns
        -------
        dict of str to numpy.ndarray
        """
        import numpy as np

        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.columns))
        return {name: data[:, i] for i, name in enumerate(self.columns)}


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


# ---------------------------------------------------------------------------- observers
class Observer:
    """Something that watches a run: called at its start, after every step and at its end.

    An observer does not change the run (what may end it or change its inputs is a
    :class:`~mamr_cosim.cosim.manipulators.Manipulator`).  Subclasses override what they
    need; none of the hooks is required.
    """

    def started(self, execution):
        """The units are started and the first row (``execution.time``, ``execution.values``) is there.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """

    def stepped(self, execution):
        """A step ended at ``execution.time`` (the new row is ``execution.values``).

        Parameters
        ----------
        execution : Execution
            The running execution.
        """

    def finished(self, execution, stopped_by):
        """The run ended (also after an error: ``stopped_by`` starts with ``"error"``).

        Parameters
        ----------
        execution : Execution
            The execution that ran.
        stopped_by : str
            Why it ended.
        """


class MemoryRecorder(Observer):
    """Keeps every row (time, then every output) in :attr:`rows`."""

    def __init__(self):
        self.rows = []

    def started(self, execution):
        """Record the first row.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        self.rows.append([execution.time, *execution.values])

    def stepped(self, execution):
        """Record the row of the point the step ended at.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        self.rows.append([execution.time, *execution.values])


class CsvRecorder(Observer):
    """Writes every row to a CSV file as the run goes, flushing every ``flush_rows`` rows and at the end.

    Parameters
    ----------
    path : str or Path
        File to write (its folder is created; an existing file is replaced).
    flush_rows : int, optional
        Flush after this many rows (and when the run ends, also after an error).
    extra : object, optional
        More columns after the units' outputs: its ``columns`` (names) and ``values(t)``
        (a list of as many values at time ``t``), e.g. the poses of moving obstacles.
    """

    def __init__(self, path, flush_rows=100, extra=None):
        self.path = Path(path)
        self.flush_rows = flush_rows
        self.extra = extra
        self._writer = None

    def _row(self, execution):
        row = [execution.time, *execution.values]
        if self.extra is not None:
            row.extend(self.extra.values(execution.time))
        return row

    def started(self, execution):
        """Open the file, write the header and the first row.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        columns = list(execution.columns) + (list(self.extra.columns) if self.extra is not None else [])
        self._writer = CsvWriter(self.path, columns, self.flush_rows)
        self._writer.write_numbers(self._row(execution))

    def stepped(self, execution):
        """Append the row of the point the step ended at.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        self._writer.write_numbers(self._row(execution))

    def finished(self, execution, stopped_by):
        """Flush and close the file.

        Parameters
        ----------
        execution : Execution
            The execution that ran.
        stopped_by : str
            Why it ended (not used).
        """
        if self._writer is not None:
            self._writer.close()


class ProgressBar(Observer):
    """A tqdm bar on stderr for runs that take more than half a second.

    Parameters
    ----------
    stop_time : float
        The run's time limit [s] (the bar's end).
    """

    def __init__(self, stop_time):
        self.stop_time = stop_time
        self._bar = None
        self._shown = 0.0

    def started(self, execution):
        """Open the bar.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        from tqdm import tqdm

        self._t0 = execution.time
        self._bar = tqdm(total=round(self.stop_time - self._t0, 6), unit="s", delay=0.5, leave=False,
                         bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]")

    def stepped(self, execution):
        """Move the bar every 50 steps.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        if execution.step_index % 50 == 0:
            done = execution.time - self._t0
            self._bar.update(done - self._shown)
            self._shown = done

    def finished(self, execution, stopped_by):
        """Close the bar.

        Parameters
        ----------
        execution : Execution
            The execution that ran.
        stopped_by : str
            Why it ended (not used).
        """
        if self._bar is not None:
            self._bar.close()


# ---------------------------------------------------------------------------- execution
class Execution:
    """Steps a system of named units at a fixed communication step.

    Parameters
    ----------
    units : dict
        Unit name -> :class:`mamr_cosim.cosim.units.Unit`.
    connections : list
        :class:`Connection` items or strings ``"unit.output -> unit.input"``.
    order : list of str, optional
        Stepping order (default: the order of ``units``).
    step : float
        Communication step h [s].
    coupling : str or Coupling
        ``"gauss-seidel"`` or ``"jacobi"``, or a :class:`~mamr_cosim.cosim.coupling.Coupling`
        object (the algorithm that steps the units; its name is kept in :attr:`coupling`).
    """

    def __init__(self, units, connections, order=None, step=STEP, coupling=COUPLING):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise ConfigError(f"communication step must be a positive number (got {step!r})")
        self.algorithm = coupling_of(coupling)
        self.units = dict(units)
        self.order = list(order) if order else list(self.units)
        for n in self.order:
            if n not in self.units:
                raise ConfigError(f"stepping order names unknown unit '{n}'")
        if len(set(self.order)) != len(self.order) or set(self.order) != set(self.units):
            raise ConfigError(f"stepping order {self.order} must name every unit "
                              f"({', '.join(self.units)}) exactly once")
        self.step = float(step)
        self.coupling = self.algorithm.name
        self.connections = [c if isinstance(c, Connection) else Connection.parse(c) for c in connections]
        self._plan()
        self.start_time = 0.0
        self.step_index = 0
        self.values = []
        self._started = []      # units started (and not yet stopped), in start order
        self._forced = {}

    def _plan(self):
        variables = {n: u.variables() for n, u in self.units.items()}
        feeds = {}
        for c in self.connections:
            for ref, causality in ((c.source, "output"), (c.target, "input")):
                unit, var = _split(ref)
                if unit not in self.units:
                    raise ConfigError(f"connection {c.source} -> {c.target}: no unit named '{unit}'")
                v = variables[unit].get(var)
                if v is None or v.causality != causality:
                    raise ConfigError(f"connection {c.source} -> {c.target}: unit '{unit}' "
                                      f"has no {causality} named '{var}'")
            if c.target in feeds:
                raise ConfigError(f"input {c.target} is connected twice")
            feeds[c.target] = c.source
        # every output of every unit is recorded; the value table is laid out unit by unit
        self.outputs = {n: [k for k, v in variables[n].items() if v.causality == "output"]
                        for n in self.order}
        self.columns = ["time"] + [f"{n}.{k}" for n in self.order for k in self.outputs[n]]
        slot = {name: i for i, name in enumerate(self.columns[1:])}
        self.inputs = {n: [] for n in self.order}
        self._sources = {n: [] for n in self.order}
        for target, source in feeds.items():
            unit, var = _split(target)
            self.inputs[unit].append(var)
            self._sources[unit].append(slot[source])
        self._slices = {}
        start = 0
        for n in self.order:
            self._slices[n] = (start, start + len(self.outputs[n]))
            start += len(self.outputs[n])
        self._steps = [(self.units[n], self._sources[n], self._slices[n], None) for n in self.order]

    # ------------------------------------------------------------ lifecycle
    @property
    def started(self):
        """True between :meth:`start` and :meth:`stop`."""
        return bool(self._started)

    @property
    def time(self):
        """Time of the current communication point, ``t0 + k h`` [s]."""
        return self.start_time + self.step_index * self.step

    def start(self, parameters=None, start_time=0.0):
        """Start every unit (or reset those an earlier run left started) and read the first outputs.

        Parameters
        ----------
        parameters : dict, optional
            Unit name -> {parameter: value}, set before initialisation.
        start_time : float, optional
            t0 [s].

        Raises
        ------
        ConfigError
            For parameters of a unit that is not in the system, or of a name a unit does not have.
        """
        parameters = parameters or {}
        for n in parameters:
            if n not in self.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        kept = {id(u) for u in self._started}
        try:
            for n in self.order:
                unit = self.units[n]
                if id(unit) in kept and unit.can_reset:
                    unit.reset(start_time, parameters.get(n, {}))
                else:
                    if id(unit) in kept:
                        unit.stop()
                    else:
                        self._started.append(unit)
                    unit.start(start_time, parameters.get(n, {}))
                unit.bind(self.inputs[n], self.outputs[n])
        except BaseException:
            self.stop()
            raise
        self.start_time = float(start_time)
        self.step_index = 0
        self.values = []
        for n in self.order:
            self.values.extend(self.units[n].get_outputs())

    def force_inputs(self, inputs=None):
        """Use other values than the connections give for some inputs, until called again.

        Parameters
        ----------
        inputs : dict, optional
            ``"unit.input"`` -> a value, or a callable of the time; None or empty for none.

        Raises
        ------
        ConfigError
            When a name is not a connected input of the system.
        """
        forced = {}
        for ref, source in (inputs or {}).items():
            unit, var = _split(ref)
            if unit not in self.units or var not in self.inputs[unit]:
                raise ConfigError(f"input override '{ref}' is not a connected input of the system")
            forced.setdefault(unit, {})[self.inputs[unit].index(var)] = source
        self._steps = [(self.units[n], self._sources[n], self._slices[n], forced.get(n)) for n in self.order]

    def do_step(self):
        """One communication step from :attr:`time` by the coupling algorithm; updates :attr:`values`."""
        self.algorithm.step(self._steps, self.values, self.time, self.step)
        self.step_index += 1

    def save(self):
        """A :class:`SavePoint` of the current communication point (every unit must save its state).

        Returns
        -------
        SavePoint

        Raises
        ------
        ConfigError
            When a unit cannot save its state.
        """
        for n in self.order:
            if not self.units[n].can_save_state:
                raise ConfigError(f"unit '{n}' cannot save its state, so a run cannot branch from it")
        return SavePoint(self.step_index, self.time, tuple(self.values),
                         {n: self.units[n].get_state() for n in self.order})

    def restore(self, point):
        """Put every unit and the output table back to ``point``.

        Parameters
        ----------
        point : SavePoint
            From :meth:`save` of this execution.
        """
        for n in self.order:
            self.units[n].set_state(point.states[n])
        self.values = list(point.values)
        self.step_index = point.step

    def set_parameters(self, parameters):
        """Set tunable parameters between steps.

        Parameters
        ----------
        parameters : dict
            Unit name -> {tunable parameter: value}.
        """
        for n in parameters:
            if n not in self.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        for n, values in parameters.items():
            self.units[n].set_parameters(values)

    def stop(self):
        """Stop every started unit, last started first; safe to call twice."""
        started, self._started = self._started, []
        for unit in reversed(started):
            unit.stop()

    def metadata(self):
        """Unit name -> what produced its results.

        Returns
        -------
        dict
        """
        return {n: self.units[n].metadata() for n in self.order}

    # ------------------------------------------------------------ the run loop
    def steps_until(self, stop_time):
        """How many steps from t0 reach ``stop_time`` (whole steps, the last one may pass it).

        Parameters
        ----------
        stop_time : float
            Time limit [s].

        Returns
        -------
        int
        """
        return max(0, math.ceil((stop_time - self.start_time) / self.step - 1e-9))

    def run(self, stop_time, parameters=None, start_time=0.0, observers=(), stop_when=None,
            keep_started=False, resume=False, manipulators=()):
        """Start, step until a manipulator stops the run or ``stop_time``, stop; the one run loop.

        Parameters
        ----------
        stop_time : float
            Time limit [s].
        parameters : dict, optional
            Unit name -> {parameter: value}.
        start_time : float, optional
            t0 [s].
        observers : sequence of Observer, optional
            Recorders, progress bar; called in order after every step.
        stop_when : str, optional
            A recorded Boolean output ("unit.variable"); the run stops at the first row
            where it is true (a :class:`StopWhen` after the other manipulators).
        keep_started : bool, optional
            Leave the units started when the run ends without an error, so the next
            :meth:`run` resets them (FMUs: fmi2Reset) instead of instantiating them again.
            Call :meth:`stop` when done.  After an error every unit is stopped.
        resume : bool, optional
            Go on from the current point of a started execution instead of starting
            (``parameters`` and ``start_time`` are then not used).  The caller owns the
            units then: they stay started, also after an error (a branch restores them).
        manipulators : sequence of Manipulator, optional
            Stop conditions, limits, input overrides; consulted in order after the
            observers, at every step (the last reason given wins).

        Returns
        -------
        RunResult
            With the rows of an in-memory recorder and ``csv_path`` of the first
            :class:`CsvRecorder` among ``observers``.  On an error the exception carries
            what was computed as ``exc.partial_result``.
        """
        if stop_when and stop_when not in self.columns:
            raise ConfigError(f"stop condition '{stop_when}' is not a recorded output")
        memory = MemoryRecorder()
        observers = [memory, *observers]
        manipulators = [*manipulators] + ([StopWhen(stop_when)] if stop_when else [])
        csv_path = next((o.path for o in observers if isinstance(o, CsvRecorder)), None)
        result = RunResult(self.columns, memory.rows, csv_path)
        notified = []
        finished = False
        try:
            if not resume:
                self.start(parameters, start_time)
            result.metadata = self.metadata()
            for o in (*observers, *manipulators):
                notified.append(o)
                o.started(self)
            self._step_until(self.steps_until(stop_time), observers, manipulators, result)
            finished = True
        except BaseException as exc:
            # what was computed stays reachable from the error (and is on disk in the CSV)
            result.stopped_by = f"error: {exc}" if str(exc) else f"error: {type(exc).__name__}"
            try:
                exc.partial_result = result
            except AttributeError:
                pass
            raise
        finally:
            for o in notified:
                o.finished(self, result.stopped_by)
            if not (resume or (keep_started and finished)):
                self.stop()
        return result

    def _step_until(self, n_steps, observers, manipulators, result):
        """Step until step ``n_steps`` or a manipulator's reason; record the reason and the wall time.

        Only the hooks a subclass overrides are called at every step (the others do nothing).
        """
        result.stopped_by = "time limit"
        watching = [o.stepped for o in observers
                    if getattr(o.stepped, "__func__", None) is not Observer.stepped]
        acting = [m.stepped for m in manipulators
                  if getattr(m.stepped, "__func__", None) is not Manipulator.stepped]
        step, pending = self.do_step, interrupt.pending
        t_wall = time.perf_counter()
        while self.step_index < n_steps:
            step()
            if pending[0]:
                interrupt.check()
            for stepped in watching:
                stepped(self)
            reason = None
            for stepped in acting:
                reason = stepped(self) or reason
            if reason:
                result.stopped_by = reason
                break
        result.wall_time = time.perf_counter() - t_wall
