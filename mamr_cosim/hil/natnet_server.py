"""A Motive emulator: answers NatNet requests and streams one rigid body's pose.

:class:`NatNetServer` listens on a command port like Motive does: a NAT_CONNECT gets
the server info (and, in unicast, makes the sender a client: frames go to the address
the connect came from), NAT_REQUEST_MODELDEF gets the model definitions, NAT_DISCONNECT
ends a client.  A thread streams a frame of data every ``1 / rate`` seconds (unicast to
every client, or to a multicast group on the data port) with the pose last given to
:meth:`NatNetServer.publish` (or read from ``source``), seeded position and heading
noise, dropouts (the frame number still advances, as when Motive drops a frame) and a
latency (each frame leaves ``latency`` seconds after its mid-exposure time, and its
timestamps say so).

Obstacles (``obstacles``: :class:`~mamr_cosim.model.obstacles.Circle` or ``Box``, fixed,
at a constant velocity or on a path, each with a name) are streamed too, each as a named
rigid body of the model definitions (IDs after the robot's) and in every frame, at its
pose at the time since the first client's NAT_CONNECT (the run's clock; before it, their
pose at 0), without noise or dropouts of their own.

The plane pose (x, y, theta) is turned into Motive's frame with the same axis map the
client uses (:func:`mamr_cosim.hil.motive_frame.plane_to_motive`).
"""

import heapq
import random
import select
import socket
import threading
import time

from . import natnet as N
from .motive_frame import plane_to_motive


class NatNetServer:
    """Stream the pose of one rigid body over NatNet, as Motive would.

    Parameters
    ----------
    host : str
        Address of the command socket (and the sender address of the frames).
    port : int
        Command port (Motive's default 1510; 0 picks a free port, see :attr:`address`).
    rate : float
        Frames per second.
    latency : float
        Seconds from a frame's mid-exposure to its transmission.
    noise : float
        Standard deviation of the position noise [m] (each plane axis).
    heading_noise : float
        Standard deviation of the heading noise [rad].
    dropout : float
        Probability that a frame is not sent.
    seed : int
        Seed of the noise and the dropouts.
    multicast : str, optional
        Stream to this group on ``data_port`` instead of unicast to the clients.
    data_port : int
        Data port announced in the server info (multicast destination port).
    version : tuple
        NatNet bitstream version of the frames, e.g. ``(4, 1)`` or ``(3, 1)``.
    body_name, body_id : str, int
        The rigid body streamed.
    up : str
        ``"y"`` (Motive's default) or ``"z"``.
    height : float
        Height of the rigid body's pivot above the floor [m].
    stop_after : float, optional
        Stop streaming frames this many seconds after the first client's NAT_CONNECT (a
        fault to test against); requests are still answered.
    on_stop : callable, optional
        ``on_stop(t)`` when the stream stops for ``stop_after``.
    source : callable, optional
        ``source()`` -> (x, y, theta) or None (not tracked), called at every exposure;
        without it the pose comes from :meth:`publish`.
    clock : callable
        Monotonic seconds.
    obstacles : sequence of Circle or Box, optional
        Obstacle bodies streamed beside the robot's, by their names (IDs ``body_id + 1``
        on).
    """

    def __init__(self, host="127.0.0.1", port=N.COMMAND_PORT, rate=120.0, latency=0.004, noise=0.0,
                 heading_noise=0.0, dropout=0.0, seed=0, multicast=None, data_port=N.DATA_PORT,
                 version=(4, 1), body_name="MAMR", body_id=1, up="y", height=0.1, source=None,
                 stop_after=None, on_stop=None, clock=time.monotonic, obstacles=()):
        if not rate > 0:
            raise ValueError(f"frame rate must be positive (got {rate})")
        if not 0.0 <= dropout <= 1.0:
            raise ValueError(f"dropout must be between 0 and 1 (got {dropout})")
        if not latency >= 0:
            raise ValueError(f"latency must be zero or positive (got {latency})")
        if up not in ("y", "z"):
            raise ValueError(f"up axis must be y or z (got {up!r})")
        self.host, self.rate, self.latency = host, float(rate), float(latency)
        self.noise, self.heading_noise, self.dropout = float(noise), float(heading_noise), float(dropout)
        self.multicast, self.data_port = multicast, int(data_port)
        self.version = N.version_tuple(version)
        self.body_name, self.body_id, self.up, self.height = body_name, int(body_id), up, float(height)
        self.source, self.clock = source, clock
        self.stop_after, self.on_stop = stop_after, on_stop
        self.streaming_stopped = False
        self._t_connect = None
        self.info = N.ServerInfo(name="Motive (mamr-cosim emulator)", version=(3, 1, 0, 0),
                                 natnet_version=(*self.version, 0, 0), data_port=self.data_port,
                                 multicast=multicast is not None,
                                 multicast_group=multicast or N.MULTICAST_GROUP)
        self.obstacles = list(obstacles)
        names = [body_name] + [o.name for o in self.obstacles]
        if not all(names) or len(set(names)) != len(names):
            raise ValueError(f"every streamed body needs its own name (got {names})")
        self.obstacle_ids = [self.body_id + 1 + k for k in range(len(self.obstacles))]
        markers = [(0.05, 0.0, 0.0, 0, "Marker1"), (-0.03, 0.0, 0.04, 0, "Marker2"),
                   (-0.03, 0.0, -0.02, 0, "Marker3")]
        self.models = N.ModelDefinitions(rigid_bodies=[
            N.RigidBodyDescription(name, i, -1, (0.0, 0.0, 0.0), markers)
            for name, i in zip(names, [self.body_id, *self.obstacle_ids], strict=True)])
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._pose = None                 # (x, y, theta, tracked) from publish
        self._clients = set()
        self._stop = threading.Event()
        self._thread = None
        self.counters = {"frames": 0, "dropped": 0, "sent": 0, "requests": 0, "unrecognized": 0,
                         "bad_packets": 0}
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.cmd.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.cmd.bind((host, port))
        self.data = None
        if multicast is not None:
            self.data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            self.data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self.data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(host))
            self.data.bind((host, 0))

    @property
    def address(self):
        """(host, command port) the server listens on."""
        return self.cmd.getsockname()

    # -- the pose -------------------------------------------------------------------------
    def publish(self, t, x, y, theta, tracked=True):
        """Set the pose streamed from now on (plane frame: metres, radians); ``t`` is informational."""
        with self._lock:
            self._pose = (float(x), float(y), float(theta), bool(tracked))

    def _sample(self):
        if self.source is not None:
            p = self.source()
            return None if p is None else (*p, True)
        with self._lock:
            return self._pose

    # -- running --------------------------------------------------------------------------
    def start(self):
        """Serve in a thread (once; a second call does nothing); returns self."""
        if self._thread is not None:
            return self
        self._thread = threading.Thread(target=self.serve, name="natnet-server", daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop serving and close the sockets; safe to call twice."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        for s in (self.cmd, self.data):
            if s is not None:
                s.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _ticks(self, t):
        return int(round((t - self._t0) * self.info.clock_frequency))

    def serve(self):
        """The server loop (runs until :meth:`stop`)."""
        self._t0 = self.clock()
        period = 1.0 / self.rate
        k = 0
        pending = []                          # (send time, frame number, frame)
        while not self._stop.is_set():
            now = self.clock()
            next_exposure = self._t0 + k * period
            waits = [next_exposure - now, 0.05]
            if pending:
                waits.append(pending[0][0] - now)
            try:
                ready, _, _ = select.select([self.cmd], [], [], max(0.0, min(waits)))
            except (OSError, ValueError):
                break
            if ready:
                self._answer()
            now = self.clock()
            while next_exposure <= now:
                self._expose(k, next_exposure, pending)
                k += 1
                next_exposure = self._t0 + k * period
            while pending and pending[0][0] <= now:
                _, _, frame = heapq.heappop(pending)
                frame.stamp_transmit = self._ticks(self.clock())
                self._send(N.encode_frame(frame, self.version))

    def _expose(self, k, t_exp, pending):
        if self.streaming_stopped:
            return
        if (self.stop_after is not None and self._t_connect is not None
                and t_exp - self._t_connect >= self.stop_after):
            self.streaming_stopped = True
            if self.on_stop is not None:
                self.on_stop(t_exp - self._t0)
            return
        self.counters["frames"] += 1
        pose = self._sample()
        if self._rng.random() < self.dropout:
            self.counters["dropped"] += 1
            return
        rbs = []
        if pose is not None:
            x, y, th, tracked = pose
            if self.noise:
                x += self._rng.gauss(0.0, self.noise)
                y += self._rng.gauss(0.0, self.noise)
            if self.heading_noise:
                th += self._rng.gauss(0.0, self.heading_noise)
            pos, rot = plane_to_motive(x, y, th, self.up, self.height)
            rbs.append(N.RigidBody(self.body_id, pos, rot, 0.0002 if tracked else 0.0,
                                   N.RB_TRACKING_VALID if tracked else 0))
        if self.obstacles:
            t_run = t_exp - self._t_connect if self._t_connect is not None else 0.0
            for body_id, o in zip(self.obstacle_ids, self.obstacles, strict=True):
                pos, rot = plane_to_motive(*o.pose(t_run), self.up, self.height)
                rbs.append(N.RigidBody(body_id, pos, rot, 0.0002, N.RB_TRACKING_VALID))
        secs = t_exp - self._t0
        frame = N.Frame(frame_number=k, rigid_bodies=rbs, timestamp=secs,
                        stamp_camera_mid_exposure=self._ticks(t_exp),
                        stamp_data_received=self._ticks(t_exp + min(self.latency, 0.001)),
                        precision_seconds=int(secs), precision_fraction=int((secs % 1.0) * 2 ** 32))
        heapq.heappush(pending, (t_exp + self.latency, k, frame))

    def _send(self, data):
        try:
            if self.data is not None:
                self.data.sendto(data, (self.multicast, self.data_port))
                self.counters["sent"] += 1
                return
            for addr in list(self._clients):
                self.cmd.sendto(data, addr)
                self.counters["sent"] += 1
        except OSError:
            pass

    def _answer(self):
        for _ in range(64):
            try:
                data, addr = self.cmd.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            self._request(data, addr)
            if not select.select([self.cmd], [], [], 0)[0]:
                return

    def _request(self, data, addr):
        try:
            msg_id, _ = N.split_packet(data)
        except N.NatNetDecodeError:
            self.counters["bad_packets"] += 1
            return
        self.counters["requests"] += 1
        if msg_id == N.NAT_CONNECT:
            if self._t_connect is None:
                self._t_connect = self.clock()
            if self.multicast is None:
                self._clients.add(addr)
            reply = N.encode_server_info(self.info)
        elif msg_id == N.NAT_REQUEST_MODELDEF:
            reply = N.encode_model_definitions(self.models, self.version)
        elif msg_id == N.NAT_KEEPALIVE:
            return
        elif msg_id == N.NAT_DISCONNECT:
            self._clients.discard(addr)
            return
        else:
            self.counters["unrecognized"] += 1
            reply = N.packet(N.NAT_UNRECOGNIZED_REQUEST)
        try:
            self.cmd.sendto(reply, addr)
        except OSError:
            pass
