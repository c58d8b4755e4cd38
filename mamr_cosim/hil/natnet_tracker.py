"""One rigid body followed through Motive's frames: which body, its newest pose, how long it is held.

The tracker holds the last tracked pose for at most ``timeout`` (default 0.1 s) when
tracking is lost, the body leaves the frames or no frame comes, then raises a one-line
:class:`~mamr_cosim.errors.CosimError` (the adapter then commands the safe state); it
counts lost, stale, untracked and missing frames and measures the frame rate, latency
and pose age.  Its clock is injected: it is tested without sockets.
"""

from ..errors import ConfigError, CosimError
from .adapter import percentile
from .motive_frame import Calibration, motive_to_plane

DEFAULT_TIMEOUT = 0.1        # hold the last pose this long [s]


def select_body(models, body, url):
    """(id, name) of the rigid body named or numbered ``body``; ConfigError listing the streamed ones."""
    rbs = models.rigid_bodies
    for d in rbs:
        if d.name == body:
            return d.id, d.name
    if body.lstrip("-").isdigit():
        for d in rbs:
            if d.id == int(body):
                return d.id, d.name
    streamed = ", ".join(f"'{d.name}' (ID {d.id})" for d in rbs) or "none"
    raise ConfigError(f"pose source '{url}': Motive streams no rigid body '{body}'; "
                      f"rigid bodies streamed: {streamed}")


class PoseTracker:
    """Frames in, the newest calibrated pose out; holds a pose for at most ``timeout``.

    Parameters
    ----------
    body_id : int
        Streaming ID of the rigid body.
    body_name : str
        Its name (for messages).
    up : str
        Motive's up axis (``"y"`` or ``"z"``).
    calibration : Calibration
    timeout : float
        Longest a pose is held [s].
    clock_frequency : int
        Ticks per second of the frames' uint64 timestamps (server info).
    where : str
        The server, for messages.
    """

    def __init__(self, body_id, body_name, up="y", calibration=None, timeout=DEFAULT_TIMEOUT,
                 clock_frequency=10_000_000, where="Motive"):
        self.body_id, self.body_name, self.up = body_id, body_name, up
        self.calibration = calibration or Calibration()
        self.timeout, self.freq, self.where = timeout, clock_frequency or 0, where
        self.frames = 0
        self.lost_frames = 0
        self.stale_frames = 0
        self.untracked_frames = 0
        self.missing_frames = 0
        self.rejected_packets = 0
        self.bad_packets = 0
        self.last_frame_number = None
        self.first_rx = self.last_rx = None
        self.state = "none"              # of the newest frame: ok, lost (not tracked), gone (not in it)
        self.good = None                 # (pose, rx time, latency, frame number, timestamp)
        self.latencies = []
        self.ages = []
        self.bodies_seen = set()

    def feed(self, frame, rx):
        """Take one decoded frame received at ``rx`` (the tracker's clock)."""
        n = frame.frame_number
        if self.last_frame_number is not None:
            if n <= self.last_frame_number:
                self.stale_frames += 1
                return
            self.lost_frames += n - self.last_frame_number - 1
        self.last_frame_number = n
        self.frames += 1
        if self.first_rx is None:
            self.first_rx = rx
        self.last_rx = rx
        lat = None
        if self.freq and frame.stamp_transmit >= frame.stamp_camera_mid_exposure > 0:
            lat = (frame.stamp_transmit - frame.stamp_camera_mid_exposure) / self.freq
            self.latencies.append(lat)
        for rb in frame.rigid_bodies:
            self.bodies_seen.add(rb.id)
        rb = frame.rigid_body(self.body_id)
        if rb is None:
            self.state = "gone"
            self.missing_frames += 1
        elif not rb.tracking_valid:
            self.state = "lost"
            self.untracked_frames += 1
        else:
            self.state = "ok"
            raw = motive_to_plane(rb.pos, rb.rot, self.up)
            self.good = (self.calibration.apply(*raw), rx, lat or 0.0, n, frame.timestamp, raw)

    def pose(self, now):
        """The newest tracked pose at ``now``; CosimError when it is older than ``timeout``."""
        if self.good is None:
            raise CosimError(f"{self.where}: no tracked pose of rigid body {self._body()} yet")
        pose, rx, lat = self.good[:3]
        held = now - rx
        if held > self.timeout:
            if self.state == "gone":
                why = f"rigid body {self._body()} is no longer in the frames"
            elif self.state == "lost":
                why = f"Motive lost tracking of rigid body {self._body()}"
            elif self.last_rx is not None and now - self.last_rx > self.timeout:
                why = f"no frame of data for {1e3 * (now - self.last_rx):.0f} ms"
            else:
                why = f"no tracked pose of rigid body {self._body()}"
            raise CosimError(f"pose from {self.where}: {why}; the last pose was held "
                             f"{1e3 * held:.0f} ms (limit {1e3 * self.timeout:g} ms)")
        self.ages.append(held + lat)
        return pose

    def _body(self):
        return f"'{self.body_name}' (ID {self.body_id})"

    def stats(self):
        """Rate, latency, pose age and packet counters of the stream so far."""
        out = {"frames": self.frames}
        span = (self.last_rx - self.first_rx) if self.frames > 1 else 0.0
        out["rate_hz"] = round((self.frames - 1) / span, 2) if span > 0 else None
        for name, vals in (("latency", self.latencies), ("pose_age", self.ages)):
            for q in (50, 99):
                v = percentile(vals, q)
                out[f"{name}_p{q}_ms"] = None if v is None else round(1e3 * v, 3)
        out.update({"lost_frames": self.lost_frames, "untracked_frames": self.untracked_frames,
                    "missing_frames": self.missing_frames, "stale_frames": self.stale_frames,
                    "rejected_packets": self.rejected_packets, "bad_packets": self.bad_packets})
        return out
