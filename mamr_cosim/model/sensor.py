"""Motion-capture sensor: frames at k / rate, latency, seeded noise, dropped frames.

The sensor is given the true pose at each communication point (``update(t, ...)``) and
keeps the last few of them.  Frame k is taken at ``t_k = k / frame_rate`` and shows the
pose of ``t_k - latency``, linearly interpolated between the two stored poses around it
(step resolution; the heading along the shorter arc; within 1 ns of a stored point, that
point's pose), plus Gaussian noise; the position is that of the rigid body's point ``(body_x, body_y)``
(its pivot point, in the body frame from the centre of mass; 0, 0: the centre of mass).  A frame is
dropped with probability ``drop_probability``: the sensor then keeps the previous frame's
value.  Between frames the value is held.  Every frame draws the same random numbers
whatever the communication step and drop probability, so a seed gives the same noise
sequence frame by frame.
"""

import math
import random

from .geometry import body_point, wrap_angle_outside
from .params import SensorParams

try:
    import cython
except ImportError:             # no Cython installed: the pure-Python build
    import types
    cython = types.SimpleNamespace(compiled=False)
if cython.compiled:             # (Cython decides this when it compiles and drops the other branch)
    # the compiled build (sensor.pxd types the class): C's libm, the functions math wraps
    from cython.cimports.libc.math import cos, floor, log, sin, sqrt
else:
    from math import cos, floor, log, sin, sqrt

# a frame instant within this of a communication point counts as reached [frames]
_FRAME_TOL = 1e-9
# a pose wanted within this of a stored point is that point's pose, not an interpolation [s]
_TIME_TOL = 1e-9
_TWOPI = math.tau


def normal_triple(rng, draw):
    """Three draws of ``rng.gauss(0.0, 1.0)``, bit for bit, with the same effect on ``rng``.

    CPython's :meth:`random.Random.gauss` inline: two calls of ``rng.random()`` give a pair
    of deviates (the cosine one returned, the sine one kept in ``rng.gauss_next`` for the
    next draw), and each draw returns ``mu + z * sigma``, here ``0.0 + z * 1.0`` (which
    turns ``-0.0`` into ``0.0``, as ``gauss`` does); ``rng.getstate()`` afterwards is the
    one three calls of ``gauss`` leave.

    Parameters
    ----------
    rng : random.Random
        The generator drawn from.
    draw : callable
        ``rng.random`` (bound once by the caller: a frame calls it four times on average).

    Returns
    -------
    tuple of float
        The three draws in order.
    """
    z = rng.gauss_next
    if z is None:
        a, b = _normal_pair(draw)
        c, z = _normal_pair(draw)
    else:
        a = z
        b, c = _normal_pair(draw)
        z = None
    rng.gauss_next = z
    return 0.0 + a * 1.0, 0.0 + b * 1.0, 0.0 + c * 1.0


def _normal_pair(draw):
    """The two deviates ``Random.gauss`` makes from two calls of ``draw`` (its ``random()``)."""
    u1 = draw()
    u2 = draw()
    x2pi = u1 * _TWOPI
    g2rad = sqrt(-2.0 * log(1.0 - u2))
    return cos(x2pi) * g2rad, sin(x2pi) * g2rad


class MocapSensor:
    """State and update of the motion-capture sensor.

    Parameters
    ----------
    params : SensorParams
        Sensor parameters.
    x0, y0, theta0 : float
        Value shown before the first frame [m, m, rad].
    """

    __slots__ = ("_params", "x", "y", "theta", "frame", "frame_time", "frames_dropped",
                 "_history", "_rng", "_draw", "_rate", "_latency", "_drop", "_noise_xy",
                 "_noise_theta", "_body_x", "_body_y")

    def __init__(self, params=None, x0=0.0, y0=0.0, theta0=0.0):
        self.params = params if params is not None else SensorParams()
        self._rng = random.Random(int(self._params.seed))
        self._draw = self._rng.random     # (set_state restores into this same generator)
        self.x, self.y, self.theta = float(x0), float(y0), float(theta0)
        self.frame = None           # index of the last frame taken (None: none yet)
        self.frame_time = None      # instant of the frame whose value is held [s]
        self.frames_dropped = 0
        self._history = []          # (t, x, y, theta) of the recent communication points

    @property
    def params(self):
        """The sensor parameters (a :class:`SensorParams`)."""
        return self._params

    @params.setter
    def params(self, params):
        self._params = params
        # the values the frames read, kept beside them (C doubles in the compiled build)
        self._rate, self._latency, self._drop = params.frame_rate, params.latency, params.drop_probability
        self._noise_xy, self._noise_theta = params.noise_xy, params.noise_theta
        self._body_x, self._body_y = params.body_x, params.body_y

    def frame_age(self, t):
        """Age at ``t`` of the pose the held value shows, latency included [s]."""
        if self.frame_time is None:
            return 0.0
        return t - self.frame_time + self._latency

    def pose_at(self, t):
        """True pose at ``t`` from the stored points (held before the first and after the last)."""
        h = self._history
        t0, x0, y0, th0 = h[0]
        if t <= t0 + _TIME_TOL:
            return x0, y0, th0
        for i in range(len(h) - 1, 0, -1):
            t0 = h[i - 1][0]
            if t0 <= t:
                t1, x1, y1, th1 = h[i]
                if t >= t1 - _TIME_TOL:
                    return x1, y1, th1
                _, x0, y0, th0 = h[i - 1]
                if t <= t0 + _TIME_TOL:
                    return x0, y0, th0
                s = (t - t0) / (t1 - t0)
                dth = wrap_angle_outside(th1 - th0)
                return x0 + s * (x1 - x0), y0 + s * (y1 - y0), wrap_angle_outside(th0 + s * dth)
        _, x1, y1, th1 = h[-1]
        return x1, y1, th1

    def update(self, t, x, y, theta):
        """Record the true pose at ``t``; take the frames due by ``t``; return the held value.

        Parameters
        ----------
        t : float
            Time of this pose [s]; not earlier than the previous call's.
        x, y, theta : float
            True pose at ``t`` [m, m, rad].

        Returns
        -------
        tuple of float
            Measured (x, y, theta) held at ``t``.
        """
        h = self._history
        t_last = h[-1][0] if h else t
        if t < t_last:
            raise ValueError(f"sensor time went back from {t_last!r} to {t!r}")
        if h and t == t_last:
            h[-1] = (t, x, y, theta)
        else:
            h.append((t, x, y, theta))
        rate = self._rate
        last = int(floor(t * rate + _FRAME_TOL))
        frame = self.frame
        first = last if frame is None else frame + 1
        for k in range(first, last + 1):
            self._take(k / rate)
        if frame is None or last > frame:
            self.frame = last
        # keep the newest point at or before t - latency (later frames need nothing older)
        keep_from = t - self._latency
        while len(h) >= 2:
            t_next = h[1][0]
            if t_next > keep_from:
                break
            del h[0]
        return self.x, self.y, self.theta

    def _take(self, t_frame):
        draw = self._draw
        u = draw()
        lost = u < self._drop
        nx, ny, nth = normal_triple(self._rng, draw)
        if lost and self.frame_time is not None:     # the first frame always arrives
            self.frames_dropped += 1
            return
        x, y, th = self.pose_at(t_frame - self._latency)
        if self._body_x or self._body_y:        # the rigid body's point, not the centre of mass
            x, y = body_point(x, y, th, self._body_x, self._body_y)
        self.x = x + self._noise_xy * nx
        self.y = y + self._noise_xy * ny
        self.theta = wrap_angle_outside(th + self._noise_theta * nth)
        self.frame_time = t_frame

    def get_state(self):
        """All internal state as a tuple (for save and restore)."""
        return (self.x, self.y, self.theta, self.frame, self.frame_time, self.frames_dropped,
                tuple(self._history), self._rng.getstate())

    def set_state(self, state):
        """Restore a tuple (or list, as after JSON) from :meth:`get_state`."""
        (self.x, self.y, self.theta, self.frame, self.frame_time, self.frames_dropped,
         history, rng) = state
        self._history = [tuple(p) for p in history]
        version, internal, gauss_next = rng
        self._rng.setstate((version, tuple(internal), gauss_next))
