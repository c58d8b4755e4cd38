"""MocapSensor: FMI 2.0 co-simulation wrapper of mamr_cosim.model.MocapSensor."""

from dataclasses import fields

from mamr_cosim._fmu_src.slave_base import RobustSlave
from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real

from mamr_cosim.model import MocapSensor as SensorModel
from mamr_cosim.model import SensorParams
from mamr_cosim.model.sensor import VARIABLES

_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}
_INPUTS = tuple(n for n, v in VARIABLES.items() if v[0] == "input")


class MocapSensor(RobustSlave):
    """Motion-capture sensor between the plant and the controller (sample and hold, latency, noise)."""

    author = "mamr-cosim"
    description = ("Motion-capture sensor: frames at k / frame_rate showing the pose of latency "
                   "seconds earlier, seeded Gaussian noise, dropped frames hold the last value")
    units = {n: v[2] for n, v in VARIABLES.items() if v[2]}
    initial_dependencies = {"x": ("x_true",), "y": ("y_true",), "theta": ("theta_true",)}
    finite_reals = tuple(n for n, v in VARIABLES.items() if v[1] == "Real" and v[0] != "output")
    finite_inputs = _INPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = SensorParams()
        for name, (causality, typ, _, text) in VARIABLES.items():
            setattr(self, name, getattr(defaults, name) if causality == "parameter"
                    else 0 if typ == "Integer" else 0.0)
            kind = Real if typ == "Real" else Integer
            variability = (Fmi2Variability.fixed if causality == "parameter"
                           else Fmi2Variability.discrete if typ == "Integer" else None)
            extra = {"variability": variability} if variability is not None else {}
            self.register_variable(kind(name, causality=_CAUSALITY[causality], description=text, **extra))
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
