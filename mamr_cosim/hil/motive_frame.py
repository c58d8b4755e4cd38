"""Motive's frame and the paper's plane frame, and the rigid body's calibration onto the robot.

Motive's frame into the paper's plane frame: Y up, x = X, y = -Z, theta about +Y; Z up,
x = X, y = Y, theta about +Z; theta is the heading of the rigid body's local +X axis.
The calibration then adds a heading offset and the offset from the rigid body's pivot to
the robot's centre of mass in the robot's body frame (docs/rig.md).
"""

import math
from dataclasses import dataclass

from ..model import wrap_angle


def motive_to_plane(pos, rot, up="y"):
    """Plane pose (x, y, theta) of a rigid body's pivot from Motive's position and quaternion.

    Parameters
    ----------
    pos : tuple
        (X, Y, Z) [m] in Motive's frame.
    rot : tuple
        (qx, qy, qz, qw).
    up : str
        ``"y"``: Motive's default (ground plane X-Z), plane x = X, y = -Z;
        ``"z"``: plane x = X, y = Y.

    Returns
    -------
    tuple
        (x, y, theta): theta is the heading of the body's local +X axis, counter-clockwise
        seen from above.
    """
    qx, qy, qz, qw = rot
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    if up == "y":
        r20 = 2.0 * (qx * qz - qw * qy)
        return pos[0], -pos[2], math.atan2(-r20, r00)
    r10 = 2.0 * (qx * qy + qw * qz)
    return pos[0], pos[1], math.atan2(r10, r00)


def plane_to_motive(x, y, theta, up="y", height=0.0):
    """Inverse of :func:`motive_to_plane` for a level body: ((X, Y, Z), (qx, qy, qz, qw))."""
    s, c = math.sin(theta / 2.0), math.cos(theta / 2.0)
    if up == "y":
        return (x, height, -y), (0.0, s, 0.0, c)
    return (x, y, height), (0.0, 0.0, s, c)


@dataclass
class Calibration:
    """Rigid body pivot -> robot centre of mass.

    ``heading`` [rad] is added to the rigid body's heading; ``dx, dy`` [m] is the centre
    of mass seen from the pivot in the robot's body frame (x forward, y left).
    """

    dx: float = 0.0
    dy: float = 0.0
    heading: float = 0.0

    def apply(self, x, y, theta):
        th = wrap_angle(theta + self.heading)
        c, s = math.cos(th), math.sin(th)
        return x + c * self.dx - s * self.dy, y + s * self.dx + c * self.dy, th

    @classmethod
    def from_known_pose(cls, raw, known):
        """The calibration that maps the rigid body's plane pose ``raw`` onto ``known`` (x, y, theta)."""
        xr, yr, thr = raw
        x, y, th = known
        c, s = math.cos(th), math.sin(th)
        ex, ey = x - xr, y - yr
        return cls(c * ex + s * ey, -s * ex + c * ey, wrap_angle(th - thr))
