"""The robot's pose from OptiTrack Motive over NatNet: a :class:`PoseSource` for the adapter.

``natnet://HOST[:PORT]?body=NAME_OR_ID[&up=y|z][&multicast=GROUP][&local=IP][&timeout=S]
[&offset=DX,DY][&heading=DEG]`` (see docs/rig.md):

- connects like the SDK's clients do: NAT_CONNECT to the command port (default 1510),
  the server info gives the bitstream version and the clock of the frame timestamps,
  NAT_REQUEST_MODELDEF gives the rigid bodies; the body is picked by name or streaming ID;
- receives the frames on one thread (a ``select`` over the command socket, which
  carries unicast frames, and the data socket of a multicast group); a datagram from
  any other address than the named Motive host is rejected and counted;
- turns Motive's frame into the paper's plane frame (Y up: x = X, y = -Z, theta about
  +Y; Z up: x = X, y = Y, theta about +Z; theta is the heading of the rigid body's
  local +X axis) and applies the calibration (heading offset, then the offset from the
  rigid body's pivot to the robot's centre of mass in the robot's body frame);
- holds the last tracked pose for at most ``timeout`` (default 0.1 s) when tracking is
  lost, the body leaves the frames or no frame comes, then raises a one-line
  :class:`~mamr_cosim.errors.CosimError`: the adapter then commands the safe state.
"""

import math
import select
import socket
import threading
import time
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlsplit

from ..errors import ConfigError, CosimError
from ..model import wrap_angle
from . import natnet as N
from .adapter import PoseSource, percentile

DEFAULT_TIMEOUT = 0.1        # hold the last pose this long [s]
CONNECT_TIMEOUT = 2.0        # server info, model definitions and the first tracked frame within [s]
CONNECT_RETRY = 0.25         # resend a request after [s]
KEEPALIVE = 1.0              # unicast keep-alive period [s]
_QUERY_KEYS = ("body", "up", "multicast", "local", "timeout", "offset", "heading")


# -- frames -----------------------------------------------------------------------------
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


# -- URL --------------------------------------------------------------------------------
@dataclass
class NatNetConfig:
    """A parsed ``natnet://`` URL."""

    url: str
    host: str
    port: int = N.COMMAND_PORT
    body: str = None
    up: str = "y"
    multicast: str = None
    local: str = None
    timeout: float = DEFAULT_TIMEOUT
    calibration: Calibration = None


def parse_url(url, need_body=True):
    """:class:`NatNetConfig` of a ``natnet://`` URL; ConfigError (one line) for a bad one."""
    text = str(url)
    parts = urlsplit(text)
    if parts.scheme != "natnet" or not parts.hostname:
        raise ConfigError(f"pose source '{text}' must look like natnet://HOST[:PORT]?body=NAME_OR_ID")
    try:
        port = parts.port or N.COMMAND_PORT
    except ValueError:
        raise ConfigError(f"pose source '{text}': the port is not a number from 1 to 65535") from None
    q = dict(parse_qsl(parts.query, keep_blank_values=True))
    unknown = sorted(set(q) - set(_QUERY_KEYS))
    if unknown:
        raise ConfigError(f"pose source '{text}': unknown option(s) {', '.join(unknown)} "
                          f"(known: {', '.join(_QUERY_KEYS)})")
    cfg = NatNetConfig(text, parts.hostname, port, body=q.get("body") or None)
    if need_body and cfg.body is None:
        raise ConfigError(f"pose source '{text}' names no rigid body; add ?body=NAME_OR_ID")
    cfg.up = q.get("up", "y").lower()
    if cfg.up not in ("y", "z"):
        raise ConfigError(f"pose source '{text}': up must be y or z (got {q['up']!r})")
    if "multicast" in q:
        cfg.multicast = q["multicast"] or N.MULTICAST_GROUP
        _check_ip(text, "multicast", cfg.multicast)
        if not 224 <= int(cfg.multicast.split(".")[0]) <= 239:
            raise ConfigError(f"pose source '{text}': {cfg.multicast} is not a multicast group "
                              "(224.x to 239.x)")
    if "local" in q:
        cfg.local = q["local"]
        _check_ip(text, "local", cfg.local)

    def number(key, default):
        try:
            v = float(q.get(key, default))
        except ValueError:
            raise ConfigError(f"pose source '{text}': {key}={q[key]!r} is not a number") from None
        if not math.isfinite(v):
            raise ConfigError(f"pose source '{text}': {key} must be finite")
        return v

    cfg.timeout = number("timeout", DEFAULT_TIMEOUT)
    if not cfg.timeout > 0:
        raise ConfigError(f"pose source '{text}': timeout must be positive (got {cfg.timeout:g})")
    dx = dy = 0.0
    if "offset" in q:
        try:
            dx, dy = (float(v) for v in q["offset"].split(","))
        except ValueError:
            raise ConfigError(f"pose source '{text}': offset must be DX,DY in metres "
                              f"(got {q['offset']!r})") from None
    cfg.calibration = Calibration(dx, dy, math.radians(number("heading", 0.0)))
    return cfg


def _check_ip(text, key, value):
    try:
        socket.inet_aton(value)
        if value.count(".") != 3:
            raise OSError
    except OSError:
        raise ConfigError(f"pose source '{text}': {key}={value!r} is not an IPv4 address") from None


# -- the tracking logic (clock injected) --------------------------------------------------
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


# -- the client -------------------------------------------------------------------------
class NatNetClient:
    """The socket side: handshake, one receive thread, source-address filter.

    Parameters
    ----------
    cfg : NatNetConfig
    clock : callable
        Monotonic seconds (receive times, hold and timeout logic).
    connect_timeout : float
        Server info and model definitions must come within this time [s].
    """

    def __init__(self, cfg, clock=time.monotonic, connect_timeout=CONNECT_TIMEOUT):
        self.cfg, self.clock, self.connect_timeout = cfg, clock, connect_timeout
        try:
            self.server_ip = socket.gethostbyname(cfg.host)
        except OSError:
            raise ConfigError(f"pose source '{cfg.url}': cannot resolve host '{cfg.host}'") from None
        self.where = f"Motive at {cfg.host}:{cfg.port}"
        self.info = None
        self.models = None
        self.tracker = None
        self.on_frame = None
        self.lock = threading.Lock()
        self.rejected = 0
        self.bad = 0
        self.errors = 0
        self.other = 0
        self._stop = threading.Event()
        self._thread = None
        self.data = None
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.cmd.bind((cfg.local or "0.0.0.0", 0))
        except OSError as exc:
            self.cmd.close()
            raise ConfigError(f"pose source '{cfg.url}': cannot bind to local={cfg.local}: "
                              f"{exc.strerror}") from None

    @property
    def local_address(self):
        """(ip, port) of the command socket (where unicast frames arrive)."""
        return self.cmd.getsockname()

    def _send(self, data):
        try:
            self.cmd.sendto(data, (self.server_ip, self.cfg.port))
        except OSError as exc:
            raise CosimError(f"cannot send to {self.where}: {exc.strerror}") from None

    def _request(self, request, answer, what):
        """Send ``request`` until a datagram of type ``answer`` comes from the server; its bytes."""
        give_up = self.clock() + self.connect_timeout
        while True:
            self._send(request)
            until = min(give_up, self.clock() + CONNECT_RETRY)
            while True:
                left = until - self.clock()
                if left <= 0:
                    break
                if not select.select([self.cmd], [], [], left)[0]:
                    continue
                data, addr = self.cmd.recvfrom(65535)
                if addr[0] != self.server_ip:
                    self.rejected += 1
                    continue
                try:
                    msg_id, _ = N.split_packet(data)
                except N.NatNetDecodeError:
                    self.bad += 1
                    continue
                if msg_id == answer:
                    return data
            if self.clock() >= give_up:
                raise CosimError(f"no {what} from {self.where} within {self.connect_timeout:g} s; is Motive "
                                 "streaming (Edit > Settings > Streaming: Broadcast Frame Data on), and is "
                                 "this host allowed through its firewall (UDP 1510/1511)?")

    def connect(self):
        """Server info and model definitions (blocking); returns self."""
        try:
            info = self._request(N.encode_connect(), N.NAT_SERVERINFO, "server info")
            self.info = N.decode_server_info(info)
        except N.NatNetDecodeError as exc:
            raise CosimError(f"{self.where} sent a server info this client cannot read: {exc}") from None
        major, minor = self.info.natnet_version[:2]
        if not N.MIN_MAJOR <= major <= N.MAX_MAJOR:
            raise CosimError(f"{self.where} streams NatNet {major}.{minor}; this client reads 3.0 to 4.x "
                             "(Motive 2.0 and later)")
        self.version = (major, minor)
        try:
            self.models = N.decode_model_definitions(
                self._request(N.encode_request(N.NAT_REQUEST_MODELDEF), N.NAT_MODELDEF, "model definitions"),
                self.version)
        except N.NatNetDecodeError as exc:
            raise CosimError(f"{self.where} sent model definitions this client cannot read: {exc}") from None
        if self.cfg.multicast:
            self._join(self.cfg.multicast, self.info.data_port)
        return self

    def _join(self, group, port):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((group, port))
            iface = socket.inet_aton(self.cfg.local or "0.0.0.0")
            s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + iface)
        except OSError as exc:
            s.close()
            on = f" on {self.cfg.local}" if self.cfg.local else ""
            raise ConfigError(f"pose source '{self.cfg.url}': cannot join multicast group {group}:{port}"
                              f"{on}: {exc.strerror}") from None
        self.data = s

    def start(self):
        """Start the receive thread."""
        self._thread = threading.Thread(target=self._loop, name="natnet-client", daemon=True)
        self._thread.start()

    def _loop(self):
        socks = [s for s in (self.cmd, self.data) if s is not None]
        next_keepalive = self.clock() + KEEPALIVE
        while not self._stop.is_set():
            try:
                ready = select.select(socks, [], [], 0.05)[0]
            except (OSError, ValueError):
                return
            for s in ready:
                self._drain(s)
            if self.data is None and self.clock() >= next_keepalive:
                next_keepalive = self.clock() + KEEPALIVE
                try:
                    self.cmd.sendto(N.encode_request(N.NAT_KEEPALIVE), (self.server_ip, self.cfg.port))
                except OSError:
                    pass

    def _drain(self, s):
        for _ in range(256):
            try:
                data, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            rx = self.clock()
            try:
                self._handle(data, addr, rx)
            except Exception:            # never out of the receive loop
                with self.lock:
                    self.errors += 1
            try:
                if not select.select([s], [], [], 0)[0]:
                    return
            except (OSError, ValueError):
                return

    def _handle(self, data, addr, rx):
        with self.lock:
            if addr[0] != self.server_ip:
                self.rejected += 1
                if self.tracker is not None:
                    self.tracker.rejected_packets += 1
                return
            try:
                msg_id, _ = N.split_packet(data)
                if msg_id != N.NAT_FRAMEOFDATA:
                    self.other += 1
                    return
                frame = N.decode_frame(data, self.version)
            except N.NatNetDecodeError:
                self.bad += 1
                if self.tracker is not None:
                    self.tracker.bad_packets += 1
                return
            if self.tracker is not None:
                self.tracker.feed(frame, rx)
            if self.on_frame is not None:
                self.on_frame(frame, rx)

    def close(self):
        """Stop the thread, say goodbye (unicast), close the sockets; safe to call twice."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self.cmd.fileno() >= 0 and self.info is not None and self.data is None:
            try:
                self.cmd.sendto(N.encode_request(N.NAT_DISCONNECT), (self.server_ip, self.cfg.port))
            except OSError:
                pass
        for s in (self.cmd, self.data):
            if s is not None:
                s.close()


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
            client.start()
            give_up = self.clock() + self.connect_timeout
            while True:
                with client.lock:
                    if self.tracker.good is not None and self.tracker.state == "ok":
                        break
                    frames = self.tracker.frames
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


def _listen(url, seconds, clock, on_frame=None, need_body=False):
    """Connect, receive for ``seconds``; (cfg, client, tracker, body) with the client closed."""
    cfg = parse_url(url, need_body=need_body)
    client = NatNetClient(cfg, clock)
    try:
        client.connect()
        body = select_body(client.models, cfg.body, cfg.url) if cfg.body else (None, None)
        tracker = PoseTracker(body[0], body[1], cfg.up, cfg.calibration, cfg.timeout,
                              client.info.clock_frequency, client.where)
        client.tracker = tracker
        client.on_frame = on_frame
        client.start()
        time.sleep(seconds)
    finally:
        client.close()
    return cfg, client, tracker, body


def mocap_check(url, seconds=2.0, clock=time.monotonic):
    """What Motive streams, for ``mamr-cosim mocap-check``: bodies, rate, latency, the body's plane pose.

    Returns
    -------
    dict
        ``bodies`` (name, id, seen in the frames), ``frames``, ``rate_hz``, latency
        percentiles, ``lost_frames``, ``rejected_packets``, ``bad_packets``, and for the
        URL's body ``x``, ``y`` [m], ``theta_deg`` (calibrated; None when not tracked).
    """
    cfg, client, tracker, (body_id, body_name) = _listen(url, seconds, clock)
    s = tracker.stats()
    out = {"server": client.info.name, "natnet_version": ".".join(str(v) for v in client.version),
           "bodies": [{"name": d.name, "id": d.id, "seen": d.id in tracker.bodies_seen}
                      for d in client.models.rigid_bodies],
           "seconds": seconds}
    out.update({k: s[k] for k in ("frames", "rate_hz", "latency_p50_ms", "latency_p99_ms", "lost_frames",
                                  "untracked_frames", "rejected_packets", "bad_packets")})
    if body_name is not None:
        good = tracker.good
        out.update({"body": body_name, "body_id": body_id, "tracked": tracker.state == "ok"})
        if good is not None:
            (x, y, th), rx = good[0], good[1]
            out.update({"x": x, "y": y, "theta_deg": math.degrees(th),
                        "pose_age_ms": round(1e3 * (clock() - rx + good[2]), 3)})
        else:
            out.update({"x": None, "y": None, "theta_deg": None, "pose_age_ms": None})
    return out


def calibrate_pose(url, known, seconds=1.0, clock=time.monotonic):
    """Calibration that maps the rigid body onto the robot placed at ``known`` (x, y, theta).

    Averages the rigid body's uncalibrated plane pose over ``seconds`` (heading as a
    circular mean) and returns ``(Calibration, samples, url)``: the URL with ``offset``
    and ``heading`` set to the result.
    """
    raw = []
    cfg = parse_url(url)

    def take(frame, rx):
        rb = frame.rigid_body(body[0]) if body[0] is not None else None
        if rb is not None and rb.tracking_valid:
            raw.append(motive_to_plane(rb.pos, rb.rot, cfg.up))

    body = [None]
    client = NatNetClient(cfg, clock)
    try:
        client.connect()
        body = select_body(client.models, cfg.body, cfg.url)
        client.on_frame = take
        client.start()
        time.sleep(seconds)
    finally:
        client.close()
    if not raw:
        raise CosimError(f"{client.where}: rigid body '{body[1]}' (ID {body[0]}) was not tracked in "
                         f"{seconds:g} s; nothing to calibrate from")
    n = len(raw)
    mean = (sum(p[0] for p in raw) / n, sum(p[1] for p in raw) / n,
            math.atan2(sum(math.sin(p[2]) for p in raw), sum(math.cos(p[2]) for p in raw)))
    cal = Calibration.from_known_pose(mean, known)
    parts = urlsplit(cfg.url)
    q = [(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True) if k not in ("offset", "heading")]
    q += [("offset", f"{cal.dx:.4f},{cal.dy:.4f}"), ("heading", f"{math.degrees(cal.heading):.3f}")]
    new_url = f"natnet://{parts.netloc}?" + "&".join(f"{k}={v}" for k, v in q)
    return cal, n, new_url
