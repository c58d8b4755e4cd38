"""FMI binding: an FMI 2.0 co-simulation FMU as a master unit.  The only module that imports fmpy.

Value references and ctypes buffers are prepared once in :meth:`FmuUnit.bind`;
each step then costs one fmi2Set/fmi2Get call per variable type.  Every failed
FMI call raises :class:`FmiError`, which names the unit, the function, the
status and the last message the FMU logged.
"""

import ctypes
import itertools
import shutil
import threading
import weakref
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Integer,
    fmi2Real,
    fmi2ValueReference,
)

from ..errors import ConfigError, CosimError
from .units import Unit, Variable

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
_CTYPES = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean}


class FmiError(CosimError):
    """An FMI call failed."""


# fmpy's native logger proxy (which formats the variadic message) forwards to a single
# process-wide Python callback, so one logger dispatches to the unit by componentEnvironment.
_SINKS = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)


def _dispatch_log(env, instance, status, category, message):
    unit = _SINKS.get(env or 0)
    if unit is not None:
        unit._log(status, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch_log)


def _libc_functions():
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.calloc.restype = ctypes.c_void_p
    libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    return libc


def read_variables(path):
    """Variables of an FMU's model description, by name (:class:`Variable`).

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file (read without loading its binary).

    Returns
    -------
    dict of str to Variable

    Raises
    ------
    ConfigError
        When the file does not exist or is not a readable FMU.
    """
    md = _model_description(path)
    return {v.name: Variable(v.name, v.type, v.causality, v.unit or "", v.description or "",
                             v.variability == "tunable")
            for v in md.modelVariables}


#: fmpy parses the FMI XML Schema files anew (lxml) for every model description it validates, and
#: that is not thread-safe: two sweep threads of one worker at once got "Document is not valid XML Schema"
_READ_LOCK = threading.Lock()


def _model_description(path):
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"FMU not found: {path}")
    try:
        with _READ_LOCK:
            return read_model_description(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions for unreadable files
        raise ConfigError(f"cannot read FMU {path}: {exc}") from None


class FmuUnit(Unit):
    """An FMI 2.0 co-simulation FMU stepped through fmpy.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    name : str
        Instance name (unique in the system).
    """

    can_reset = True

    def __init__(self, path, name):
        self.path = Path(path)
        self.name = name
        self.model_description = _model_description(self.path)
        if self.model_description.coSimulation is None:
            raise ConfigError(f"FMU {self.path} does not support co-simulation")
        cs = self.model_description.coSimulation
        self.can_save_state = bool(getattr(cs, "canSerializeFMUstate", False))
        self._vars = {v.name: v for v in self.model_description.modelVariables}
        self.messages = []
        self._fmu = None
        self._dir = None
        self._libc = _libc_functions()
        self._log_key = next(_KEYS)
        _SINKS[self._log_key] = self
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        self._callbacks.componentEnvironment = self._log_key
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(self._libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(self._libc.free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(self._callbacks))
        except Exception:  # without the proxy, messages arrive unformatted
            pass

    # ------------------------------------------------------------ interface
    def variables(self):
        """All variables of the FMU's model description by name.

        Returns
        -------
        dict of str to Variable
        """
        return {n: Variable(n, v.type, v.causality, v.unit or "", v.description or "",
                            v.variability == "tunable")
                for n, v in self._vars.items()}

    def _log(self, status, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((_STATUS[status] if 0 <= status < 6 else str(status), text))

    def _last_message(self):
        # the wrappers log the model's own message as an error before pythonfmu reports the
        # exception: prefer that one, then fatal, then warning
        for level in ("error", "fatal", "warning"):
            for status, text in reversed(self.messages):
                if status == level and text.strip():
                    return text.strip().splitlines()[-1]
        return ""

    def _fail(self, function, status):
        label = _STATUS[status] if 0 <= status < 6 else str(status)
        msg = self._last_message()
        raise FmiError(f"{self.name}: {function} returned {label}" + (f": {msg}" if msg else ""))

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            self._fail(exc.function, exc.status)

    def start(self, start_time, parameters):
        """Extract, load and instantiate the FMU, set ``parameters`` and initialise it.

        Any instance from an earlier ``start`` is stopped first.

        Parameters
        ----------
        start_time : float
            Start time passed to fmi2SetupExperiment [s].
        parameters : dict
            Variable name -> value, set in initialisation mode; each must be a
            parameter or an input of the FMU.

        Raises
        ------
        ConfigError
            For a name that is not a parameter or input, or a value of the wrong type.
        FmiError
            When the FMU cannot be loaded, instantiated or initialised.
        """
        md = self.model_description
        for k in parameters:
            v = self._vars.get(k)
            if v is None or v.causality not in ("parameter", "input"):
                raise ConfigError(f"unit '{self.name}' ({self.path.name}) has no parameter named '{k}'")
        self.stop()
        self._dir = extract(str(self.path))
        try:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=self.name)
        except Exception as exc:  # fmpy raises plain Exceptions (e.g. no binary for this platform)
            self.stop()
            raise FmiError(f"{self.name}: cannot load {self.path.name}: {exc}") from None
        try:
            fmu.instantiate(False, self._callbacks, True)
        except Exception:  # fmpy: "Failed to instantiate model" when fmi2Instantiate returns NULL
            fmu.component = None
            self._fmu = fmu
            self.stop()
            msg = self._last_message()
            raise FmiError(f"{self.name}: fmi2Instantiate failed for {self.path.name}"
                           + (f": {msg}" if msg else "")) from None
        self._fmu = fmu
        # save points may be restored (branching), so never promise the opposite in doStep
        self._no_set_prior = 0 if md.coSimulation.canGetAndSetFMUstate else 1
        self._initialise(start_time, parameters)

    def _initialise(self, start_time, parameters):
        f = self._fmu
        self._t0 = start_time
        self._call(f.setupExperiment, None, start_time)
        self._call(f.enterInitializationMode)
        for k, value in parameters.items():
            self._set_by_name(k, value)
        logged = len(self.messages)
        self._call(f.exitInitializationMode)
        # a pythonfmu slave cannot return fmi2Error from Python: ours log the error instead
        errors = [text for status, text in self.messages[logged:] if status in ("error", "fatal")]
        if errors:
            raise FmiError(f"{self.name}: fmi2ExitInitializationMode logged an error: "
                           + errors[-1].strip().splitlines()[-1])

    def reset(self, start_time, parameters):
        """fmi2Reset, then initialise again with new ``parameters``.

        Parameters
        ----------
        start_time : float
            Start time passed to fmi2SetupExperiment [s].
        parameters : dict
            Variable name -> value, set in initialisation mode (names are not checked
            here as they are in :meth:`start`).
        """
        self.messages.clear()
        self._call(self._fmu.reset)
        self._initialise(start_time, parameters)

    def _set_by_name(self, name, value):
        v = self._vars[name]
        f = self._fmu
        try:
            if v.type == "Real":
                f.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                f.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                f.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "String":
                f.setString([v.valueReference], [str(value)])
        except FMICallException as exc:
            self._fail(f"{exc.function}({name})", exc.status)
        except (TypeError, ValueError):
            raise ConfigError(f"unit '{self.name}': {name} needs a {v.type} value (got {value!r})") from None

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order, and prepare their buffers.

        Parameters
        ----------
        inputs : sequence of str
            Names of FMU inputs ``set_inputs`` takes, in order.
        outputs : sequence of str
            Names of FMU outputs ``get_outputs`` returns, in order.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of the FMU.
        """
        self.check_names(inputs, "input", f" ({self.path.name})")
        self.check_names(outputs, "output", f" ({self.path.name})")
        super().bind(inputs, outputs)
        self._in_groups = self._groups(inputs, "Set")
        self._out_groups = self._groups(outputs, "Get")
        # output i comes from position j of a group buffer
        where = {}
        for gi, group in enumerate(self._out_groups):
            for j, n in enumerate(group[4]):
                where[n] = (gi, j)
        self._out_map = [where[n] for n in outputs]
        self._in_map = [[inputs.index(n) for n in g[4]] for g in self._in_groups]
        # per step: the set calls with their buffers and sources, the get calls, and whether
        # the outputs are one buffer in order (then its list is the outputs)
        self._sets = [(fn, fname, vr, vals, len(sel), tuple(idx))
                      for (fn, fname, vr, vals, sel), idx in zip(self._in_groups, self._in_map, strict=True)]
        self._gets = [(fn, fname, vr, vals, len(sel)) for fn, fname, vr, vals, sel in self._out_groups]
        self._one_buffer = (len(self._out_groups) == 1
                            and self._out_map == [(0, j) for j in range(len(outputs))])
        self._do_step = self._fmu._functions["fmi2DoStep"]

    def _groups(self, names, verb):
        groups = []
        for typ, ctype in _CTYPES.items():
            sel = [n for n in names if self._vars[n].type == typ]
            if not sel:
                continue
            vr = (fmi2ValueReference * len(sel))(*[self._vars[n].valueReference for n in sel])
            vals = (ctype * len(sel))()
            fn = self._fmu._functions[f"fmi2{verb}{typ}"]
            groups.append((fn, f"fmi2{verb}{typ}", vr, vals, sel))
        return groups

    def set_inputs(self, values):
        """Set the bound inputs (one fmi2Set<Type> call per variable type).

        Parameters
        ----------
        values : sequence
            One value per bound input, in the order given to :meth:`bind`.

        Raises
        ------
        FmiError
            When the FMU returns fmi2Error or worse.
        """
        comp = self._fmu.component
        for fn, fname, vr, vals, n, idx in self._sets:
            for j, i in enumerate(idx):
                vals[j] = values[i]
            status = fn(comp, vr, n, vals)
            if status > 1:
                self._fail(fname, status)

    def do_step(self, t, h):
        """fmi2DoStep from ``t`` to ``t + h``.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].

        Raises
        ------
        FmiError
            When the FMU returns fmi2Error or worse.
        """
        status = self._do_step(self._fmu.component, t, h, self._no_set_prior)
        if status > 1:
            self._fail(f"fmi2DoStep(t={t:g})", status)

    def get_outputs(self):
        """Values of the bound outputs (one fmi2Get<Type> call per variable type).

        Returns
        -------
        list
            One value per bound output, in the order given to :meth:`bind`.

        Raises
        ------
        FmiError
            When the FMU returns fmi2Error or worse.
        """
        comp = self._fmu.component
        for fn, fname, vr, vals, n in self._gets:
            status = fn(comp, vr, n, vals)
            if status > 1:
                self._fail(fname, status)
        if self._one_buffer:
            return self._gets[0][3][:]
        buffers = [g[3][:] for g in self._gets]      # each buffer as a list once
        return [buffers[g][j] for g, j in self._out_map]

    # ------------------------------------------------------------ FMU state
    def _can(self, flag):
        cs = self.model_description.coSimulation
        if not getattr(cs, flag, False):
            raise ConfigError(f"unit '{self.name}' ({self.path.name}) does not declare {flag}")

    def get_state(self):
        """The FMU's whole state, serialised (fmi2GetFMUstate + fmi2SerializeFMUstate), as bytes."""
        self._can("canSerializeFMUstate")
        state = self._call(self._fmu.getFMUstate)
        try:
            return bytes(self._call(self._fmu.serializeFMUstate, state))
        finally:
            self._call(self._fmu.freeFMUstate, state)

    def set_state(self, data):
        """Restore bytes from :meth:`get_state` (fmi2DeSerializeFMUstate + fmi2SetFMUstate).

        Parameters
        ----------
        data : bytes
            A state serialised by :meth:`get_state` of the same FMU.

        Raises
        ------
        ConfigError
            When the FMU does not declare ``canSerializeFMUstate``.
        FmiError
            When the FMU fails or logs an error while restoring.
        """
        self._can("canSerializeFMUstate")
        logged = len(self.messages)
        state = self._call(self._fmu.deSerializeFMUstate, bytes(data))
        try:
            self._call(self._fmu.setFMUstate, state)
        finally:
            self._call(self._fmu.freeFMUstate, state)
        errors = [text for status, text in self.messages[logged:] if status in ("error", "fatal")]
        if errors:
            raise FmiError(f"{self.name}: fmi2SetFMUstate logged an error: {errors[-1].strip()}")

    def set_parameters(self, parameters):
        """Set tunable parameters between steps (name -> value).

        Parameters
        ----------
        parameters : dict
            Variable name -> value; each must be a parameter with variability ``tunable``.

        Raises
        ------
        ConfigError
            For a name that is not a tunable parameter, or a value of the wrong type.
        """
        for k in parameters:
            v = self._vars.get(k)
            if v is None or v.causality != "parameter" or v.variability != "tunable":
                raise ConfigError(f"unit '{self.name}' ({self.path.name}) has no tunable parameter "
                                  f"named '{k}'")
        for k, value in parameters.items():
            self._set_by_name(k, value)

    def stop(self):
        """fmi2Terminate and fmi2FreeInstance, then delete the extracted files; safe to call twice."""
        f, self._fmu = self._fmu, None
        if f is not None and f.component is None:
            f.freeLibrary()
        elif f is not None:
            try:
                f.terminate()
            except FMICallException:
                pass
            try:
                f.freeInstance()
            except FMICallException:
                pass
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def metadata(self):
        """What produced this unit's results, from the model description.

        Returns
        -------
        dict
            ``kind`` (``"FMU"``), ``path``, ``model``, ``version``, ``model_hash`` (the part
            of the version after ``+``, or ``""``), ``guid`` and ``generation_tool``.
        """
        md = self.model_description
        version = md.version or ""
        model_hash = version.split("+", 1)[1] if "+" in version else ""
        return {"kind": "FMU", "path": str(self.path), "model": md.modelName,
                "version": version, "model_hash": model_hash, "guid": md.guid,
                "generation_tool": md.generationTool or ""}
