"""The parameters a fit may name (the plant's, the rigid body's point), their defaults, a checked PlantParams.

The rigid body's point off the centre of mass (``body_x``, ``body_y`` of
:class:`~mamr_cosim.model.SensorParams`) is no plant parameter, but it moves every measured
position: the fit may name it like a plant parameter, and the replayed poses are then that
point's (:func:`observed`).
"""

from dataclasses import fields

from ..errors import ConfigError
from ..model import ParameterError, PlantParams
from ..model.geometry import body_point
from ..model.params import SENSOR

#: the sensor parameters a fit may name: the rigid body's point, from the centre of mass [m]
SENSOR_OFFSET = (SENSOR.body_x.name, SENSOR.body_y.name)


def plant_parameter_names():
    """Names of the plant parameters (the fields of :class:`~mamr_cosim.model.PlantParams`).

    Returns
    -------
    list of str
    """
    return [f.name for f in fields(PlantParams)]


def fittable_names():
    """Names a fit may name: the plant parameters, then :data:`SENSOR_OFFSET`.

    Returns
    -------
    list of str
    """
    return plant_parameter_names() + list(SENSOR_OFFSET)


def default_values():
    """Every fittable parameter's default value (the sensor offset's: 0, the centre of mass).

    Returns
    -------
    dict
        Parameter name -> the value of a default :class:`~mamr_cosim.model.PlantParams`,
        and of :data:`SENSOR_OFFSET`.
    """
    values = {f.name: getattr(PlantParams(), f.name) for f in fields(PlantParams)}
    values.update({n: getattr(SENSOR, n).default for n in SENSOR_OFFSET})
    return values


def plant_values(values):
    """The plant parameters of ``values`` (the sensor offset left out).

    Parameters
    ----------
    values : dict

    Returns
    -------
    dict
    """
    return {k: v for k, v in values.items() if k not in SENSOR_OFFSET}


def observed(poses, values):
    """Centre-of-mass poses as the sensor reports them: the rigid body's point of ``values``.

    Parameters
    ----------
    poses : list of tuple
        ``(x, y, theta)`` of the centre of mass.
    values : dict
        Parameter values; :data:`SENSOR_OFFSET` missing or 0: the poses as they are.

    Returns
    -------
    list of tuple
    """
    bx, by = (float(values.get(n, 0.0)) for n in SENSOR_OFFSET)
    if not (bx or by):
        return poses
    return [body_point(x, y, th, bx, by) + (th,) for x, y, th in poses]


def make_params(values):
    """PlantParams from a dict of values (unknown names refused, the sensor offset left out).

    Parameters
    ----------
    values : dict
        Parameter name -> value.

    Returns
    -------
    PlantParams

    Raises
    ------
    ConfigError
        For an unknown name or a value the model refuses.
    """
    known = set(fittable_names())
    for k in values:
        if k not in known:
            raise ConfigError(f"'{k}' is not a plant parameter; known: {', '.join(plant_parameter_names())}")
    try:
        plant = plant_values(values)
        return PlantParams(**{k: v if isinstance(v, str) else float(v) for k, v in plant.items()})
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"plant parameters: {exc}") from None


def read_params_file(path):
    """The ``[plant]`` section of a parameter file (:func:`mamr_cosim.params_file.load_params`).

    Parameters
    ----------
    path : str or Path
        A TOML parameter file; its other sections are checked but not used here.

    Returns
    -------
    dict
        Plant parameter name -> value.
    """
    from ..params_file import load_params

    return dict(load_params(path).get("plant", {}))
