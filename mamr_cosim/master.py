"""Fixed-step co-simulation master: connects units by variable name and records the run.

Time is ``t0 + k h``.  Gauss-Seidel (the default) steps the units in the given
order, each on the newest outputs of those before it; Jacobi steps every unit
on the outputs of the previous communication point.  Row k of the record holds
every unit's outputs at ``t0 + k h`` (after the step that ended there); the
CSV is written as the run goes and flushed at least every ``flush_rows`` rows
and at the end, so an exception or Ctrl-C keeps what was computed.
"""

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError

COUPLINGS = ("gauss-seidel", "jacobi")


@dataclass(frozen=True)
class Connection:
    """``source`` output of one unit feeds ``target`` input of another ("unit.variable").

    Parameters
    ----------
    source : str
        ``"unit.output"``, e.g. ``"plant.x"``.
    target : str
        ``"unit.input"``, e.g. ``"controller.x"``.
    """

    source: str
    target: str

    @staticmethod
    def parse(text):
        """Parse ``"plant.x -> controller.x"`` (or a 2-sequence).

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
        ``"condition"`` (the stop condition held), ``"time limit"`` or an error message.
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


class CsvRecorder:
    """Writes rows to a CSV file as they come, flushing every ``flush_rows`` rows.

    Parameters
    ----------
    path : str or Path
        File to write (its folder is created; an existing file is replaced).
    columns : list of str
        The header row.
    flush_rows : int, optional
        Flush the file after this many rows (and on :meth:`close`).
    """

    def __init__(self, path, columns, flush_rows=100):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(columns)
        self._flush_rows = flush_rows
        self._pending = 0

    def write(self, row):
        """Append one row (floats written with ``repr``, so they read back exactly).

        Parameters
        ----------
        row : sequence
            One value per column.
        """
        self._writer.writerow([repr(v) if isinstance(v, float) else v for v in row])
        self._pending += 1
        if self._pending >= self._flush_rows:
            self._file.flush()
            self._pending = 0

    def close(self):
        """Flush and close the file; safe to call twice."""
        if not self._file.closed:
            self._file.flush()
            self._file.close()


class Master:
    """Steps a set of units at a fixed communication step.

    Parameters
    ----------
    units : dict
        Unit name -> :class:`mamr_cosim.units.Unit`.
    connections : list
        :class:`Connection` items or strings ``"unit.output -> unit.input"``.
    order : list of str, optional
        Stepping order (default: the order of ``units``).
    step : float
        Communication step h [s].
    coupling : str
        ``"gauss-seidel"`` or ``"jacobi"``.
    """

    def __init__(self, units, connections, order=None, step=0.01, coupling="gauss-seidel"):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise ConfigError(f"communication step must be a positive number (got {step!r})")
        if coupling not in COUPLINGS:
            raise ConfigError(f"coupling must be one of {', '.join(COUPLINGS)} (got {coupling!r})")
        self.units = dict(units)
        self.order = list(order) if order else list(self.units)
        for n in self.order:
            if n not in self.units:
                raise ConfigError(f"stepping order names unknown unit '{n}'")
        if len(set(self.order)) != len(self.order) or set(self.order) != set(self.units):
            raise ConfigError(f"stepping order {self.order} must name every unit "
                              f"({', '.join(self.units)}) exactly once")
        self.step = float(step)
        self.coupling = coupling
        self.connections = [c if isinstance(c, Connection) else Connection.parse(c) for c in connections]
        self._plan()
        self._kept = set()  # units left started by run(keep_started=True)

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

    def run(self, stop_time, parameters=None, start_time=0.0, stop_when=None, csv_path=None,
            progress=False, flush_rows=100, keep_started=False):
        """Run from ``start_time`` until ``stop_when`` holds or ``stop_time``.

        Parameters
        ----------
        stop_time : float
            Time limit [s].
        parameters : dict, optional
            Unit name -> {parameter: value}.
        start_time : float
            t0 [s].
        stop_when : str, optional
            A recorded Boolean output ("unit.variable"); the run stops at the first row where it is true.
        csv_path : str or Path, optional
            Where to write the record as the run goes.
        progress : bool
            Show a progress bar on stderr for runs that take more than half a second.
        flush_rows : int
            With ``csv_path``: flush the CSV file at least every this many rows (and at
            the end of the run); without ``csv_path`` it has no effect.
        keep_started : bool
            Leave the units started when the run ends without an error, and reset
            (``unit.reset(start_time, parameters)``) rather than start the units a
            previous such run left started.  Call :meth:`stop` when done.  After an
            error every unit is stopped, as without this option.

        Returns
        -------
        RunResult
        """
        parameters = parameters or {}
        for n in parameters:
            if n not in self.units:
                raise ConfigError(f"parameters given for unknown unit '{n}'")
        stop_col = None
        if stop_when:
            if stop_when not in self.columns:
                raise ConfigError(f"stop condition '{stop_when}' is not a recorded output")
            stop_col = self.columns.index(stop_when) - 1
        h = self.step
        n_steps = max(0, math.ceil((stop_time - start_time) / h - 1e-9))
        recorder = CsvRecorder(csv_path, self.columns, flush_rows) if csv_path else None
        rows = []
        result = RunResult(self.columns, rows, Path(csv_path) if csv_path else None)
        bar = None
        started = []
        finished = False
        try:
            for n in self.order:
                unit = self.units[n]
                started.append(unit)
                if keep_started and n in self._kept:
                    unit.reset(start_time, parameters.get(n, {}))
                else:
                    unit.start(start_time, parameters.get(n, {}))
                unit.bind(self.inputs[n], self.outputs[n])
            values = []
            for n in self.order:
                values.extend(self.units[n].get_outputs())
            self._record(start_time, values, rows, recorder)
            result.metadata = {n: self.units[n].metadata() for n in self.order}
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=round(n_steps * h, 6), unit="s", delay=0.5, leave=False,
                           bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]")
            plan = self.step_plan()
            t_wall = time.perf_counter()
            result.stopped_by = "time limit"
            for k in range(n_steps):
                self.step_all(plan, values, start_time + k * h)
                self._record(start_time + (k + 1) * h, values, rows, recorder)
                if bar is not None and k % 50 == 49:
                    bar.update(50 * h)
                if stop_col is not None and values[stop_col]:
                    result.stopped_by = "condition"
                    break
            result.wall_time = time.perf_counter() - t_wall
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
            if bar is not None:
                bar.close()
            if recorder is not None:
                recorder.close()
            if keep_started and finished:
                self._kept.update(self.order)
            else:
                for unit in reversed(started):
                    unit.stop()
                self.stop()
        return result

    def step_plan(self, overrides=None):
        """What :meth:`step_all` needs: per unit in order, (unit, input sources, output slice, overrides).

        Parameters
        ----------
        overrides : dict, optional
            Unit name -> {input position: value or callable of t}, used instead of the connection.

        Returns
        -------
        list of tuple
        """
        overrides = overrides or {}
        return [(self.units[n], self._sources[n], self._slices[n], overrides.get(n))
                for n in self.order]

    def step_all(self, plan, values, t):
        """One communication step from ``t`` in the master's coupling; updates ``values`` in place.

        Parameters
        ----------
        plan : list
            From :meth:`step_plan`.
        values : list
            Every unit's outputs at ``t``, laid out as the columns after ``time``.
        t : float
            Communication point the step starts from [s].
        """
        h = self.step
        snapshot = values[:] if self.coupling == "jacobi" else values
        for unit, sources, (a, b), forced in plan:
            if sources:
                inputs = [snapshot[i] for i in sources]
                if forced:
                    for j, source in forced.items():
                        inputs[j] = source(t) if callable(source) else source
                unit.set_inputs(inputs)
            unit.do_step(t, h)
            values[a:b] = unit.get_outputs()

    def stop(self):
        """Stop the units that runs with ``keep_started`` left started."""
        kept, self._kept = self._kept, set()
        for n in reversed(self.order):
            if n in kept:
                self.units[n].stop()

    @staticmethod
    def _record(t, values, rows, recorder):
        row = [t]
        row.extend(values)
        rows.append(row)
        if recorder is not None:
            recorder.write(row)

