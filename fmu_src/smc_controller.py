"""SmcController: FMI 2.0 co-simulation wrapper of mamr_cosim.model.SmcController."""

from fmu_src.slave_base import RobustSlave, register
from mamr_cosim.model import PHASE_DESCRIPTION, controller_from_settings
from mamr_cosim.model.controller import NO_FAULT_TIME
from mamr_cosim.model.interface import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    CONTROLLER_PARAMETERS,
    DEFAULT_TARGET_VALUES,
    MOVER_INPUTS,
    read_controller,
)
from mamr_cosim.model.params import CONTROLLER, MOVERS, OBSTACLES, WAYPOINTS

_GAINS = CONTROLLER.names


class SmcController(RobustSlave):
    """Sliding mode parking controller of the MAMR (measured pose in, drive and brakes out)."""

    author = "mamr-cosim"
    description = "SMC parking controller for the MAMR: sliding surfaces S1, S2; phases " + PHASE_DESCRIPTION
    units = {v.name: v.unit for v in (*CONTROLLER_PARAMETERS, *CONTROLLER_INPUTS, *CONTROLLER_OUTPUTS)
             if v.unit}
    finite_reals = (*_GAINS, *DEFAULT_TARGET_VALUES, "x", "y", "theta")
    finite_inputs = ("x", "y", "theta")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in DEFAULT_TARGET_VALUES.items():
            setattr(self, name, value)
        self.waypoints = WAYPOINTS.default
        self.obstacles = OBSTACLES.default
        self.movers = MOVERS.default
        for name, value in CONTROLLER.defaults().items():
            setattr(self, name, value)
        self.x, self.y, self.theta = 0.0, 0.0, 0.0
        for v in MOVER_INPUTS:
            setattr(self, v.name, 0.0)
        self.F_d, self.S, self.theta_d = 0.0, 0.0, 0.0
        self.brake_1, self.brake_2, self.parked = True, True, False
        self.phase, self.waypoint, self.stop_reason = 0, 0, 0
        self.fault, self.fault_time = 0, NO_FAULT_TIME
        register(self, (*CONTROLLER_PARAMETERS, *CONTROLLER_INPUTS, *CONTROLLER_OUTPUTS))

    def _make_model(self):
        return controller_from_settings({name: getattr(self, name) for name in _GAINS}, self.waypoints,
                                        tuple(getattr(self, name) for name in DEFAULT_TARGET_VALUES),
                                        self.obstacles, self.movers)

    def _step(self, current_time, step_size):
        tracked = [[getattr(self, v.name) for v in MOVER_INPUTS[5 * k:5 * k + 5]]
                   for k in range(len(self._model.tracked))]
        self._model.update(current_time, self.x, self.y, self.theta, step_size, tracked)

    def _publish(self):
        for v, value in zip(CONTROLLER_OUTPUTS, read_controller(self._model), strict=True):
            setattr(self, v.name, value)
