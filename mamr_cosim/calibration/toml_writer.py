"""The fitted values as a parameter file (``--params``): ``[plant]``, the controller's geometry."""

from ..model.params import CONTROLLER, PLANT
from .parameters import SENSOR_OFFSET

#: plant parameter -> the controller parameter that assumes it (the braked wheels' position;
#: the fault monitor takes the controller's, :func:`~mamr_cosim.model.controller.monitor_params`)
CONTROLLER_GEOMETRY = {PLANT.alpha.name: CONTROLLER.alpha.name, PLANT.b.name: CONTROLLER.b.name}


def plant_toml(result, sources=()):
    """A ``[plant]`` section with the fitted values (and the fixed ones not at their defaults).

    A fitted rigid-body point (``body_x``, ``body_y``) goes to a ``[sensor]`` section.

    When the fit has the robot's geometry (``alpha`` or ``b`` fitted, or set by the runs or
    ``--params``), a ``[controller]`` section sets the geometry the controller assumes to the
    plant's, so that the controller (its slip test, the pivot end points, the fault monitor)
    drives the calibrated robot, not the default one.

    Parameters
    ----------
    result : CalibrationResult
    sources : sequence of str, optional
        What was fitted from (written as a comment).

    Returns
    -------
    str
        TOML text usable with ``--params``.
    """
    lines = ["# plant parameters fitted by mamr-cosim calibrate"]
    for s in sources:
        lines.append(f"# from {s}")
    def fitted(p):
        return f"{p.name} = {p.value!r}  # +- {p.half_width:.3g} (95 %), started at {p.initial!r}"

    lines.append("[plant]")
    lines += [fitted(p) for p in result.parameters if p.name not in SENSOR_OFFSET]
    for k, v in result.fixed.items():
        value = repr(v) if isinstance(v, str) else repr(float(v))
        lines.append(f"{k} = {value}  # not fitted")
    offset = [fitted(p) for p in result.parameters if p.name in SENSOR_OFFSET]
    if offset:
        lines += ["", "[sensor]", "# the rigid body's point, from the centre of mass"] + offset
    known = {p.name for p in result.parameters} | set(result.fixed)
    if known & set(CONTROLLER_GEOMETRY):
        lines += ["", "[controller]", "# the geometry the controller assumes: the calibrated robot's"]
        for plant_name, name in CONTROLLER_GEOMETRY.items():
            lines.append(f"{name} = {float(result.values[plant_name])!r}  # plant.{plant_name}")
    return "\n".join(lines) + "\n"
