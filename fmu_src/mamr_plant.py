"""MamrPlant: FMI 2.0 co-simulation wrapper of mamr_cosim.model.Plant."""

from fmu_src.slave_base import RobustSlave, register
from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.model.interface import PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMETERS, read_plant
from mamr_cosim.model.params import PLANT, POSE

_POSE = POSE.names
_PHYSICAL = PLANT.names
_TEXT = tuple(p.name for p in PLANT if p.type == "String")


class MamrPlant(RobustSlave):
    """Mixed conventional/braking actuation mobile robot: 2-DOF nonholonomic plant."""

    author = "mamr-cosim"
    description = ("MAMR plant: omni drive wheel and two ON/OFF-braked wheels, Coulomb "
                   "friction by velocity-level time stepping")
    units = {v.name: v.unit for v in (*PLANT_PARAMETERS, *PLANT_INPUTS, *PLANT_OUTPUTS) if v.unit}
    # each pose output starts at its start-pose parameter
    initial_dependencies = {out: (start,) for out, start in zip(("x", "y", "theta"), POSE.names, strict=True)}
    finite_reals = (*(v.name for v in PLANT_PARAMETERS if v.type == "Real"), "F_d")
    finite_inputs = ("F_d",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in (PLANT + POSE).defaults().items():
            setattr(self, name, value)
        self.F_d, self.brake_1, self.brake_2 = 0.0, False, False
        for v in PLANT_OUTPUTS:
            setattr(self, v.name, 0.0)
        register(self, (*PLANT_PARAMETERS, *PLANT_INPUTS, *PLANT_OUTPUTS))

    def _make_model(self):
        params = PlantParams(**{name: getattr(self, name) if name in _TEXT else float(getattr(self, name))
                                for name in _PHYSICAL})
        return Plant(params, *(float(getattr(self, name)) for name in _POSE))

    def _step(self, current_time, step_size):
        self._model.step(self.F_d, bool(self.brake_1), bool(self.brake_2), step_size)

    def _publish(self):
        for v, value in zip(PLANT_OUTPUTS, read_plant(self._model), strict=True):
            setattr(self, v.name, value)
