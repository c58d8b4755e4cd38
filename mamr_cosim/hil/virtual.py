"""Virtual robot: the plant model behind the device protocol, in real time, with faults.

It runs :class:`~mamr_cosim.hil.device.DeviceCore` (the firmware's logic) on one end
of a byte stream (a pseudo-terminal, or a socket pair for the in-process
``vrobot://`` URL handler) and steps :class:`~mamr_cosim.model.Plant` to the wall
clock whenever the device reads the pose or changes the actuators, so the model sees
exactly the piecewise-constant inputs the device applied, at the times it applied them.
"""

import errno
import os
import random
import select
import sys
import threading
import time
from dataclasses import dataclass

from ..model import Plant, PlantParams
from . import protocol as P
from .device import U32, DeviceCore, Hardware

#: longest the loop sleeps without looking at the clock [s]
IDLE_WAIT = 0.02
#: bytes the robot holds for a host that does not read (the stream's own buffer comes first); more is
#: dropped whole, frame by frame as the device wrote them, and counted in ``tx_overflow``
TX_BUFFER = 4096


class ModelHardware(Hardware):
    """The plant model as the device's motor, brakes and pose sensor.

    With ``report_pose=False`` the device reports no pose (no CAP_POSE, zeros in the
    telemetry, as the paper's firmware): the pose then comes from motion capture, e.g. the
    NatNet emulator reading :meth:`pose_now` from its own thread (hence the lock).
    """

    def __init__(self, plant, clock, on_actuate=None, report_pose=True, noise=None, wall_clock=None):
        self.plant = plant
        self.clock = clock
        self.wall_clock = wall_clock or clock    # what the motion capture's pose is taken at
        self.t_model = clock()
        self.inputs = (0.0, True, True)
        self.on_actuate = on_actuate
        self.report_pose = report_pose
        self.capabilities = P.CAP_WHEEL_SPEEDS | (P.CAP_POSE if report_pose else 0)
        self.lock = threading.Lock()
        self.noise = noise
        self._exact = True          # no noise from a set pose until the first actuation

    def advance(self, now=None):
        with self.lock:
            now = self.clock() if now is None else now
            dt = now - self.t_model
            if dt > 0.0:
                self.plant.step(self.inputs[0], self.inputs[1], self.inputs[2], dt)
                self.t_model = now

    def actuate(self, force, brake_1, brake_2):
        self.advance()
        with self.lock:
            self._exact = False
            self.inputs = (float(force), bool(brake_1), bool(brake_2))
        if self.on_actuate is not None:
            self.on_actuate(*self.inputs)

    def sense(self):
        self.advance()
        with self.lock:
            p = self.plant
            w1, w2 = p.wheel_speeds
            if not self.report_pose:
                return (0.0, 0.0, 0.0, w1, w2)
            if self.noise is None or self._exact:
                return (p.x, p.y, p.theta, w1, w2)
            dx, dy, dth = self.noise.sample()
            return (p.x + dx, p.y + dy, p.theta + dth, w1, w2)

    def pose_now(self):
        """(x, y, theta) of the model at the wall clock's now (any thread)."""
        self.advance(self.wall_clock())
        with self.lock:
            return (self.plant.x, self.plant.y, self.plant.theta)

    def set_pose(self, x, y, theta):
        self.advance()
        with self.lock:
            self.plant.reset(x, y, theta)
            self._exact = True      # the pose as set, until the next actuation (the host checks it)


@dataclass
class PoseNoise:
    """Gaussian noise on the pose the virtual robot reports (a motion-capture-like sensor).

    Parameters
    ----------
    position : float
        Standard deviation of x and y [m].
    heading : float
        Standard deviation of theta [rad].
    seed : int
        Seed of the noise (the same seed gives the same sequence).
    """

    position: float = 0.0
    heading: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("position", "heading"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0 and v < float("inf")):
                raise ValueError(f"pose noise {name} must be zero or positive (got {v!r})")
        self._rng = random.Random(f"pose-noise-{self.seed}")

    def sample(self):
        """One (dx, dy, dtheta) draw."""
        g = self._rng.gauss
        return g(0.0, self.position), g(0.0, self.position), g(0.0, self.heading)


@dataclass
class Faults:
    """Byte-level fault injection (rates are probabilities per byte)."""

    drop: float = 0.0
    corrupt: float = 0.0
    delay: float = 0.0
    delay_time: float = 0.02
    direction: str = "both"      # "both", "tx" (device -> host) or "rx" (host -> device)
    stop_after: float = None     # stop answering (and listening) this many seconds after start
    reset_at: float = None       # reboot the device this many seconds after start
    seed: int = 0

    def __post_init__(self):
        for name in ("drop", "corrupt", "delay"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"fault rate {name} must be between 0 and 1 (got {v})")
        if self.direction not in ("both", "tx", "rx"):
            raise ValueError(f"fault direction must be both, tx or rx (got {self.direction!r})")

    @property
    def any_bytes(self):
        return self.drop > 0 or self.corrupt > 0 or self.delay > 0


class _Lane:
    """One direction of the byte stream: faults applied, bytes released on time, in order."""

    def __init__(self, faults, active, rng):
        self.faults = faults if active and faults.any_bytes else None
        self.rng = rng
        self.queue = []           # (release time, bytes)
        self.hold_until = 0.0
        self.counts = {"dropped": 0, "corrupted": 0, "delayed": 0}

    def push(self, data, now):
        if not data:
            return
        f = self.faults
        if f is None:
            self._append(now, bytes(data))
            return
        rnd = self.rng.random
        out = bytearray()
        for byte in data:
            if f.drop and rnd() < f.drop:
                self.counts["dropped"] += 1
                continue
            if f.corrupt and rnd() < f.corrupt:
                byte ^= self.rng.randrange(1, 256)
                self.counts["corrupted"] += 1
            if f.delay and rnd() < f.delay:
                self._append(now, bytes(out))
                out.clear()
                self.hold_until = max(self.hold_until, now) + f.delay_time
                self.counts["delayed"] += 1
            out.append(byte)
        self._append(now, bytes(out))

    def _append(self, now, data):
        if data:
            self.queue.append((max(now, self.hold_until), data))

    def due(self, now):
        out = bytearray()
        while self.queue and self.queue[0][0] <= now:
            out += self.queue.pop(0)[1]
        return bytes(out)

    def next_release(self):
        return self.queue[0][0] if self.queue else None


class VirtualRobot:
    """Device emulator on a file descriptor (pty master or socket end).

    Parameters
    ----------
    fd : int
        Read/write end of the byte stream to the host.
    noise : PoseNoise, optional
        Noise on the reported pose (none by default; the answer to SET_POSE is exact).
    params : PlantParams, optional
        Physics of the emulated robot.
    faults : Faults, optional
        Fault injection.
    report : callable, optional
        ``report(event, **data)`` for events: ``boot``, ``armed``, ``safe`` (with
        ``reason``), ``actuate``, ``silent``, ``reset``, ``exit``.
    """

    def __init__(self, fd, params=None, faults=None, report=None, clock=time.monotonic, pose=(0.0, 0.0, 0.0),
                 report_pose=True, noise=None):
        self.fd = fd
        self.faults = faults or Faults()
        self.report = report or (lambda event, **data: None)
        self.clock = clock
        self.plant = Plant(params or PlantParams(), *pose)
        # the model is stepped to the time the device stamps on what it does (not to the clock when
        # the loop gets to it), so a late wake-up of this process does not move the physics away
        # from the timestamps in the telemetry
        self._stamp = clock()
        self.hw = ModelHardware(self.plant, lambda: self._stamp, self._actuated, report_pose, noise, clock)
        self._stop = threading.Event()
        rng = random.Random(self.faults.seed)
        d = self.faults.direction
        self.tx = _Lane(self.faults, d in ("both", "tx"), rng)
        self.rx = _Lane(self.faults, d in ("both", "rx"), rng)
        self.t_start = clock()
        self.t_boot = self.t_start
        self.core = None
        self.tx_overflow = 0          # bytes dropped because the host did not read them
        self._unwritten = bytearray()  # accepted for sending, not yet taken by the stream

    def now_us(self, now):
        self._stamp = max(self._stamp, now)
        return int((now - self.t_boot) * 1e6) & U32

    def _actuated(self, force, brake_1, brake_2):
        core = self.core
        if core is not None:
            self.report("actuate", t=self.clock() - self.t_start, F=force, brake_1=brake_1, brake_2=brake_2,
                        seq=core.last_seq, latched=core.latched)

    def stop(self):
        self._stop.set()

    def _watch(self, before):
        core = self.core
        now = self.clock() - self.t_start
        if core.armed and not before[0]:
            self.report("armed", t=now, watchdog_ms=core.watchdog_us / 1000)
        if core.latched and not before[1]:
            reason = "watchdog" if core.watchdog_tripped else "commanded"
            self.report("safe", t=now, reason=reason, watchdog_ms=core.watchdog_us / 1000)

    def _state(self):
        return (self.core.armed, self.core.latched)

    def run(self):
        """Serve until :meth:`stop` (or the stream closes); returns the device counters."""
        f = self.faults
        now = self.clock()
        self.core = DeviceCore(self.hw, 0)
        self.tx.push(self.core.boot(self.now_us(now)), now)
        self.report("boot", t=0.0)
        silent = reset_done = False
        try:
            while not self._stop.is_set():
                now = self.clock()
                elapsed = now - self.t_start
                if f.reset_at is not None and not reset_done and elapsed >= f.reset_at:
                    reset_done = True
                    self.t_boot = now
                    self.tx.push(self.core.boot(0), now)
                    self.report("reset", t=elapsed)
                if f.stop_after is not None and not silent and elapsed >= f.stop_after:
                    silent = True
                    self.report("silent", t=elapsed)
                waits = [IDLE_WAIT]
                ev = self.core.next_event_us(self.now_us(now))
                if ev is not None:
                    waits.append(ev / 1e6)
                for lane in (self.tx, self.rx):
                    r = lane.next_release()
                    if r is not None:
                        waits.append(r - now)
                timeout = max(0.0, min(waits))
                select.select([self.fd], [self.fd] if self._unwritten else [], [], timeout)
                # drain everything that came in, then look at the clock: a late wake-up must not
                # trip the watchdog while a command waits unread (the firmware loop does the same)
                data = self._read_all()
                if data is None:
                    break
                now = self.clock()
                if data and not silent:
                    self.rx.push(data, now)
                state = self._state()
                incoming = self.rx.due(now)
                if incoming:
                    self._send(self.core.receive(incoming, self.now_us(now)), now, silent)
                self._send(self.core.poll(self.now_us(self.clock())), now, silent)
                self._watch(state)
                out = self.tx.due(self.clock())
                if out or self._unwritten:
                    self._write(out)
        finally:
            self.report("exit", t=self.clock() - self.t_start, counters=dict(self.core.counters),
                        faults={"tx": self.tx.counts, "rx": self.rx.counts}, tx_overflow=self.tx_overflow)
        return dict(self.core.counters)

    def _read_all(self):
        """Everything readable now (b"" if nothing), None when the stream is closed."""
        chunks = []
        while True:
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                break
            except ConnectionError:           # the in-process port was closed
                return None
            except OSError as exc:
                if exc.errno == errno.EIO:        # pty whose other side is not open
                    time.sleep(0.001)
                    break
                raise
            if not data:
                return None if not chunks else b"".join(chunks)
            chunks.append(data)
        return b"".join(chunks)

    def _send(self, data, now, silent):
        if data and not silent:
            self.tx.push(data, now)

    def _write(self, data):
        """Queue ``data`` behind what the stream has not taken yet, and write as much as it takes.

        A non-blocking write may take only part of what it is given; the rest stays queued,
        in order.  What does not fit in :data:`TX_BUFFER` is dropped whole and counted.
        """
        buf = self._unwritten
        if data:
            if len(buf) + len(data) > TX_BUFFER:
                self.tx_overflow += len(data)
            else:
                buf += data
        while buf:
            try:
                n = os.write(self.fd, buf)
            except BlockingIOError:
                return
            except ConnectionError:
                self._stop.set()
                buf.clear()
                return
            except OSError as exc:
                if exc.errno != errno.EIO:
                    raise
                buf.clear()                   # pty whose other side is not open: nobody to send to
                return
            if n <= 0:
                return
            del buf[:n]


def open_pty():
    """A raw pseudo-terminal: (master fd, slave fd, slave path)."""
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


def serve_pty(params=None, faults=None, report=None, out=sys.stdout, pose=(0.0, 0.0, 0.0), natnet=None,
              noise=None):
    """Run a virtual robot on a new pty, printing its path as the first line of ``out``.

    ``natnet``: keyword arguments of :class:`~mamr_cosim.hil.natnet_server.NatNetServer`;
    the robot then also streams its model's pose as Motive would, and its telemetry
    carries no pose.  ``noise``: a :class:`PoseNoise` on the pose the telemetry reports.
    """
    import signal

    master, slave, path = open_pty()
    robot = VirtualRobot(master, params, faults, report, pose=pose, report_pose=natnet is None, noise=noise)
    server = None
    if natnet is not None:
        from .natnet_server import NatNetServer

        server = NatNetServer(source=robot.hw.pose_now, **natnet).start()
    print(path, file=out, flush=True)

    def _term(signum, frame):
        robot.stop()

    old = {s: signal.signal(s, _term) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return robot.run()
    finally:
        if server is not None:
            server.stop()
        for s, h in old.items():
            signal.signal(s, h)
        os.close(master)
        os.close(slave)
