"""The obstacle bodies of Motive's frames: each one's newest pose and a velocity from successive frames.

``natnet://...&obstacles=Cart:circle:0.25,Box:box:0.4,0.3`` names rigid bodies that are
obstacles (a cart, a second robot): :class:`ObstacleTrackers` follows them through the
same frames as the robot's body (by name via the model definitions,
:func:`~mamr_cosim.hil.natnet_tracker.select_body`), in the plane frame (each body's pivot
point is its centre as Motive has it; the robot's calibration is the robot's own), and
estimates each one's velocity over the frames of the last :data:`VELOCITY_WINDOW` (by the
frames' own timestamps).  A body that loses tracking keeps
its last pose and velocity.  :meth:`ObstacleTrackers.sample` is what the run's movers unit
(:class:`~mamr_cosim.parking.movers.MoversUnit`) reads at each step.
"""

from collections import deque

from .motive_frame import motive_to_plane
from .natnet_tracker import select_body

__all__ = ["VELOCITY_WINDOW", "ObstacleTrackers"]

#: the velocity estimate spans the frames of this long [s]
VELOCITY_WINDOW = 0.1


class ObstacleTrackers:
    """The obstacle bodies' poses and velocities from the frames.

    Parameters
    ----------
    shapes : sequence of TrackedShape
        The bodies (names as Motive streams them) and their shapes.
    models : ModelDefinitions
        Motive's model definitions (the bodies' streaming IDs by name).
    url : str
        The pose source, for messages.
    up : str
        Motive's up axis.
    """

    def __init__(self, shapes, models, url, up="y"):
        self.shapes = list(shapes)
        self.ids = [select_body(models, s.name, url)[0] for s in self.shapes]
        self.up = up
        self._history = [deque() for _ in self.shapes]
        self.latest = [None] * len(self.shapes)          # (x, y, theta, vx, vy)
        self.tracked_frames = [0] * len(self.shapes)

    def feed(self, frame, rx=None):
        """Take one decoded frame (the client's ``on_frame``)."""
        for k, body_id in enumerate(self.ids):
            rb = frame.rigid_body(body_id)
            if rb is None or not rb.tracking_valid:
                continue
            x, y, th = motive_to_plane(rb.pos, rb.rot, self.up)
            hist = self._history[k]
            hist.append((frame.timestamp, x, y))
            while len(hist) > 2 and frame.timestamp - hist[1][0] >= VELOCITY_WINDOW:
                hist.popleft()
            t0, x0, y0 = hist[0]
            span = frame.timestamp - t0
            vx, vy = ((x - x0) / span, (y - y0) / span) if span > 0 else (0.0, 0.0)
            self.latest[k] = (x, y, th, vx, vy)
            self.tracked_frames[k] += 1

    @property
    def all_seen(self):
        """Whether every body has had a tracked frame."""
        return all(v is not None for v in self.latest)

    def missing(self):
        """Names of the bodies not seen yet."""
        return [s.name for s, v in zip(self.shapes, self.latest, strict=True) if v is None]

    def stats(self):
        """Tracked frames per body, for the run summary."""
        return {s.name: n for s, n in zip(self.shapes, self.tracked_frames, strict=True)}
