"""The motion-capture sensor run in-process (no FMI): same variables and values as MocapSensor.fmu."""

from .errors import ConfigError
from .model import MocapSensor, ParameterError, SensorParams
from .model.sensor import VARIABLES
from .units import Unit, Variable

_INPUTS = tuple(n for n, v in VARIABLES.items() if v[0] == "input")
_PARAMS = tuple(n for n, v in VARIABLES.items() if v[0] == "parameter")
_OUTPUTS = {
    "x": lambda s, t: s.x, "y": lambda s, t: s.y, "theta": lambda s, t: s.theta,
    "frame_age": lambda s, t: s.frame_age(t), "frames_dropped": lambda s, t: s.frames_dropped,
}


class ModelSensorUnit(Unit):
    """The sensor model as a unit: inputs ``x_true, y_true, theta_true``, outputs the measured pose.

    Parameters
    ----------
    name : str, optional
        Instance name (default ``"sensor"``).
    """

    _VARIABLES = tuple(Variable(n, typ, causality, unit, text)
                       for n, (causality, typ, unit, text) in VARIABLES.items())

    def __init__(self, name="sensor"):
        self.name = name
        self.sensor = None
        self._pose = [0.0, 0.0, 0.0]
        self._t = 0.0

    def variables(self):
        """All variables by name (:class:`~mamr_cosim.units.Variable`), as MocapSensor.fmu's.

        Returns
        -------
        dict of str to Variable
        """
        return {v.name: v for v in self._VARIABLES}

    def start(self, start_time, parameters):
        """Create the sensor with the given parameters.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            Fields of :class:`~mamr_cosim.model.SensorParams`, and start values of the
            inputs (the value shown before the first step, as the FMU's).

        Raises
        ------
        ConfigError
            For a name that is not a parameter or input, or a value the sensor cannot use.
        """
        values = {}
        for k, v in parameters.items():
            if k in _INPUTS:
                self._pose[_INPUTS.index(k)] = float(v)
            elif k in _PARAMS:
                values[k] = int(v) if k == "seed" else float(v)
            else:
                raise ConfigError(f"unit '{self.name}' has no parameter named '{k}'")
        try:
            params = SensorParams(**values)
        except ParameterError as exc:
            raise ConfigError(f"unit '{self.name}': {exc}") from None
        self.sensor = MocapSensor(params, *self._pose)
        self._t = start_time

    def bind(self, inputs, outputs):
        """Fix the inputs and outputs the master exchanges, in order.

        Parameters
        ----------
        inputs : sequence of str
            Names among ``x_true``, ``y_true``, ``theta_true``.
        outputs : sequence of str
            Names among ``x``, ``y``, ``theta``, ``frame_age``, ``frames_dropped``.

        Raises
        ------
        ConfigError
            When a name is not an input (or output) of the sensor.
        """
        for names, causality in ((inputs, "input"), (outputs, "output")):
            for n in names:
                if n not in VARIABLES or VARIABLES[n][0] != causality:
                    raise ConfigError(f"unit '{self.name}' has no {causality} named '{n}'")
        super().bind(inputs, outputs)
        self._slots = [list(inputs).index(n) if n in inputs else None for n in _INPUTS]
        self._getters = [_OUTPUTS[n] for n in outputs]

    def set_inputs(self, values):
        """Set the true pose the next step records.

        Parameters
        ----------
        values : sequence of float
            One value per bound input, in the order given to :meth:`bind`.
        """
        for i, slot in enumerate(self._slots):
            if slot is not None:
                self._pose[i] = float(values[slot])

    def do_step(self, t, h):
        """Record the true pose at ``t`` and take the frames due by then.

        Parameters
        ----------
        t : float
            Current communication point [s]: the time of the inputs.
        h : float
            Communication step size [s]; not used (the output is the value held at ``t``).
        """
        self._t = t
        self.sensor.update(t, *self._pose)

    def get_outputs(self):
        """Values of the bound outputs, in the order given to :meth:`bind`.

        Returns
        -------
        list
        """
        s, t = self.sensor, self._t
        return [g(s, t) for g in self._getters]

    def get_state(self):
        """The sensor's state and its inputs (restored by :meth:`set_state`).

        Returns
        -------
        tuple
        """
        return (self.sensor.get_state(), tuple(self._pose), self._t)

    def set_state(self, state):
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : tuple
            As returned by :meth:`get_state` of a unit with the same parameters.
        """
        sensor, pose, self._t = state
        self.sensor.set_state(sensor)
        self._pose = list(pose)

    def metadata(self):
        """What produced the results: the in-process model and the hash of its code.

        Returns
        -------
        dict
            ``{"kind": "in-process model", "model_hash": ...}``.
        """
        from .fmu_build import model_hash
        return {"kind": "in-process model", "model_hash": model_hash()}
