"""SmcController: FMI 2.0 co-simulation wrapper of mamr_cosim.model.SmcController."""

from dataclasses import fields

from mamr_cosim._fmu_src.slave_base import RobustSlave
from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String

from mamr_cosim.model import (
    DEFAULT_TARGET,
    PHASE_DESCRIPTION,
    STOP_REASON_DESCRIPTION,
    ControllerParams,
    controller_from_settings,
)

_GAIN_UNITS = {
    "lambda1": "1/s", "lambda2": "1/s", "Kp": "N/rad", "Kd": "N.s/rad", "K1": "N/m",
    "K2": "N.s/m", "F_slide": "N", "F_min": "N", "F_max": "N", "F_reach_max": "N",
    "v_max": "m/s", "a_halt": "m/s2", "lookahead": "m", "approach_distance": "m",
    "pivot_error_max": "rad", "alpha": "m", "b": "m",
    "heading_tol": "rad", "park_heading_tol": "rad", "via_heading_tol": "rad", "rate_tol": "rad/s",
    "position_tol": "m",
    "halt_margin": "m", "v_stop": "m/s", "line_tol": "m", "hold_time": "s", "rate_filter": "s",
    "v_guard": "m/s", "slip_dist": "m", "slip_factor": "", "F_pivot_min": "N", "adapt_time": "s",
    "free_band": "rad/s", "lateral_tol": "m", "max_replans": "", "stop_window": "s",
    "a_ramp": "m/s2", "brake_dwell": "s", "v_coast": "m/s", "pivot_shift_max": "m",
}


def _gain_descriptions():
    """First sentence of each parameter's entry in the ControllerParams docstring."""
    lines = (ControllerParams.__doc__ or "").splitlines()
    out = {}
    for i, line in enumerate(lines):
        names = [n.strip() for n in line.split(":")[0].split(",")]
        if ":" in line and all(n in _GAIN_UNITS for n in names) and i + 1 < len(lines):
            for n in names:
                out[n] = lines[i + 1].strip()
    return out


class SmcController(RobustSlave):
    """Sliding mode parking controller of the MAMR (measured pose in, drive and brakes out)."""

    author = "mamr-cosim"
    description = "SMC parking controller for the MAMR: sliding surfaces S1, S2; phases " + PHASE_DESCRIPTION
    units = {**_GAIN_UNITS, "x": "m", "y": "m", "theta": "rad", "F_d": "N", "S": "rad/s", "theta_d": "rad",
             "x_f": "m", "y_f": "m", "theta_f": "rad"}
    finite_reals = (*(f.name for f in fields(ControllerParams)), "x_f", "y_f", "theta_f", "x", "y", "theta")
    finite_inputs = ("x", "y", "theta")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x_f, self.y_f, self.theta_f = DEFAULT_TARGET
        self.waypoints = ""
        for name, text in (("x_f", "target x"), ("y_f", "target y"), ("theta_f", "target heading")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
        self.register_variable(String(
            "waypoints", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="targets 'x,y,deg[,fwd|back];...' in metres and degrees; "
                        "overrides x_f, y_f, theta_f when set"))
        defaults = ControllerParams()
        text = _gain_descriptions()
        for f in fields(ControllerParams):
            setattr(self, f.name, getattr(defaults, f.name))
            # gains may change between steps (tunable), e.g. in a branched run
            self.register_variable(Real(f.name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable,
                                        description=text.get(f.name, f.name),
                                        setter=self._tunable_setter(f.name)))
        self.x, self.y, self.theta = 0.0, 0.0, 0.0
        for name, text in (("x", "measured x"), ("y", "measured y"), ("theta", "measured heading")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        self.F_d, self.S, self.theta_d = 0.0, 0.0, 0.0
        self.brake_1, self.brake_2, self.parked = True, True, False
        self.phase, self.waypoint = 0, 0
        self.register_variable(Real("F_d", causality=Fmi2Causality.output,
                                    description="drive force command along x_r"))
        self.register_variable(Boolean("brake_1", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="Brake 1 (left wheel) on"))
        self.register_variable(Boolean("brake_2", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="Brake 2 (right wheel) on"))
        self.register_variable(Integer("phase", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="controller phase: " + PHASE_DESCRIPTION))
        self.register_variable(Real("S", causality=Fmi2Causality.output,
                                    description="value of the active sliding surface de/dt + lambda e"))
        self.register_variable(Real("theta_d", causality=Fmi2Causality.output,
                                    description="desired heading of the active sliding surface"))
        self.register_variable(Integer("waypoint", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="index of the active waypoint, from 0"))
        self.register_variable(Boolean("parked", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="true once the last waypoint is reached"))
        self.stop_reason = 0
        self.register_variable(Integer("stop_reason", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="why the controller stopped the robot: "
                                                   + STOP_REASON_DESCRIPTION))

    def _make_model(self):
        return controller_from_settings({f.name: getattr(self, f.name) for f in fields(ControllerParams)},
                                        self.waypoints, (self.x_f, self.y_f, self.theta_f))

    def _step(self, current_time, step_size):
        self._model.update(current_time, self.x, self.y, self.theta, step_size)

    def _publish(self):
        c = self._model
        self.F_d, self.brake_1, self.brake_2, self.S = c.F_d, c.brake_left, c.brake_right, c.S
        self.theta_d = c.theta_d
        self.phase, self.waypoint, self.parked = int(c.phase), c.waypoint, c.parked
        self.stop_reason = int(c.stop_reason)
