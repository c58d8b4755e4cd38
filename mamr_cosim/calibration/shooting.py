"""Multiple shooting: a run cut into segments, each started from its own state estimated from the poses."""

import math
from dataclasses import dataclass

#: default segment length of the multiple shooting [s]
SEGMENT = 1.0
#: samples of the local fit that estimates a segment's initial velocity
VELOCITY_WINDOW = 9


@dataclass
class Segment:
    """Samples ``a`` .. ``c - 1`` of run number ``run``, simulated from a state of their own.

    Attributes
    ----------
    run : int
        Index of the run.
    a : int
        First sample.
    c : int
        One past the last sample.
    """

    run: int
    a: int
    c: int


def cut_segments(run, run_index, segment):
    """Cut the samples of ``run`` into pieces of about ``segment`` seconds (at least 3 samples).

    Parameters
    ----------
    run : LoggedRun
    run_index : int
        Stored in each :class:`Segment`.
    segment : float
        Length of a segment [s]; a remainder of fewer than 3 samples joins the last one.

    Returns
    -------
    list of Segment
    """
    ts = run.sample_times
    out = []
    a = 0
    n = len(ts)
    while a < n:
        c = a + 1
        while c < n and ts[c] - ts[a] < segment - 1e-9:
            c += 1
        if n - c < 3:          # too little left for a segment of its own: join it to this one
            c = n
        out.append(Segment(run_index, a, c))
        a = c
    return out


def initial_state(run, seg):
    """(x, y, theta, u, omega) at the segment's first sample from a local fit of the poses.

    Parameters
    ----------
    run : LoggedRun
    seg : Segment

    Returns
    -------
    list of float
        The measured pose, and the velocity of a polynomial fit over the first
        :data:`VELOCITY_WINDOW` samples (at rest for a segment of fewer than 3).
    """
    import numpy as np

    a = seg.a
    c = min(seg.c, a + VELOCITY_WINDOW)
    x0, y0, th0 = run.pose[a]
    if c - a < 3:
        return [x0, y0, th0, 0.0, 0.0]
    ts = np.array(run.sample_times[a:c]) - run.sample_times[a]
    P = np.array(run.pose[a:c])
    th = np.unwrap(P[:, 2])
    deg = 2 if c - a >= 4 else 1
    dx = np.polyfit(ts, P[:, 0], deg)[-2]
    dy = np.polyfit(ts, P[:, 1], deg)[-2]
    dth = np.polyfit(ts, th, deg)[-2]
    u = math.cos(th0) * dx + math.sin(th0) * dy
    return [x0, y0, th0, float(u), float(dth)]
