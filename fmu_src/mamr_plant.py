"""MamrPlant: FMI 2.0 co-simulation wrapper of mamr_cosim.model.Plant."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

from mamr_cosim.model import Plant, PlantParams

_PARAMETERS = {
    "m": ("kg", "total mass"),
    "I": ("kg.m2", "yaw inertia about the centre of mass"),
    "alpha": ("m", "body x of the braked-wheel axle (negative: behind the CoM)"),
    "b": ("m", "half track; Brake 1 (left) at y_r=+b, Brake 2 (right) at y_r=-b"),
    "mu_k": ("", "kinetic friction coefficient of a braked wheel"),
    "mu_s": ("", "static friction coefficient of a braked wheel (>= mu_k)"),
    "g": ("m/s2", "gravity"),
    "F_max": ("N", "drive force saturation"),
    "F_deadzone": ("N", "drive commands of smaller magnitude give no force"),
    "substep": ("s", "largest integration substep"),
}
_OUTPUTS = {
    "x": ("m", "x of the centre of mass, global frame"),
    "y": ("m", "y of the centre of mass, global frame"),
    "theta": ("rad", "heading from the global x axis, counter-clockwise"),
    "u": ("m/s", "forward speed of the centre of mass along x_r"),
    "omega": ("rad/s", "yaw rate"),
    "wheel_speed_1": ("m/s", "speed of the left (Brake 1) wheel contact along x_r"),
    "wheel_speed_2": ("m/s", "speed of the right (Brake 2) wheel contact along x_r"),
}


class MamrPlant(Fmi2Slave):
    """Mixed conventional/braking actuation mobile robot: 2-DOF nonholonomic plant."""

    author = "mamr-cosim"
    description = ("MAMR plant: omni drive wheel and two ON/OFF-braked wheels, Coulomb "
                   "friction by velocity-level time stepping")
    units = {**{k: u for k, (u, _) in _PARAMETERS.items()},
             **{k: u for k, (u, _) in _OUTPUTS.items()},
             "F_d": "N", "x0": "m", "y0": "m", "theta0": "rad"}
    initial_dependencies = {"x": ("x0",), "y": ("y0",), "theta": ("theta0",)}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlantParams()
        for name, (_, text) in _PARAMETERS.items():
            setattr(self, name, getattr(defaults, name))
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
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
        self._plant = None

    def _publish(self):
        p = self._plant
        self.x, self.y, self.theta, self.u, self.omega = p.x, p.y, p.theta, p.u, p.omega
        self.wheel_speed_1, self.wheel_speed_2 = p.wheel_speeds

    def exit_initialization_mode(self):
        try:
            params = PlantParams(**{name: float(getattr(self, name)) for name in _PARAMETERS})
            self._plant = Plant(params, self.x0, self.y0, self.theta0)
        except ValueError as exc:
            self.log(str(exc), Fmi2Status.error)
            raise
        self._publish()

    def do_step(self, current_time, step_size):
        try:
            self._plant.step(self.F_d, self.brake_1, self.brake_2, step_size)
        except ValueError as exc:
            self.log(f"t={current_time:g}: {exc}", Fmi2Status.error)
            raise
        self._publish()
        return True
