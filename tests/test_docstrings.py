"""Every public function and class (``mamr_cosim.__all__``) has a numpydoc docstring naming its parameters."""

import dataclasses
import inspect
import re

import pytest

import mamr_cosim

_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}$", re.M)


def documented_parameters(doc):
    """Names in the Parameters (or, for data classes, Attributes) sections of a numpydoc docstring."""
    names = set()
    parts = _SECTION.split(doc)
    for title, body in zip(parts[1::2], parts[2::2], strict=True):
        if title.strip() not in ("Parameters", "Attributes", "Other Parameters"):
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


PUBLIC = [n for n in mamr_cosim.__all__
          if inspect.isclass(getattr(mamr_cosim, n)) or inspect.isfunction(getattr(mamr_cosim, n))]


def test_the_public_surface_is_covered():
    assert len(PUBLIC) >= 25
    assert {"simulate", "SystemDescription", "Master", "FmuUnit", "verify_scenarios"} <= set(PUBLIC)


@pytest.mark.parametrize("name", PUBLIC)
def test_public_docstring(name):
    obj = getattr(mamr_cosim, name)
    assert not problems(obj, name)
    if inspect.isclass(obj):
        for attr, member in vars(obj).items():
            if attr.startswith("_") or not (inspect.isfunction(member) or isinstance(member, property)):
                continue
            doc = inspect.getdoc(getattr(obj, attr)) or inspect.getdoc(member)
            assert doc, f"{name}.{attr}: no docstring"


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


def test_the_api_page_names_every_public_name():
    from pathlib import Path

    page = (Path(__file__).resolve().parent.parent / "docs" / "api.md").read_text()
    missing = [n for n in mamr_cosim.__all__ if not re.search(rf"`[^`]*\b{re.escape(n)}\b[^`]*`", page)]
    assert not missing, f"docs/api.md does not mention {missing}"
