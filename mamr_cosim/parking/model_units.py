"""The robot's in-process model units: the code of ``mamr_cosim.model`` behind the FMUs' variables.

``"model"`` in a unit spec stands for one of these (:func:`mamr_cosim.parking.unit_spec.make_unit`):
the same variables as MamrPlant.fmu, SmcController.fmu and MocapSensor.fmu (one table,
:mod:`mamr_cosim.model.interface`), bit-identical results, no FMI in between.
"""

from ..cosim.units import Unit, Variable, input_positions
from ..errors import ConfigError
from ..model import MocapSensor, ParameterError, Plant, PlantParams, SensorParams, controller_from_settings
from ..model.interface import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    CONTROLLER_PARAMETERS,
    DEFAULT_TARGET_VALUES,
    MOVER_INPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    PLANT_PARAMETERS,
    SENSOR_INPUTS,
    SENSOR_OUTPUTS,
    SENSOR_PARAMETERS,
    read_controller,
    read_plant,
    read_sensor,
)
from ..model.params import MOVERS, OBSTACLES, POSE, SENSOR, WAYPOINTS

__all__ = ["ModelControllerUnit", "ModelPlantUnit", "ModelSensorUnit", "unit_variables"]


def unit_variables(*tables):
    """The core's :class:`~mamr_cosim.cosim.units.Variable` of every variable the model's
    tables declare (:class:`~mamr_cosim.model.interface.Declared`), by name, in their order.

    Parameters
    ----------
    *tables : iterable of Declared
        Tables of :mod:`mamr_cosim.model.interface` (parameters, inputs, outputs).

    Returns
    -------
    dict of str to Variable
    """
    return {v.name: Variable(v.name, v.type, v.causality, v.unit, v.description, v.tunable)
            for table in tables for v in table}


class _ModelUnit(Unit):
    """Common part of the in-process units: the model object of ``mamr_cosim.model`` behind the
    variables of the matching FMU (one table, :mod:`mamr_cosim.model.interface`)."""

    can_reset = True
    can_save_state = True
    _VARIABLES = {}
    _READS = ()           # input names the model reads, in its own order
    _RESTING = ()         # value of each such input while it is not connected

    def __init__(self, name):
        self.name = name
        self.model = None
        self._parameters = {}
        self._inputs = list(self._RESTING)

    def variables(self):
        """All variables by name (:class:`Variable`), the same as the matching FMU's.

        Returns
        -------
        dict of str to Variable
            Every input, output and parameter of the unit.
        """
        return dict(self._VARIABLES)

    def start(self, start_time, parameters):
        """Create the model with the given parameters.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s]; not used.
        parameters : dict
            Parameter name -> value; others keep their defaults.

        Raises
        ------
        ConfigError
            For a name that is not a parameter of the unit.
        """
        self.check_names(parameters, "parameter")
        self._parameters = dict(parameters)
        try:
            self.model = self._make(self._parameters)
        except ParameterError as exc:
            raise ConfigError(f"unit '{self.name}': {exc}") from None
        self._inputs = list(self._RESTING)

    def reset(self, start_time, parameters):
        """Start again with new ``parameters`` (the in-process model has nothing to release).

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            As in :meth:`start`.
        """
        self.start(start_time, parameters)

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names of the inputs ``set_inputs`` takes, in order; an input not bound keeps
            its resting value (no force, brakes off; a pose of zeros).
        outputs : sequence of str
            Names of the outputs ``get_outputs`` returns, in order.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of this unit.
        """
        self.check_names(inputs, "input")
        self.check_names(outputs, "output")
        super().bind(inputs, outputs)
        self._slots = input_positions(inputs, self._READS)
        # the bound inputs are the model's first ones, in its order (all of them, or the pose
        # of a controller that tracks no mover): the values as they come, then the resting
        # values of the inputs not bound
        n = len(inputs)
        self._leading = n if self._slots == [*range(n), *[None] * (len(self._READS) - n)] else None
        self._rest = list(self._RESTING[n:])
        order = [v.name for v in self._VARIABLES.values() if v.causality == "output"]
        self._picks = [order.index(n) for n in outputs]
        # every output, in the table's order (as the execution binds them): no picking
        self._all = self._picks == list(range(len(order)))

    def set_inputs(self, values):
        """Set the inputs the next step reads.

        Parameters
        ----------
        values : sequence
            One value per bound input, in the order given to :meth:`bind`.
        """
        if len(values) == self._leading:
            self._inputs = [*values, *self._rest]
            return
        self._inputs = [values[i] if i is not None else r for i, r in zip(self._slots, self._RESTING,
                                                                          strict=True)]

    def get_outputs(self):
        """Values of the bound outputs, in the order given to :meth:`bind`.

        Returns
        -------
        list
            Floats for Reals, 0/1 for Booleans (as through FMI).
        """
        values = self._read(self.model)
        if self._all:
            return values
        return [values[i] for i in self._picks]

    def get_state(self):
        """The model's whole state and the inputs last set, as bytes.

        Returns
        -------
        bytes
        """
        import pickle

        return pickle.dumps((self.model.get_state(), list(self._inputs), dict(self._parameters)))

    def set_state(self, data):
        """Restore bytes from :meth:`get_state` of this unit.

        Parameters
        ----------
        data : bytes
            From :meth:`get_state`.
        """
        import pickle

        state, inputs, parameters = pickle.loads(data)
        self._parameters = parameters
        self.model = self._make(parameters)
        self.model.set_state(state)
        self._inputs = inputs

    def set_parameters(self, parameters):
        """Set tunable parameters between steps (the model is made again and keeps its state).

        Parameters
        ----------
        parameters : dict
            Tunable parameter name -> value.

        Raises
        ------
        ConfigError
            For a name that is not a tunable parameter.
        """
        for k in parameters:
            v = self._VARIABLES.get(k)
            if v is None or v.causality != "parameter" or not v.tunable:
                raise ConfigError(f"unit '{self.name}' has no tunable parameter named '{k}'")
        state = self.model.get_state()
        self._parameters = {**self._parameters, **parameters}
        self.model = self._make(self._parameters)
        self.model.set_state(state)

    def metadata(self):
        """What produced the results: the in-process model and the hash of its code.

        Returns
        -------
        dict
            ``{"kind": "in-process model", "model_hash": ...}``.
        """
        from ..fmu.build import model_hash
        return {"kind": "in-process model", "model_hash": model_hash()}


# plant parameters whose value is text (the fault), from the one table
_PLANT_TEXT = frozenset(v.name for v in PLANT_PARAMETERS if v.type == "String")


class ModelPlantUnit(_ModelUnit):
    """The plant model run in-process (no FMI): same variables as MamrPlant.fmu.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"plant"``).
    """

    _VARIABLES = unit_variables(PLANT_PARAMETERS, PLANT_INPUTS, PLANT_OUTPUTS)
    _READS = ("F_d", "brake_1", "brake_2")
    _RESTING = (0.0, False, False)
    _read = staticmethod(read_plant)

    def __init__(self, name="plant"):
        super().__init__(name)

    @staticmethod
    def _make(parameters):
        p = dict(parameters)
        pose = [float(p.pop(k, 0.0)) for k in POSE.names]
        return Plant(PlantParams(**{k: v if k in _PLANT_TEXT else float(v) for k, v in p.items()}), *pose)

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
        self.model.step(F, bool(b1), bool(b2), h)


class ModelControllerUnit(_ModelUnit):
    """The controller model run in-process (no FMI): same variables as SmcController.fmu.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"controller"``).
    """

    _VARIABLES = unit_variables(CONTROLLER_PARAMETERS, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)
    _READS = ("x", "y", "theta", *(v.name for v in MOVER_INPUTS))
    _RESTING = (0.0,) * (3 + len(MOVER_INPUTS))
    _read = staticmethod(read_controller)

    def __init__(self, name="controller"):
        super().__init__(name)

    @staticmethod
    def _make(parameters):
        p = dict(parameters)
        text = p.pop(WAYPOINTS.name, WAYPOINTS.default)
        obstacles = p.pop(OBSTACLES.name, OBSTACLES.default)
        movers = p.pop(MOVERS.name, MOVERS.default)
        target = tuple(p.pop(k, d) for k, d in DEFAULT_TARGET_VALUES.items())
        return controller_from_settings(p, text, target, obstacles, movers)

    def do_step(self, t, h):
        """Update the controller's commands from the pose set last.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].
        """
        inputs = self._inputs
        n = len(self.model.tracked)
        self.model.update(t, inputs[0], inputs[1], inputs[2], h,
                          [inputs[3 + 5 * k:8 + 5 * k] for k in range(n)])


class ModelSensorUnit(_ModelUnit):
    """The motion-capture sensor model run in-process (no FMI): same variables as MocapSensor.fmu.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"sensor"``).
    """

    _VARIABLES = unit_variables(SENSOR_PARAMETERS, SENSOR_INPUTS, SENSOR_OUTPUTS)
    _READS = ("x_true", "y_true", "theta_true")
    _RESTING = (0.0, 0.0, 0.0)

    def __init__(self, name="sensor"):
        super().__init__(name)
        self._time = 0.0

    @staticmethod
    def _make(parameters):
        p = {k: (int(v) if k == SENSOR.seed.name else float(v)) for k, v in parameters.items()}
        pose = [p.pop(k, 0.0) for k in ("x_true", "y_true", "theta_true")]
        return MocapSensor(SensorParams(**p), *pose)

    def start(self, start_time, parameters):
        """Create the sensor with the given parameters (frame rate, latency, noise, drops, seed).

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            Fields of :class:`~mamr_cosim.model.SensorParams`; the inputs ``x_true``,
            ``y_true``, ``theta_true`` may be given too: what the sensor shows before its
            first frame (as the FMU's start values).
        """
        inputs = {k: parameters[k] for k in self._READS if k in parameters}
        super().start(start_time, {k: v for k, v in parameters.items() if k not in inputs})
        if inputs:
            self._parameters.update(inputs)
            self.model = self._make(self._parameters)
        self._time = float(start_time)

    def _read(self, model):
        return read_sensor(model, self._time)

    def do_step(self, t, h):
        """Take the true pose at ``t``: a frame when one is due, else hold.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].
        """
        self._time = t
        self.model.update(t, *self._inputs)
