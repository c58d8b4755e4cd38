"""Every public function and class (``mamr_cosim.__all__``) has a numpydoc docstring naming its parameters.

For a class that includes every public method defined on it or on its project base
classes (not ``object`` or other built-ins): each needs a docstring whose Parameters
section names every parameter; an override may leave it to the base class that
documents the method, as long as its parameters are the documented ones.
"""

import dataclasses
import inspect
import re

import pytest

import mamr_cosim

_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}$", re.M)


_CLASS_SECTIONS = ("Parameters", "Attributes", "Other Parameters")
_METHOD_SECTIONS = ("Parameters", "Other Parameters")


def documented_parameters(doc, sections=_CLASS_SECTIONS):
    """Names in the given sections (default: Parameters, or for data classes Attributes) of a docstring."""
    names = set()
    parts = _SECTION.split(doc)
    for title, body in zip(parts[1::2], parts[2::2], strict=True):
        if title.strip() not in sections:
            continue
        for line in body.splitlines():
            if line and not line[0].isspace():
                head = line.split(" : ")[0]
                names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def signature_parameters(obj):
    """Parameter names a caller passes (``*args`` as ``args``), for a function or a class's constructor."""
    if inspect.isclass(obj):
        if dataclasses.is_dataclass(obj):
            target = obj
        elif "__init__" in vars(obj) or any("__init__" in vars(b) for b in obj.__mro__[1:-1]
                                            if b.__module__.startswith("mamr_cosim")):
            target = obj.__init__
        else:
            return []           # e.g. exceptions: nothing beyond the built-in's message
    else:
        target = obj
    names = []
    for p in inspect.signature(target).parameters.values():
        if p.name in ("self", "cls") or p.name.startswith("_"):
            continue
        names.append(p.name)
    return names


def problems(obj, name):
    """What is missing from ``obj``'s docstring, as readable lines (empty when it is complete)."""
    doc = inspect.getdoc(obj)
    if not doc or not doc.strip():
        return [f"{name}: no docstring"]
    missing = [p for p in signature_parameters(obj) if p not in documented_parameters(doc)]
    return [f"{name}: parameter {p!r} not documented" for p in missing]


def _project_bases(cls):
    """``cls`` and its base classes that belong to this project (not ``object`` or other built-ins)."""
    return [b for b in cls.__mro__ if b.__module__.split(".")[0] == "mamr_cosim"]


def public_members(cls):
    """Public methods and properties of ``cls`` defined on it or its project bases: name -> member.

    Each name maps to the definition that applies to ``cls`` (the most derived one);
    static and class methods are unwrapped to their functions.
    """
    names = {a for b in _project_bases(cls) for a in vars(b) if not a.startswith("_")}
    members = {}
    for attr in sorted(names):
        member = inspect.getattr_static(cls, attr)
        if isinstance(member, (staticmethod, classmethod)):
            member = member.__func__
        if inspect.isfunction(member) or isinstance(member, property):
            members[attr] = member
    return members


def method_problems(cls, name):
    """What is missing from the docstrings of ``cls``'s public methods and properties.

    An override may leave its docstring to the project base class that defines the method
    (``inspect.getdoc`` finds it); the parameters it names must still match the override's.
    """
    out = []
    for attr, member in public_members(cls).items():
        label = f"{name}.{attr}"
        doc = member.__doc__
        if not doc and inspect.isfunction(member):      # left to the base class that documents it
            doc = next((vars(b)[attr].__doc__ for b in _project_bases(cls)
                        if attr in vars(b) and getattr(vars(b)[attr], "__doc__", None)), None)
        if not doc or not doc.strip():
            out.append(f"{label}: no docstring")
            continue
        if isinstance(member, property):
            continue                           # read like attributes: no parameters
        documented = documented_parameters(inspect.cleandoc(doc), _METHOD_SECTIONS)
        missing = [p for p in signature_parameters(member) if p not in documented]
        out.extend(f"{label}: parameter {p!r} not documented" for p in missing)
    return out


PUBLIC = [n for n in mamr_cosim.__all__
          if inspect.isclass(getattr(mamr_cosim, n)) or inspect.isfunction(getattr(mamr_cosim, n))]


def test_the_public_surface_is_covered():
    assert len(PUBLIC) >= 25
    assert {"simulate", "SystemDescription", "Execution", "FmuUnit", "verify_scenarios"} <= set(PUBLIC)


@pytest.mark.parametrize("name", PUBLIC)
def test_public_docstring(name):
    obj = getattr(mamr_cosim, name)
    found = problems(obj, name)
    if inspect.isclass(obj):
        found += method_problems(obj, name)
    assert not found, "\n".join(found)


def test_methods_of_project_base_classes_are_checked():
    members = public_members(mamr_cosim.FmuUnit)
    interface = {"start", "bind", "set_inputs", "do_step", "get_outputs", "stop", "metadata", "variables"}
    assert interface <= set(members)
    assert "__init__" not in members and "_call" not in members
    assert public_members(mamr_cosim.ConfigError) == {}        # nothing from ValueError or object


def test_the_checker_catches_what_is_missing():
    def undocumented(a, b):
        pass

    def half(a, b=1, *rest, **options):
        """Something.

        Parameters
        ----------
        a : int
            The a.
        **options
            More.
        """

    @dataclasses.dataclass
    class Data:
        """A thing.

        Attributes
        ----------
        x, y : float
            Coordinates.
        """

        x: float
        y: float
        z: float = 0.0

    assert problems(undocumented, "undocumented") == ["undocumented: no docstring"]
    assert problems(half, "half") == ["half: parameter 'b' not documented",
                                      "half: parameter 'rest' not documented"]
    assert problems(Data, "Data") == ["Data: parameter 'z' not documented"]
    assert problems(mamr_cosim.ConfigError, "ConfigError") == []


def test_the_checker_catches_what_is_missing_from_a_method():
    class Base:
        def run(self, stop_time, parameters=None):
            """Run.

            Parameters
            ----------
            stop_time : float
                When to stop.
            parameters : dict, optional
                What to set.
            """

        def inherited(self, x):
            """Documented once, here.

            Parameters
            ----------
            x : int
                The x.
            """

        def renamed(self, x):
            """Documented with ``x``.

            Parameters
            ----------
            x : int
                The x.
            """

    class Derived(Base):
        def run(self, stop_time, parameters=None, *extra, **options):   # overrides and adds
            """Run, with more.

            Parameters
            ----------
            stop_time : float
                When to stop.

            Attributes
            ----------
            parameters : dict
                Does not count for a method.
            """

        def inherited(self, x):                     # overrides, the base's docstring applies
            pass

        def renamed(self, y):                       # the base's docstring names another parameter
            pass

        @staticmethod
        def make(text):
            """Parse ``text``."""

        @classmethod
        def build(cls, data):
            """Build from ``data``.

            Parameters
            ----------
            data : dict
                The fields.
            """

        @property
        def size(self):
            pass

        def _private(self, y):
            pass

    Base.__module__ = Derived.__module__ = "mamr_cosim.example"
    assert method_problems(Base, "Base") == []
    assert method_problems(Derived, "Derived") == [
        "Derived.make: parameter 'text' not documented",
        "Derived.renamed: parameter 'y' not documented",
        "Derived.run: parameter 'parameters' not documented",
        "Derived.run: parameter 'extra' not documented",
        "Derived.run: parameter 'options' not documented",
        "Derived.size: no docstring",
    ]


def test_the_api_page_names_every_public_name():
    from pathlib import Path

    page = (Path(__file__).resolve().parent.parent / "docs" / "api.md").read_text()
    missing = [n for n in mamr_cosim.__all__ if not re.search(rf"`[^`]*\b{re.escape(n)}\b[^`]*`", page)]
    assert not missing, f"docs/api.md does not mention {missing}"
