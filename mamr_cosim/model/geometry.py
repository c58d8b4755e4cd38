"""Plane geometry the control laws share: angle wrapping and body points on the ground."""

import math

_PI = math.pi


def wrap_angle(a):
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(a + _PI, 2.0 * _PI)
    if a <= 0.0:
        a += 2.0 * _PI
    return a - _PI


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
