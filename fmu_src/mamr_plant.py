"""MamrPlant: FMI 2.0 co-simulation wrapper of mamr_cosim.model.Plant."""

from mamr_cosim._fmu_src.slave_base import RobustSlave
from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Real

from mamr_cosim.model import Plant, PlantParams

_PARAMETERS = {
    "m": ("kg", "total mass"),
    "I": ("kg.m2", "yaw inertia about the centre of mass"),
    "alpha": ("m", "body x of the braked-wheel axle (negative: behind the CoM)"),
    "b": ("m", "half track; Brake 1 (left) at y_r=+b, Brake 2 (right) at y_r=-b"),
    "mu_k": ("", "kinetic friction coefficient of a braked wheel (both, unless mu_k_1, mu_k_2 set)"),
    "mu_s": ("", "static friction coefficient of a braked wheel (>= mu_k; both, unless mu_s_1, mu_s_2 set)"),
    "g": ("m/s2", "gravity"),
    "F_max": ("N", "drive force saturation"),
    "F_deadzone": ("N", "drive commands of smaller magnitude give no force"),
    "substep": ("s", "largest integration substep"),
    "v_noload": ("m/s", "drive no-load speed: force available along the motion falls linearly "
                        "to 0 at this speed; 0: no limit"),
    "tau_motor": ("s", "time constant of the first-order lag of the drive force; 0: instant"),
    "brake_delay_on": ("s", "delay from a brake-on command to the brake gripping"),
    "brake_delay_off": ("s", "delay from a brake-off command to the brake letting go"),
    "mu_k_1": ("", "kinetic friction of the Brake 1 (left) wheel; -1: use mu_k"),
    "mu_s_1": ("", "static friction of the Brake 1 (left) wheel; -1: use mu_s"),
    "mu_k_2": ("", "kinetic friction of the Brake 2 (right) wheel; -1: use mu_k"),
    "mu_s_2": ("", "static friction of the Brake 2 (right) wheel; -1: use mu_s"),
    "c_roll": ("", "rolling resistance of a wheel whose brake is off (force c_roll m g / 3)"),
}
# may change between steps (floor and drive conditions), e.g. in a branched run
_TUNABLE = ("mu_k", "mu_s", "mu_k_1", "mu_s_1", "mu_k_2", "mu_s_2", "c_roll", "F_max", "F_deadzone")
_OUTPUTS = {
    "x": ("m", "x of the centre of mass, global frame"),
    "y": ("m", "y of the centre of mass, global frame"),
    "theta": ("rad", "heading from the global x axis, counter-clockwise"),
    "u": ("m/s", "forward speed of the centre of mass along x_r"),
    "omega": ("rad/s", "yaw rate"),
    "wheel_speed_1": ("m/s", "speed of the left (Brake 1) wheel contact along x_r"),
    "wheel_speed_2": ("m/s", "speed of the right (Brake 2) wheel contact along x_r"),
}


class MamrPlant(RobustSlave):
    """Mixed conventional/braking actuation mobile robot: 2-DOF nonholonomic plant."""

    author = "mamr-cosim"
    description = ("MAMR plant: omni drive wheel and two ON/OFF-braked wheels, Coulomb "
                   "friction by velocity-level time stepping")
    units = {**{k: u for k, (u, _) in _PARAMETERS.items()},
             **{k: u for k, (u, _) in _OUTPUTS.items()},
             "F_d": "N", "x0": "m", "y0": "m", "theta0": "rad"}
    initial_dependencies = {"x": ("x0",), "y": ("y0",), "theta": ("theta0",)}
    finite_reals = (*_PARAMETERS, "x0", "y0", "theta0", "F_d")
    finite_inputs = ("F_d",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlantParams()
        for name, (_, text) in _PARAMETERS.items():
            setattr(self, name, getattr(defaults, name))
            tunable = name in _TUNABLE
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, description=text,
                variability=Fmi2Variability.tunable if tunable else Fmi2Variability.fixed,
                setter=self._tunable_setter(name) if tunable else None))
        self.x0, self.y0, self.theta0 = 0.0, 0.0, 0.0
        for name, text in (("x0", "initial x"), ("y0", "initial y"), ("theta0", "initial heading")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
        self.F_d = 0.0
        self.brake_1 = False
        self.brake_2 = False
        self.register_variable(Real("F_d", causality=Fmi2Causality.input,
                                    description="drive force command along x_r"))
        self.register_variable(Boolean("brake_1", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete,
                                       description="Brake 1 (left wheel) on"))
        self.register_variable(Boolean("brake_2", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete,
                                       description="Brake 2 (right wheel) on"))
        for name, (_, text) in _OUTPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=text))

    def _make_model(self):
        params = PlantParams(**{name: float(getattr(self, name)) for name in _PARAMETERS})
        return Plant(params, float(self.x0), float(self.y0), float(self.theta0))

    def _step(self, current_time, step_size):
        self._model.step(self.F_d, bool(self.brake_1), bool(self.brake_2), step_size)

    def _publish(self):
        p = self._model
        self.x, self.y, self.theta, self.u, self.omega = p.x, p.y, p.theta, p.u, p.omega
        self.wheel_speed_1, self.wheel_speed_2 = p.wheel_speeds
