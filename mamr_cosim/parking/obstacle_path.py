"""A moving obstacle following a path from a CSV file: ``--obstacle-path NAME[:SHAPE]=FILE.csv``.

The file's columns are ``t, x, y, theta`` (seconds, metres, metres, radians as in
``trajectory.csv``), with or without a header naming them (in any order; other columns
are ignored); the obstacle's centre and heading are interpolated linearly between the
rows and held before the first and after the last
(:class:`~mamr_cosim.model.obstacles.Circle`'s ``path``).  ``SHAPE`` is ``circle:R``
or ``box:W,H`` (metres; default :data:`DEFAULT_SHAPE`, the issue's mover).  Such a mover
is tracked (:mod:`mamr_cosim.parking.movers`): the controller sees its pose and a velocity
estimate at every step, never its path.
"""

import csv
from pathlib import Path

from ..errors import ConfigError
from ..model.movers import parse_shape
from ..model.obstacles import Box, Circle, ObstacleError

__all__ = ["DEFAULT_SHAPE", "parse_obstacle_path", "read_path"]

#: the shape of a path mover given without one: a circle of radius 0.2 m
DEFAULT_SHAPE = "circle:0.2"
_COLUMNS = ("t", "x", "y", "theta")


def read_path(path):
    """The ``(t, x, y, theta)`` rows of a CSV path file.

    Parameters
    ----------
    path : str or Path
        The file.

    Raises
    ------
    ConfigError
        A file that cannot be read, a header without the four columns, a row that is not
        numbers, fewer than one row (one line naming the file and the row).
    """
    p = Path(path)
    try:
        lines = [row for row in csv.reader(p.read_text().splitlines()) if row and any(c.strip() for c in row)]
    except OSError as exc:
        raise ConfigError(f"obstacle path {p}: cannot read it ({exc.strerror})") from None
    if not lines:
        raise ConfigError(f"obstacle path {p}: no rows (columns t,x,y,theta)")
    head = [c.strip().lower() for c in lines[0]]
    picks, first = list(range(4)), 0
    if not _numbers(head):
        missing = [c for c in _COLUMNS if c not in head]
        if missing:
            raise ConfigError(f"obstacle path {p}: the header has no column {', '.join(missing)} "
                              "(columns t,x,y,theta)")
        picks, first = [head.index(c) for c in _COLUMNS], 1
    rows = []
    for n, row in enumerate(lines[first:], start=first + 1):
        try:
            rows.append(tuple(float(row[i]) for i in picks))
        except (ValueError, IndexError):
            raise ConfigError(f"obstacle path {p} line {n}: must be four numbers t,x,y,theta "
                              f"(got {','.join(row)})") from None
    if not rows:
        raise ConfigError(f"obstacle path {p}: no rows (columns t,x,y,theta)")
    return rows


def _numbers(cells):
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def parse_obstacle_path(text):
    """The obstacle of ``NAME[:SHAPE]=FILE.csv`` (a :class:`Circle` or :class:`Box` on that path).

    Parameters
    ----------
    text : str
        ``Cart=cart.csv``, ``Cart:circle:0.25=cart.csv``, ``Trolley:box:0.6,0.4=t.csv``.

    Raises
    ------
    ObstacleError or ConfigError
        One line: no ``=``, no name, an unknown shape, a path that cannot be read.
    """
    head, eq, file = str(text).partition("=")
    name, _, shape = head.strip().partition(":")
    if not eq or not name or not file.strip():
        raise ObstacleError(f"obstacle path '{text}' must be NAME[:circle:R|:box:W,H]=FILE.csv")
    s = parse_shape(name, shape or DEFAULT_SHAPE)
    rows = read_path(file.strip())
    try:
        if s.kind == "circle":
            return Circle(rows[0][1], rows[0][2], s.size[0], path=rows, name=name)
        return Box(rows[0][1], rows[0][2], s.size[0], s.size[1], path=rows, name=name)
    except ObstacleError as exc:
        raise ObstacleError(f"obstacle path '{text}': {exc}") from None
