"""Parameter sets as TOML files: one section per unit, ``[plant]``, ``[controller]``, ``[sensor]``.

A parameter file describes a robot and its rig (physics, gains, sensing), not a manoeuvre:
start pose, target and waypoints come from the scenario or the command line.  Values are
SI throughout, angles in radians, exactly as the FMU parameters (no ``*_deg`` keys)::

    [plant]
    tau_motor = 0.01        # s
    brake_delay_on = 0.025  # s

    [sensor]
    latency = 0.008         # s

:func:`load_params` returns ``{unit: {name: value}}``; :func:`merge_params` puts
``--set``-style overrides on top (they win); :func:`check_params` builds each unit's
parameter object from the values so that a bad value fails with one line naming the
file and the section.
"""

import difflib
from pathlib import Path

from .errors import ConfigError
from .model import ControllerParams, ParameterError, PlantParams, SensorParams
from .model.params import POSE, TARGET, WAYPOINTS, table_of

# section -> the parameter set of the standard unit of that name
UNIT_PARAMETERS = {"plant": PlantParams, "controller": ControllerParams, "sensor": SensorParams}
# section -> every parameter the standard unit's FMU has (a manoeuvre's pose and target too)
UNIT_TABLES = {"plant": table_of(PlantParams) + POSE,
               "controller": TARGET + (WAYPOINTS,) + table_of(ControllerParams),
               "sensor": table_of(SensorParams)}
_TYPES = {p.name: p.type for table in UNIT_TABLES.values() for p in table}
# parameters whose value is text, not a number
TEXT_PARAMETERS = {name for name, kind in _TYPES.items() if kind == "String"}


def parameter_names(unit):
    """Names a section may hold: the fields of ``UNIT_PARAMETERS[unit]``.

    Parameters
    ----------
    unit : str
        A section of :data:`UNIT_PARAMETERS`.
    """
    return list(table_of(UNIT_PARAMETERS[unit]).names)


def _toml():
    try:
        import tomllib
    except ImportError:  # Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise ConfigError("parameter files need Python 3.11 (tomllib) or the tomli package") from None
    return tomllib


def parse_params(text, source="<params>", units=None):
    """Parse parameter-file TOML text into ``{unit: {name: value}}``, names and types checked.

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        Name of the file, for messages.
    units : dict, optional
        Section -> the parameter names it may hold (default: the standard units, see
        :data:`UNIT_PARAMETERS`).

    Returns
    -------
    dict
        Section -> {parameter name -> float (as given for an Integer parameter such as
        ``seed``)}, in the file's order.

    Raises
    ------
    ConfigError
        On invalid TOML, an unknown section, an unknown name or a non-numeric value; the
        message is one line naming the file and the section.
    """
    tomllib = _toml()
    known = units if units is not None else {u: parameter_names(u) for u in UNIT_PARAMETERS}
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    out = {}
    for section, values in data.items():
        if section not in known:
            raise ConfigError(f"{source}: unknown section [{section}]; "
                              f"use {', '.join(f'[{u}]' for u in known)}")
        if not isinstance(values, dict):
            raise ConfigError(f"{source}: '{section}' must be a table [{section}], not a value")
        names = list(known[section])
        out[section] = {}
        for name, value in values.items():
            if name not in names:
                close = difflib.get_close_matches(name, names, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ConfigError(f"{source}: [{section}] has no parameter '{name}'{hint}")
            if name in TEXT_PARAMETERS:
                if not isinstance(value, str):
                    raise ConfigError(f"{source}: [{section}] {name} must be text (got {value!r})")
                out[section][name] = value
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{source}: [{section}] {name} must be a number (got {value!r})")
            out[section][name] = value if _TYPES.get(name) == "Integer" else float(value)
    return out


def check_params(params, source="<params>"):
    """Check the values of each standard unit's section; raise one line on the first bad one.

    Each section's values are given to its parameter set (``PlantParams`` ...) with the
    defaults for everything else.  Sections of other units are not checked.

    Parameters
    ----------
    params : dict
        ``{unit: {name: value}}`` as from :func:`load_params` (or merged).
    source : str
        Name of the file, for messages.

    Raises
    ------
    ConfigError
        Naming the file, the section and the parameter (``rig.toml: [plant] parameter
        mu_s must be >= mu_k (got ...)``).
    """
    for unit, values in params.items():
        cls = UNIT_PARAMETERS.get(unit)
        if cls is None:
            continue
        try:
            cls(**values)
        except ParameterError as exc:
            raise ConfigError(f"{source}: [{unit}] {exc}") from None
        except TypeError as exc:     # a name that is not a field: a caller's table
            raise ConfigError(f"{source}: [{unit}] {exc}") from None


def check_settings(params, source="--set"):
    """Check ``--set``-style values of the standard units against their declared bounds.

    Every value whose name a standard unit declares (:data:`UNIT_TABLES`, the start pose
    and target included) is checked on its own, then the unit's parameter set is built
    from its values (the checks between parameters, ``mu_s >= mu_k``).  Names a unit does
    not declare are left to the unit (a user's FMU in that role has its own).

    Parameters
    ----------
    params : dict
        ``{unit: {name: value}}``.
    source : str
        Where the values came from, for messages.

    Raises
    ------
    ConfigError
        ``--set: [plant] parameter m must be positive (got -1.0)``.
    """
    for unit, values in params.items():
        table = UNIT_TABLES.get(unit)
        if table is None:
            continue
        try:
            table.check(values)
            if all(name in table for name in values):
                own = table_of(UNIT_PARAMETERS[unit])
                UNIT_PARAMETERS[unit](**{n: v for n, v in values.items() if n in own})
        except ParameterError as exc:
            raise ConfigError(f"{source}: [{unit}] {exc}") from None


def load_params(path, check=True, units=None):
    """Read a parameter file into ``{unit: {name: value}}``.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    check : bool
        Also check the values with :func:`check_params` (the file on its own, defaults for
        the rest).  Pass False when overrides are still to come, and check the merged set.
    units : dict, optional
        Section -> parameter names, as for :func:`parse_params`.

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        When the file is missing or unreadable, or as :func:`parse_params` and
        :func:`check_params`.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read parameter file {path}: {exc.strerror or exc}") from None
    params = parse_params(text, str(path), units)
    if check:
        check_params(params, str(path))
    return params


def merge_params(base, overrides):
    """A new ``{unit: {name: value}}``: ``base`` with ``overrides`` on top (overrides win).

    Parameters
    ----------
    base, overrides : dict
        ``{unit: {name: value}}``; neither is modified.

    Returns
    -------
    dict
    """
    out = {unit: dict(values) for unit, values in base.items()}
    for unit, values in overrides.items():
        out.setdefault(unit, {}).update(values)
    return out
