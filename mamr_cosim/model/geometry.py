"""Plane geometry the control laws share: angles, signs, body points and the two wheels."""

import math
from dataclasses import dataclass

_PI = math.pi


def wrap_angle(a):
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(a + _PI, 2.0 * _PI)
    if a <= 0.0:
        a += 2.0 * _PI
    return a - _PI


def wrap_angle_outside(a):
    """Wrap an angle to (-pi, pi] only when it lies outside: one in range comes back as it is.

    :func:`wrap_angle` rounds every angle (``a + pi - pi``); this one leaves an angle already
    in (-pi, pi] bit for bit unchanged and wraps any other by ``atan2(sin a, cos a)``, so a
    pose passed through the motion-capture sensor without noise reaches the controller as
    the plant computed it.  (``-pi`` itself comes back as ``-pi``: ``sin(-pi)`` is a hair
    below zero.)
    """
    if a > _PI or a <= -_PI:
        a = math.atan2(math.sin(a), math.cos(a))
    return a


def sign(v):
    """+1.0 for ``v >= 0`` (zero counts as positive), else -1.0."""
    return 1.0 if v >= 0.0 else -1.0


def clamp(v, lo, hi):
    """``v`` limited to ``[lo, hi]``."""
    return lo if v < lo else hi if v > hi else v


def body_point(x, y, th, bx, by):
    """Ground point of the body point ``(bx, by)`` (body frame, x forward, y left) at pose ``(x, y, th)``."""
    c, s = math.cos(th), math.sin(th)
    return x + c * bx - s * by, y + s * bx + c * by


def line_offsets(x, y, xf, yf, thf):
    """Offsets of the point ``(x, y)`` from the line through ``(xf, yf)`` at heading ``thf``.

    Returns ``(along, lateral)``: along the line's heading and to its left [m].
    """
    dx, dy = x - xf, y - yf
    c, s = math.cos(thf), math.sin(thf)
    return c * dx + s * dy, -s * dx + c * dy


@dataclass(frozen=True)
class Wheel:
    """One of the two braked wheels.

    Attributes
    ----------
    name : str
        ``"left"`` or ``"right"``.
    side : float
        +1 left (body ``y = +b``), -1 right: the sign the control laws multiply by.
    index : int
        0 left, 1 right: the position in per-wheel pairs (``F_pivot``, usable brakes).
    brake : str
        The brake's variable, ``brake_1`` (left) or ``brake_2`` (right).
    """

    name: str
    side: float
    index: int
    brake: str


LEFT = Wheel("left", 1.0, 0, "brake_1")
RIGHT = Wheel("right", -1.0, 1, "brake_2")
WHEELS = (LEFT, RIGHT)


def wheel(side):
    """The wheel on ``side`` (> 0 left, else right)."""
    return LEFT if side > 0.0 else RIGHT
