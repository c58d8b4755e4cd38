"""The robot's pose from OptiTrack Motive over NatNet: a :class:`PoseSource` for the adapter.

``--pose natnet://HOST[:PORT]?body=NAME_OR_ID[&up=y|z][&multicast=GROUP][&local=IP]
[&timeout=S][&offset=DX,DY][&heading=DEG]`` (see docs/rig.md): :class:`NatNetPose`
connects, picks the rigid body by name or streaming ID, waits for its first tracked
frame, and then gives the adapter the tracker's newest calibrated pose at each step (a
one-line :class:`~mamr_cosim.errors.CosimError` once it is held too long: the adapter
then commands the safe state).

The parts, one concept each: :mod:`.natnet_url` (the URL), :mod:`.natnet_client` (the
sockets and the handshake), :mod:`.natnet_tracker` (the body, its hold and timeout, the
frame rate), :mod:`.motive_frame` (Motive's frame, the plane's, the calibration),
:mod:`.mocap_check` (``mocap-check``, ``calibrate-pose``).  Their public names are
importable from here too.
"""

import threading
import time

from ..errors import ConfigError, CosimError
from .adapter import PoseSource
from .mocap_check import calibrate_pose, mocap_check
from .motive_frame import Calibration, motive_to_plane, plane_to_motive
from .natnet_client import CONNECT_TIMEOUT, NatNetClient
from .natnet_obstacles import ObstacleTrackers
from .natnet_tracker import DEFAULT_TIMEOUT, PoseTracker, select_body
from .natnet_url import NatNetConfig, parse_url

__all__ = ["CONNECT_TIMEOUT", "DEFAULT_TIMEOUT", "Calibration", "NatNetClient", "NatNetConfig", "NatNetPose",
           "PoseTracker", "calibrate_pose", "mocap_check", "motive_to_plane", "parse_url", "plane_to_motive",
           "plant_with_pose", "pose_source_from_url", "select_body"]


class NatNetPose(PoseSource):
    """Pose of a rigid body streamed by Motive, as the adapter's pose source.

    Parameters
    ----------
    url : str
        ``natnet://HOST[:PORT]?body=NAME_OR_ID[&up=y|z][&multicast=GROUP][&local=IP]
        [&timeout=S][&offset=DX,DY][&heading=DEG]``.
    clock : callable
        Monotonic seconds, for the hold and timeout logic.
    connect_timeout : float
        Handshake and first tracked frame within this time [s].
    """

    name = "NatNet (OptiTrack Motive)"

    def __init__(self, url, clock=time.monotonic, connect_timeout=CONNECT_TIMEOUT):
        self.cfg = parse_url(url)
        self.url = self.cfg.url
        self.clock = clock
        self.connect_timeout = connect_timeout
        self.client = None
        self.tracker = None
        self.obstacles = None

    @property
    def obstacle_shapes(self):
        """The obstacle bodies the URL names (``obstacles=``), as TrackedShape."""
        return list(self.cfg.obstacles)

    def obstacle_source(self):
        """What the run's movers unit samples: the obstacle bodies' newest poses and velocities."""
        return _ObstacleSource(self)

    def start(self, unit=None):
        """Connect, select the body, wait for its first tracked frame."""
        self.stop()
        client = NatNetClient(self.cfg, self.clock, self.connect_timeout)
        try:
            client.connect()
            body_id, body_name = select_body(client.models, self.cfg.body, self.url)
            self.tracker = PoseTracker(body_id, body_name, self.cfg.up, self.cfg.calibration,
                                       self.cfg.timeout, client.info.clock_frequency, client.where)
            client.tracker = self.tracker
            if self.cfg.obstacles:
                self.obstacles = ObstacleTrackers(self.cfg.obstacles, client.models, self.url, self.cfg.up)
                client.on_frame = self.obstacles.feed
            client.start()
            give_up = self.clock() + self.connect_timeout
            while True:
                with client.lock:
                    missing = self.obstacles.missing() if self.obstacles is not None else []
                    if self.tracker.good is not None and self.tracker.state == "ok" and not missing:
                        break
                    frames = self.tracker.frames
                if self.clock() >= give_up and self.tracker.good is not None and missing:
                    raise CosimError(f"pose from {client.where}: obstacle bodies {', '.join(missing)} "
                                     f"not tracked within {self.connect_timeout:g} s")
                if self.clock() >= give_up:
                    what = (f"{frames} frames arrived, none with the body tracked" if frames
                            else "no frame of data arrived")
                    raise CosimError(f"pose from {client.where}: rigid body '{body_name}' (ID {body_id}) "
                                     f"not tracked within {self.connect_timeout:g} s ({what}); is it in "
                                     "view, and is the local interface right (local=IP)?")
                time.sleep(0.005)
        except BaseException:
            client.close()
            raise
        self.client = client
        return self

    def pose(self, telemetry=None):
        with self.client.lock:
            return self.tracker.pose(self.clock())

    def stats(self):
        """For the run summary: rate, latency, pose age, lost frames, rejected and bad packets."""
        if self.tracker is None:
            return {}
        lock = self.client.lock if self.client is not None else threading.Lock()
        with lock:
            out = self.tracker.stats()
        out["url"] = self.url
        if self.obstacles is not None:
            with lock:
                out["obstacle_frames"] = self.obstacles.stats()
        client = self.client or getattr(self, "_last_client", None)
        if client is not None:
            out["natnet_version"] = ".".join(str(v) for v in client.version)
            out["receive_errors"] = client.errors
        return out

    @property
    def local_address(self):
        return self.client.local_address

    def stop(self):
        client, self.client = self.client, None
        if client is not None:
            self._last_client = client
            client.close()


class _ObstacleSource:
    """The obstacle bodies of a :class:`NatNetPose` as a movers unit's source (``start``, ``sample``)."""

    measured = True

    def __init__(self, pose):
        self.pose = pose

    def start(self, t):
        """Nothing to do: the pose source (the plant's) connects."""

    def sample(self, t):
        """``(x, y, theta, vx, vy)`` of every obstacle body now (the last tracked one held)."""
        trackers = self.pose.obstacles
        if trackers is None or self.pose.client is None:     # the plant has not connected yet
            return None
        with self.pose.client.lock:
            return [v if v is not None else (0.0,) * 5 for v in trackers.latest]


def pose_source_from_url(url):
    """The :class:`PoseSource` a ``--pose`` URL names (``natnet://...``)."""
    if str(url).startswith("natnet:"):
        return NatNetPose(url)
    raise ConfigError(f"--pose '{url}': unknown pose source (use natnet://HOST[:PORT]?body=NAME_OR_ID)")


def plant_with_pose(spec, url, name="plant"):
    """The serial plant unit on ``spec`` (a port or pyserial URL) with the pose from ``url``."""
    from ..parking.unit_spec import unit_kind
    from .adapter import SerialPlantUnit
    text = str(spec)
    if unit_kind(text) != "serial":
        raise ConfigError(f"--pose needs a robot as the plant (--plant PORT), not '{text}'")
    return SerialPlantUnit(text, name, pose_source=pose_source_from_url(url))
