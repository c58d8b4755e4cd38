"""The plant parameters by name: which there are, their defaults, a checked PlantParams, a file's values."""

from dataclasses import fields

from ..errors import ConfigError
from ..model import ParameterError, PlantParams


def plant_parameter_names():
    """Names of the plant parameters (the fields of :class:`~mamr_cosim.model.PlantParams`).

    Returns
    -------
    list of str
    """
    return [f.name for f in fields(PlantParams)]


def default_values():
    """Every plant parameter's default value.

    Returns
    -------
    dict
        Parameter name -> the value of a default :class:`~mamr_cosim.model.PlantParams`.
    """
    return {f.name: getattr(PlantParams(), f.name) for f in fields(PlantParams)}


def make_params(values):
    """PlantParams from a dict of values (unknown names refused).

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
    known = set(plant_parameter_names())
    for k in values:
        if k not in known:
            raise ConfigError(f"'{k}' is not a plant parameter; known: {', '.join(plant_parameter_names())}")
    try:
        return PlantParams(**{k: v if isinstance(v, str) else float(v) for k, v in values.items()})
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
