"""MocapSensor: FMI 2.0 co-simulation wrapper of mamr_cosim.model.MocapSensor."""

from fmu_src.slave_base import RobustSlave, register
from mamr_cosim.model import MocapSensor as SensorModel
from mamr_cosim.model import SensorParams
from mamr_cosim.model.interface import SENSOR_INPUTS, SENSOR_OUTPUTS, SENSOR_PARAMETERS, read_sensor
from mamr_cosim.model.params import SENSOR

_REALS = tuple(p.name for p in SENSOR if p.type == "Real")
_INTEGERS = tuple(p.name for p in SENSOR if p.type == "Integer")


class MocapSensor(RobustSlave):
    """Motion-capture sensor between the plant and the controller (sample and hold, latency, noise)."""

    author = "mamr-cosim"
    description = ("Motion-capture sensor: frames at k / frame_rate showing the pose of latency "
                   "seconds earlier, seeded Gaussian noise, dropped frames hold the last value")
    units = {v.name: v.unit for v in (*SENSOR_PARAMETERS, *SENSOR_INPUTS, *SENSOR_OUTPUTS) if v.unit}
    initial_dependencies = {"x": ("x_true",), "y": ("y_true",), "theta": ("theta_true",)}
    finite_reals = (*_REALS, *(v.name for v in SENSOR_INPUTS))
    finite_inputs = tuple(v.name for v in SENSOR_INPUTS)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in SENSOR.defaults().items():
            setattr(self, name, value)
        for v in (*SENSOR_INPUTS, *SENSOR_OUTPUTS):
            setattr(self, v.name, 0 if v.type == "Integer" else 0.0)
        register(self, (*SENSOR_PARAMETERS, *SENSOR_INPUTS, *SENSOR_OUTPUTS))
        self._time = 0.0

    def _make_model(self):
        params = SensorParams(**{name: float(getattr(self, name)) for name in _REALS},
                              **{name: int(getattr(self, name)) for name in _INTEGERS})
        # before the first frame the sensor shows its inputs' values at initialisation
        return SensorModel(params, float(self.x_true), float(self.y_true), float(self.theta_true))

    def _step(self, current_time, step_size):
        # the inputs are the true pose at the start of the step; the outputs are the
        # value held at that instant (no look-ahead: a sampler before the controller)
        self._time = current_time
        self._model.update(current_time, self.x_true, self.y_true, self.theta_true)

    def _publish(self):
        for v, value in zip(SENSOR_OUTPUTS, read_sensor(self._model, self._time), strict=True):
            setattr(self, v.name, value)
