"""The small interface every unit of a co-simulation offers the master.

An FMU loaded through fmpy is one kind of unit (:class:`mamr_cosim.fmi.FmuUnit`);
the in-process model units below are another, used as the reference run without
FMI; the serial hardware adapter is a third.  The master only calls:

``variables()``, ``start(start_time, parameters)``, ``bind(inputs, outputs)``,
``set_inputs(values)``, ``do_step(t, h)``, ``get_outputs()``, ``stop()`` and
``metadata()``.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields

from .errors import ConfigError
from .model import DEFAULT_TARGET, ControllerParams, Plant, PlantParams, controller_from_settings


@dataclass(frozen=True)
class Variable:
    """A unit's variable as the master sees it.

    Parameters
    ----------
    name : str
        Variable name, as in the FMU's model description.
    type : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
    causality : str
        ``"input"``, ``"output"`` or ``"parameter"``.
    unit : str, optional
        Unit of a Real (``"m"``, ``"rad"``, ...).
    description : str, optional
        One line of what it is.
    """

    name: str
    type: str          # "Real", "Integer", "Boolean" or "String"
    causality: str     # "input", "output" or "parameter"
    unit: str = ""
    description: str = ""


class Unit(ABC):
    """Base class of the units the master can step."""

    name = "unit"

    @abstractmethod
    def variables(self):
        """All variables by name (:class:`Variable`).

        Returns
        -------
        dict of str to Variable
            Every input, output and parameter the unit has.
        """

    @abstractmethod
    def start(self, start_time, parameters):
        """Instantiate, apply ``parameters`` and initialise; called once before the first step.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            Parameter name -> value to set before initialisation; names the unit does
            not have should raise :class:`ConfigError`.
        """

    def bind(self, inputs, outputs):
        """Fix the inputs ``set_inputs`` takes and the outputs ``get_outputs`` returns, in order.

        Called once after :meth:`start` and before the first step.  The base class
        stores the names; a subclass that overrides it should call ``super().bind``.

        Parameters
        ----------
        inputs : sequence of str
            Names of the inputs the master sets, in the order of ``set_inputs``'s values.
        outputs : sequence of str
            Names of the outputs the master reads, in the order ``get_outputs`` returns them.
        """
        self._bound_inputs = list(inputs)
        self._bound_outputs = list(outputs)

    @abstractmethod
    def set_inputs(self, values):
        """Set the bound inputs to ``values`` (same order as in :meth:`bind`).

        Parameters
        ----------
        values : sequence
            One value per bound input, in the order of ``inputs`` in :meth:`bind`.
        """

    @abstractmethod
    def do_step(self, t, h):
        """Advance from ``t`` to ``t + h``.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].
        """

    @abstractmethod
    def get_outputs(self):
        """Values of the bound outputs (same order as in :meth:`bind`).

        Returns
        -------
        list
            One value per bound output, in the order of ``outputs`` in :meth:`bind`.
        """

    def stop(self):  # noqa: B027 - optional hook
        """Terminate and release everything; safe to call twice."""

    def metadata(self):
        """What produced this unit's results (kind, version, model hash).

        Returns
        -------
        dict
            At least ``"kind"``; the base class returns the class name.
        """
        return {"kind": type(self).__name__}


def _check_names(unit, names, causality, where=""):
    """ConfigError naming the first of ``names`` that is not a ``causality`` variable of ``unit``."""
    known = unit.variables()
    for n in names:
        if n not in known or known[n].causality != causality:
            raise ConfigError(f"unit '{unit.name}'{where} has no {causality} named '{n}'")


class _ModelUnit(Unit):
    """Common part of the in-process units: variables are attributes."""

    _VARIABLES = ()

    def variables(self):
        """All variables by name (:class:`Variable`), the same as the matching FMU's.

        Returns
        -------
        dict of str to Variable
            Every input, output and parameter of the unit.
        """
        return {v.name: v for v in self._VARIABLES}

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names of the inputs ``set_inputs`` takes, in order.
        outputs : sequence of str
            Names of the outputs ``get_outputs`` returns, in order.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of this unit.
        """
        _check_names(self, inputs, "input")
        _check_names(self, outputs, "output")
        super().bind(inputs, outputs)

    def _apply(self, parameters, allowed):
        values = {}
        for k, v in parameters.items():
            if k not in allowed:
                raise ConfigError(f"unit '{self.name}' has no parameter named '{k}'")
            values[k] = v
        return values


def _input_slots(inputs, names):
    """Position of each of ``names`` among the bound inputs (None when unbound)."""
    return [inputs.index(n) if n in inputs else None for n in names]


_PLANT_OUTPUTS = {
    "x": lambda p: p.x, "y": lambda p: p.y, "theta": lambda p: p.theta, "u": lambda p: p.u,
    "omega": lambda p: p.omega, "wheel_speed_1": lambda p: p.wheel_speeds[0],
    "wheel_speed_2": lambda p: p.wheel_speeds[1],
}
_CONTROLLER_OUTPUTS = {
    "F_d": lambda c: c.F_d, "brake_1": lambda c: int(c.brake_left),
    "brake_2": lambda c: int(c.brake_right), "phase": lambda c: int(c.phase),
    "S": lambda c: c.S, "theta_d": lambda c: c.theta_d, "waypoint": lambda c: c.waypoint,
    "parked": lambda c: int(c.parked), "stop_reason": lambda c: int(c.stop_reason),
}


def _v(name, typ, causality, unit=""):
    return Variable(name, typ, causality, unit)


class ModelPlantUnit(_ModelUnit):
    """The plant model run in-process (no FMI): same variables as MamrPlant.fmu.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"plant"``).
    """

    _PARAMS = [f.name for f in fields(PlantParams)] + ["x0", "y0", "theta0"]
    _VARIABLES = tuple(
        [_v(n, "Real", "parameter") for n in _PARAMS]
        + [_v("F_d", "Real", "input", "N"), _v("brake_1", "Boolean", "input"),
           _v("brake_2", "Boolean", "input")]
        + [_v(n, "Real", "output") for n in
           ("x", "y", "theta", "u", "omega", "wheel_speed_1", "wheel_speed_2")])

    def __init__(self, name="plant"):
        self.name = name
        self.plant = None
        self._inputs = (0.0, False, False)

    def start(self, start_time, parameters):
        """Create the plant at its initial pose with the given parameters.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s]; not used (the plant has no
            time-dependent state).
        parameters : dict
            Fields of :class:`~mamr_cosim.model.PlantParams` and the initial pose
            ``x0``, ``y0``, ``theta0`` (default 0); others are left at their defaults.

        Raises
        ------
        ConfigError
            For a name that is not a parameter of the plant.
        """
        p = self._apply(parameters, self._PARAMS)
        pose = [float(p.pop(k, 0.0)) for k in ("x0", "y0", "theta0")]
        self.plant = Plant(PlantParams(**{k: float(v) for k, v in p.items()}), *pose)

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names among ``F_d``, ``brake_1``, ``brake_2``; an input not bound stays 0.
        outputs : sequence of str
            Names among ``x``, ``y``, ``theta``, ``u``, ``omega``, ``wheel_speed_1``,
            ``wheel_speed_2``.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of the plant.
        """
        super().bind(inputs, outputs)
        self._slots = _input_slots(inputs, ("F_d", "brake_1", "brake_2"))
        self._getters = [_PLANT_OUTPUTS[n] for n in outputs]

    def set_inputs(self, values):
        """Set the force and brake commands the next step applies.

        Parameters
        ----------
        values : sequence
            One value per bound input, in the order given to :meth:`bind`.
        """
        self._inputs = [values[i] if i is not None else 0 for i in self._slots]

    def do_step(self, t, h):
        """Integrate the plant over one communication step.

        Parameters
        ----------
        t : float
            Current communication point [s]; not used (the plant is time-invariant).
        h : float
            Communication step size [s].
        """
        F, b1, b2 = self._inputs
        self.plant.step(F, bool(b1), bool(b2), h)

    def get_outputs(self):
        """Values of the bound outputs, in the order given to :meth:`bind`.

        Returns
        -------
        list of float
        """
        p = self.plant
        return [g(p) for g in self._getters]

    def metadata(self):
        """What produced the results: the in-process model and the hash of its code.

        Returns
        -------
        dict
            ``{"kind": "in-process model", "model_hash": ...}``.
        """
        from .fmu_build import model_hash
        return {"kind": "in-process model", "model_hash": model_hash()}


class ModelControllerUnit(_ModelUnit):
    """The controller model run in-process (no FMI): same variables as SmcController.fmu.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"controller"``).
    """

    _PARAMS = [f.name for f in fields(ControllerParams)] + ["x_f", "y_f", "theta_f", "waypoints"]
    _VARIABLES = tuple(
        [_v(n, "String" if n == "waypoints" else "Real", "parameter") for n in _PARAMS]
        + [_v(n, "Real", "input") for n in ("x", "y", "theta")]
        + [_v("F_d", "Real", "output", "N"), _v("brake_1", "Boolean", "output"),
           _v("brake_2", "Boolean", "output"), _v("phase", "Integer", "output"),
           _v("S", "Real", "output"), _v("theta_d", "Real", "output", "rad"),
           _v("waypoint", "Integer", "output"),
           _v("parked", "Boolean", "output"), _v("stop_reason", "Integer", "output")])

    def __init__(self, name="controller"):
        self.name = name
        self.ctrl = None
        self._pose = (0.0, 0.0, 0.0)

    def start(self, start_time, parameters):
        """Create the controller with the given gains and target.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s]; not used here (the controller
            sees the time in :meth:`do_step`).
        parameters : dict
            Fields of :class:`~mamr_cosim.model.ControllerParams`, the target ``x_f``,
            ``y_f``, ``theta_f`` (default 2, 0, 0) and ``waypoints`` (a waypoint string;
            when given and not blank it is used instead of the target).

        Raises
        ------
        ConfigError
            For a name that is not a parameter of the controller.
        """
        p = self._apply(parameters, self._PARAMS)
        text = p.pop("waypoints", "")
        target = tuple(p.pop(k, d) for k, d in zip(("x_f", "y_f", "theta_f"), DEFAULT_TARGET, strict=True))
        self.ctrl = controller_from_settings(p, text, target)

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names among ``x``, ``y``, ``theta``; an input not bound stays 0.
        outputs : sequence of str
            Names among ``F_d``, ``brake_1``, ``brake_2``, ``phase``, ``S``, ``theta_d``,
            ``waypoint``, ``parked``, ``stop_reason``.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of the controller.
        """
        super().bind(inputs, outputs)
        self._slots = _input_slots(inputs, ("x", "y", "theta"))
        self._getters = [_CONTROLLER_OUTPUTS[n] for n in outputs]

    def set_inputs(self, values):
        """Set the measured pose the next step reacts to.

        Parameters
        ----------
        values : sequence of float
            One value per bound input, in the order given to :meth:`bind`.
        """
        self._pose = [values[i] if i is not None else 0.0 for i in self._slots]

    def do_step(self, t, h):
        """Update the controller's commands from the pose set last.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].
        """
        x, y, th = self._pose
        self.ctrl.update(t, x, y, th, h)

    def get_outputs(self):
        """Values of the bound outputs, in the order given to :meth:`bind`.

        Returns
        -------
        list
            Floats for ``F_d``, ``S``, ``theta_d``; integers for the others.
        """
        c = self.ctrl
        return [g(c) for g in self._getters]

    def metadata(self):
        """What produced the results: the in-process model and the hash of its code.

        Returns
        -------
        dict
            ``{"kind": "in-process model", "model_hash": ...}``.
        """
        from .fmu_build import model_hash
        return {"kind": "in-process model", "model_hash": model_hash()}
