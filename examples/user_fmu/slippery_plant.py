"""SlipperyPlant: a user's own plant FMU with the same variables as MamrPlant, on a polished floor.

A pythonfmu slave that reuses the MAMR model code (bundled into the FMU as the
package ``slippery_model``, a copy of ``mamr_cosim/model``) with braked-wheel
friction about half the default.  ``examples/custom_plant_fmu.py`` builds it.
"""

from dataclasses import fields

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status
from slippery_model import Plant, PlantParams

FRICTION = {"mu_k": 0.35, "mu_s": 0.45}   # the defaults are 0.7 and 0.9
OUTPUTS = ("x", "y", "theta", "u", "omega", "wheel_speed_1", "wheel_speed_2")


class SlipperyPlant(Fmi2Slave):
    """MAMR plant with low braked-wheel friction (same inputs, outputs and parameters as MamrPlant)."""

    author = "an example user"
    description = "MAMR plant on a polished floor: braked-wheel friction mu_k=0.35, mu_s=0.45"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlantParams(**FRICTION)
        self._parameters = [f.name for f in fields(PlantParams)] + ["x0", "y0", "theta0"]
        self._text = text = {f.name for f in fields(PlantParams) if f.type in (str, "str")}   # the fault
        for name in self._parameters:
            setattr(self, name, getattr(defaults, name, 0.0))
            kind = String if name in text else Real
            self.register_variable(kind(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        self.F_d, self.brake_1, self.brake_2 = 0.0, False, False
        self.register_variable(Real("F_d", causality=Fmi2Causality.input))
        for name in ("brake_1", "brake_2"):
            self.register_variable(Boolean(name, causality=Fmi2Causality.input,
                                           variability=Fmi2Variability.discrete))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self._plant = None

    def exit_initialization_mode(self):
        try:
            params = PlantParams(**{f.name: getattr(self, f.name) if f.name in self._text
                                    else float(getattr(self, f.name)) for f in fields(PlantParams)})
            self._plant = Plant(params, self.x0, self.y0, self.theta0)
        except ValueError as exc:          # never let an exception reach the FMI host
            self.log(str(exc), Fmi2Status.error)
            return
        self._publish()

    def do_step(self, current_time, step_size):
        if self._plant is None:
            return False
        self._plant.step(self.F_d, bool(self.brake_1), bool(self.brake_2), step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._plant
        self.x, self.y, self.theta, self.u, self.omega = p.x, p.y, p.theta, p.u, p.omega
        self.wheel_speed_1, self.wheel_speed_2 = p.wheel_speeds
