"""MocapSensor: FMI 2.0 co-simulation wrapper of mamr_cosim.model.MocapSensor."""

from dataclasses import fields

from mamr_cosim._fmu_src.slave_base import RobustSlave
from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real

from mamr_cosim.model import MocapSensor as SensorModel
from mamr_cosim.model import SensorParams

_PARAMETERS = {
    "frame_rate": ("Hz", "frames per second; frame k is taken at t = k / frame_rate"),
    "latency": ("s", "age of the pose a frame shows when it is taken"),
    "noise_xy": ("m", "standard deviation of the position noise, each axis"),
    "noise_theta": ("rad", "standard deviation of the heading noise"),
    "drop_probability": ("", "probability that a frame is lost (the previous value is kept)"),
}
_INPUTS = {
    "x_true": ("m", "true x of the centre of mass (from the plant)"),
    "y_true": ("m", "true y of the centre of mass (from the plant)"),
    "theta_true": ("rad", "true heading (from the plant)"),
}
_OUTPUTS = {
    "x": ("m", "measured x, held between frames"),
    "y": ("m", "measured y, held between frames"),
    "theta": ("rad", "measured heading, held between frames"),
    "frame_age": ("s", "age of the pose the held value shows (time since its frame plus latency)"),
}


class MocapSensor(RobustSlave):
    """Motion-capture sensor between the plant and the controller (sample and hold, latency, noise)."""

    author = "mamr-cosim"
    description = ("Motion-capture sensor: frames at k / frame_rate showing the pose of latency "
                   "seconds earlier, seeded Gaussian noise, dropped frames hold the last value")
    units = {**{k: u for k, (u, _) in _PARAMETERS.items()}, **{k: u for k, (u, _) in _INPUTS.items()},
             **{k: u for k, (u, _) in _OUTPUTS.items()}}
    initial_dependencies = {"x": ("x_true",), "y": ("y_true",), "theta": ("theta_true",)}
    finite_reals = (*_PARAMETERS, *_INPUTS)
    finite_inputs = tuple(_INPUTS)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = SensorParams()
        for name, (_, text) in _PARAMETERS.items():
            setattr(self, name, getattr(defaults, name))
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
        self.seed = defaults.seed
        self.register_variable(Integer("seed", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="seed of the noise and drop sequence"))
        for name, (_, text) in _INPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        for name, (_, text) in _OUTPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=text))
        self.frames_dropped = 0
        self.register_variable(Integer("frames_dropped", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="frames lost so far"))
        self._time = 0.0

    def _make_model(self):
        params = SensorParams(**{f.name: float(getattr(self, f.name)) for f in fields(SensorParams)
                                 if f.name != "seed"}, seed=int(self.seed))
        # before the first frame the sensor shows its inputs' values at initialisation
        return SensorModel(params, float(self.x_true), float(self.y_true), float(self.theta_true))

    def _step(self, current_time, step_size):
        # the inputs are the true pose at the start of the step; the outputs are the
        # value held at that instant (no look-ahead: a sampler before the controller)
        self._time = current_time
        self._model.update(current_time, self.x_true, self.y_true, self.theta_true)

    def _publish(self):
        s = self._model
        self.x, self.y, self.theta = s.x, s.y, s.theta
        self.frame_age = s.frame_age(self._time)
        self.frames_dropped = s.frames_dropped
