"""A parameter declared once: unit, description, bounds and whether it may change between steps.

A parameter set is a frozen dataclass whose fields are declared with :func:`param`;
:func:`parameter_set` makes the class, writes its numpydoc docstring from the
declarations and attaches a :class:`ParameterTable`, from which the FMU variable
tables, the parameter-file checks and the docs' tables are made.
"""

import math
from dataclasses import dataclass, field, fields

_KEY = "parameter"
_FMI_TYPES = {float: "Real", int: "Integer", str: "String",
              "float": "Real", "int": "Integer", "str": "String"}
_PY_TYPES = {"Real": "float", "Integer": "int", "String": "str"}


class ParameterError(ValueError):
    """A model or controller parameter has a value the model cannot use."""


def check_value(name, value, ok, what):
    """Raise :class:`ParameterError` unless ``value`` is a finite number for which ``ok`` holds.

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : object
        The value to check.
    ok : callable
        ``ok(value)`` is true for a valid finite number.
    what : str
        What a valid value is (``"positive"``), for the message.
    """
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(f"parameter {name} must be a finite number (got {value!r})")
    if not ok(value):
        raise ParameterError(f"parameter {name} must be {what} (got {value!r})")


def _number(v):
    return f"{v:g}"


@dataclass(frozen=True)
class Bounds:
    """The values a numeric parameter may take.

    Parameters
    ----------
    low, high : float or None
        Lower and upper bound; None: unbounded on that side.
    low_open, high_open : bool
        The bound itself is excluded.
    special : float or None
        One more value allowed outside the bounds (``-1``: "use the common value", ``inf``).
    allowed : str
        The valid values in words, when the bounds alone do not say it.
    """

    low: float = None
    high: float = None
    low_open: bool = False
    high_open: bool = False
    special: float = None
    allowed: str = ""

    def contains(self, v):
        """True when the finite number ``v`` lies within the bounds (``special`` not included)."""
        if self.low is not None and (v <= self.low if self.low_open else v < self.low):
            return False
        return not (self.high is not None and (v >= self.high if self.high_open else v > self.high))

    @property
    def text(self):
        """The valid values in words: ``positive``, ``zero or positive``, ``in [0, 1)``, ``a number``."""
        if self.allowed:
            return self.allowed
        if self.high is None:
            if self.low is None:
                return "a number"
            if self.low == 0:
                return "positive" if self.low_open else "zero or positive"
            return f"{'>' if self.low_open else '>='} {_number(self.low)}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {_number(self.high)}"
        return (f"in {'(' if self.low_open else '['}{_number(self.low)}, {_number(self.high)}"
                f"{')' if self.high_open else ']'}")


ANY = Bounds()
POSITIVE = Bounds(0.0, low_open=True)
NON_NEGATIVE = Bounds(0.0)


@dataclass(frozen=True)
class Parameter:
    """One parameter of a unit, as declared.

    Parameters
    ----------
    name : str
        Its name: the dataclass field, the FMU variable, the parameter-file key.
    default : object
        The default value (the FMU's start value).
    unit : str
        Unit of a Real, as in the FMU (``"m"``, ``"N.s/m"``); empty for a pure number.
    description : str
        One line of what it is (the FMU variable's description).
    bounds : Bounds
        The values a number may take.
    tunable : bool
        It may change between steps (an FMU ``tunable`` parameter).
    type : str
        ``"Real"``, ``"Integer"`` or ``"String"``.
    choices : tuple
        The values a String may take; empty: any text.
    """

    name: str
    default: object
    unit: str = ""
    description: str = ""
    bounds: Bounds = ANY
    tunable: bool = False
    type: str = "Real"
    choices: tuple = ()

    def check(self, value):
        """Raise :class:`ParameterError`, naming the parameter and its bound, unless ``value`` is valid."""
        if self.type == "String":
            if self.choices and value not in self.choices:
                raise ParameterError(f"parameter {self.name} must be one of {', '.join(self.choices)} "
                                     f"(got {value!r})")
            if not isinstance(value, str):
                raise ParameterError(f"parameter {self.name} must be text (got {value!r})")
            return
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if self.type == "Integer":
            if not number or not math.isfinite(value) or value != int(value):
                raise ParameterError(f"parameter {self.name} must be an integer (got {value!r})")
            return
        if number and self.bounds.special is not None and value == self.bounds.special:
            return
        check_value(self.name, value, self.bounds.contains, self.bounds.text)

    @property
    def docstring_entry(self):
        """The parameter's entry in a numpydoc Parameters section."""
        text = self.description[:1].upper() + self.description[1:]
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.name} : {_PY_TYPES[self.type]}\n    {text}{unit}."


def param(default, unit="", description="", bounds=ANY, tunable=False, choices=()):
    """A dataclass field declaring a parameter (see :class:`Parameter` for the arguments).

    Parameters
    ----------
    default : object
        The default value.
    unit : str
        Unit of a Real.
    description : str
        One line of what it is.
    bounds : Bounds
        The values a number may take.
    tunable : bool
        It may change between steps.
    choices : tuple
        The values a String may take.
    """
    return field(default=default, metadata={_KEY: dict(unit=unit, description=description, bounds=bounds,
                                                        tunable=tunable, choices=tuple(choices))})


class ParameterTable:
    """The parameters of one set, in declaration order; ``table.mu_k`` is the :class:`Parameter`.

    Parameters
    ----------
    parameters : iterable of Parameter
        The declarations.
    """

    def __init__(self, parameters):
        self._parameters = tuple(parameters)
        self._by_name = {p.name: p for p in self._parameters}
        if len(self._by_name) != len(self._parameters):
            raise ValueError("a parameter table names a parameter twice")

    def __iter__(self):
        return iter(self._parameters)

    def __len__(self):
        return len(self._parameters)

    def __contains__(self, name):
        return name in self._by_name

    def __getitem__(self, name):
        return self._by_name[name]

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._by_name[name]
        except KeyError:
            raise AttributeError(f"no parameter named {name!r}") from None

    def __add__(self, other):
        return ParameterTable((*self, *other))

    @property
    def names(self):
        """The names, in declaration order."""
        return tuple(self._by_name)

    def values(self, **values):
        """``values`` as a dict, each name checked to be one of this table's (the values are not).

        Parameters
        ----------
        **values
            Parameter name -> value.

        Raises
        ------
        AttributeError
            For a name the table does not declare.
        """
        for name in values:
            getattr(self, name)
        return values

    def defaults(self):
        """Name -> default value."""
        return {p.name: p.default for p in self._parameters}

    def check(self, values):
        """Check each value of ``values`` (name -> value) that names a parameter of this table.

        Parameters
        ----------
        values : dict
            Name -> value; names not in the table are left alone.

        Raises
        ------
        ParameterError
            For the first value outside its parameter's bounds, naming both.
        """
        for name, value in values.items():
            p = self._by_name.get(name)
            if p is not None:
                p.check(value)

    def numpydoc(self):
        """A numpydoc ``Parameters`` section documenting every parameter."""
        return "Parameters\n----------\n" + "\n".join(p.docstring_entry for p in self._parameters)


def parameter_set(summary):
    """Class decorator: a frozen dataclass of :func:`param` fields, its docstring and its table.

    Parameters
    ----------
    summary : str
        The first line of the class's docstring; the Parameters section is generated.
    """
    def make(cls):
        cls = dataclass(frozen=True)(cls)
        _unshadow(cls)
        table = ParameterTable(
            Parameter(f.name, f.default, type=_FMI_TYPES[f.type], **f.metadata[_KEY]) for f in fields(cls))
        cls.__doc__ = f"{summary}\n\n{table.numpydoc()}\n"
        cls.__parameter_table__ = table
        return cls
    return make


def _unshadow(cls):
    """Drop the class attributes (the fields' defaults) that would hide a base's slot of the field.

    The compiled build gives the controller's and the monitor's parameter sets a base whose
    fields are C slots (``model/params.pxd``), so that the control laws read them without a
    dict lookup; the dataclass leaves each default as a class attribute of the same name,
    which would shadow the slot. In the pure-Python build the bases are empty: nothing is
    dropped.
    """
    for f in fields(cls):
        for base in cls.__mro__[1:]:
            slot = vars(base).get(f.name)
            if slot is not None:
                if hasattr(type(slot), "__set__"):
                    delattr(cls, f.name)
                break


def table_of(cls):
    """The :class:`ParameterTable` of a class made by :func:`parameter_set`.

    Parameters
    ----------
    cls : type
        The parameter set.
    """
    return cls.__parameter_table__


def check_fields(obj):
    """Check every field of a :func:`parameter_set` instance against its declaration.

    Parameters
    ----------
    obj : object
        The instance.
    """
    for p in table_of(type(obj)):
        p.check(getattr(obj, p.name))
