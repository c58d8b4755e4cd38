"""Common part of the MAMR slaves: errors that never escape to the FMI host, full FMU state.

pythonfmu 0.7 turns a Python exception in any callback into fmi2Fatal and then
releases the slave object while the C++ instance still points at it, so a host
that calls on (fmi2Terminate, fmi2FreeInstance) touches freed memory.  Here no
exception leaves a callback: a failure is logged with status error, the slave
refuses every later step (``do_step`` returns False, which pythonfmu reports as
fmi2Discard), and the host sees the message through its logger.  On Linux the FMU's
binary is a shim (``fmi2_error_shim.c``, compiled by fmu_build.py when gcc is there)
that turns any call during which the slave logged an error into fmi2Error.

The FMU state is every registered variable plus the model object's own state
(``get_state()``), so restoring it and stepping again repeats a run bit for bit.
"""

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


def register(slave, table):
    """Register every variable of ``table`` (``mamr_cosim.model.interface`` entries) on ``slave``.

    Parameters are tunable or fixed as the table says; inputs and outputs that are not
    Reals are discrete.
    """
    for v in table:
        kind = _TYPES[v.type]
        options = {"causality": getattr(Fmi2Causality, v.causality), "description": v.description}
        if v.causality == "parameter":
            options["variability"] = Fmi2Variability.tunable if v.tunable else Fmi2Variability.fixed
            if v.tunable:
                options["setter"] = slave._tunable_setter(v.name)
        elif v.type != "Real":
            options["variability"] = Fmi2Variability.discrete
        slave.register_variable(kind(v.name, **options))


class RobustSlave(Fmi2Slave):
    """Base of the wrappers: subclasses define ``_make_model``, ``_step`` and ``_publish``."""

    # names of the Real variables that must be finite (inputs and parameters), checked at
    # initialisation; the inputs among them are checked again before every step
    finite_reals = ()
    finite_inputs = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._model = None
        self._error = ""
        self._dirty = False

    # ------------------------------------------------------------ value access
    # pythonfmu's getters look every variable up and call a lambda per value; these
    # are called several times per communication step, so read the attributes directly.
    def _names_by_vr(self):
        names = self.__dict__.get("_vr_names")
        if names is None:
            names = self._vr_names = {vr: v.name for vr, v in self.vars.items()}
        return names

    def get_real(self, vrs):
        names = self._names_by_vr()
        return [float(getattr(self, names[vr])) for vr in vrs]

    def get_integer(self, vrs):
        names = self._names_by_vr()
        return [int(getattr(self, names[vr])) for vr in vrs]

    def get_boolean(self, vrs):
        names = self._names_by_vr()
        return [bool(getattr(self, names[vr])) for vr in vrs]

    # ------------------------------------------------------------ failures
    def _fail(self, text):
        """Log ``text`` with status error and refuse to step from now on."""
        self._error = text
        self.log(text, Fmi2Status.error)
        return False

    def _check_finite(self, names):
        for name in names:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite (got {value!r})")

    def _tunable_setter(self, name):
        def setter(value):
            setattr(self, name, value)
            self._dirty = True
        return setter

    # ------------------------------------------------------------ FMI callbacks
    def exit_initialization_mode(self):
        try:
            self._check_finite(self.finite_reals)
            self._model = self._make_model()
            self._dirty = False
            self._publish()
        except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
            self._model = None
            self._fail(f"invalid parameters: {exc}")

    def do_step(self, current_time, step_size):
        if self._error:
            return self._fail(f"t={current_time:g}: not stepping after an earlier error ({self._error})")
        try:
            if self._model is None:
                raise ValueError("not initialised")
            if self._dirty:
                state = self._model.get_state()
                self._model = self._make_model()
                self._model.set_state(state)
                self._dirty = False
            # parameters were checked when the model was made (tunable ones remake it)
            self._check_finite(self.finite_inputs)
            self._step(current_time, step_size)
            self._publish()
        except Exception as exc:  # noqa: BLE001
            return self._fail(f"t={current_time:g}: {exc}")
        return True

    # ------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        try:
            return {"variables": super()._get_fmu_state(),
                    "model": None if self._model is None else self._model.get_state(),
                    "error": self._error}
        except Exception as exc:  # noqa: BLE001
            self._fail(f"cannot save the FMU state: {exc}")
            return {}

    def _set_fmu_state(self, state):
        try:
            super()._set_fmu_state(state["variables"])
            self._error = state["error"]
            if state["model"] is None:
                self._model = None
            else:
                self._model = self._make_model()
                self._model.set_state(state["model"])
            self._dirty = False
        except Exception as exc:  # noqa: BLE001
            self._fail(f"cannot restore the FMU state: {exc}")
