"""A simulated robot for tests: the firmware's logic on a simulated clock, behind an in-memory port.

:class:`SimulatedDevice` runs :class:`~mamr_cosim.hil.device.DeviceCore` (the twin of
``firmware/mamr_hil/mamr_device.c``) with the plant model as its hardware, as the
virtual robot does, but as an agent of a :class:`~mamr_cosim.hil.clock.SimulatedClock`
instead of a select loop on the wall clock.  Its :meth:`SimulatedDevice.open_port` is
the ``open_port`` of :class:`~mamr_cosim.hil.adapter.SerialPlantUnit` and
:class:`~mamr_cosim.hil.link.Link`: every write reaches the device ``latency`` seconds
later, and what the device sends reaches the port as late.  Faults are in the test's
hands: wire filters (drop or change bytes), a device that falls silent, a reboot.
Everything happens at exact simulated instants, in one thread.
"""

from ..model import Plant, PlantParams
from .clock import RESOLUTION
from .device import U32, DeviceCore
from .virtual import ModelHardware

#: one-way delay of the simulated wire [s] (a 12-byte frame at 250 kBd takes 0.5 ms)
LATENCY = 0.0002


class SimPort:
    """The host's end of the simulated wire, with the pyserial calls the link uses."""

    def __init__(self, device):
        self.device = device
        self.rx = bytearray()
        self.is_open = True

    @property
    def in_waiting(self):
        """Bytes that have arrived and are not read yet."""
        return len(self.rx)

    def read(self, size=1):
        """Up to ``size`` bytes that have arrived (never waits)."""
        out = bytes(self.rx[:size])
        del self.rx[:size]
        return out

    def write(self, data):
        """Put ``data`` on the wire to the device."""
        if not self.is_open:
            raise OSError("simulated port is closed")
        self.device.wire_in(bytes(data))
        return len(data)

    def close(self):
        self.is_open = False


class SimulatedDevice:
    """The robot (device logic and plant model) as an agent of a simulated clock.

    Parameters
    ----------
    clock : SimulatedClock
        The clock it runs on (it adds itself as an agent).
    params : PlantParams, optional
        Physics of the simulated robot.
    pose : tuple
        Start pose (x, y, theta).
    latency : float
        One-way delay of every write, both directions [s].
    to_device, to_host : callable, optional
        ``f(data, t) -> bytes``: what of the bytes written at ``t`` arrives (b"" drops
        them).  The host writes one frame per write, the device what it has at an instant.
    boot_us : int
        The device clock (uint32 us) at boot, e.g. just below 2**32 to run across the wrap.

    Attributes
    ----------
    actuations : list
        (t, force, brake_1, brake_2) each time the device drove its actuators.
    wire : list
        (t, "rx" or "tx", bytes) of every write that reached the device (rx) or that it sent (tx).
    silent_from, reset_at : float or None
        From ``silent_from`` on the device neither hears nor answers (its watchdog still
        runs); at ``reset_at`` it reboots.
    """

    def __init__(self, clock, params=None, pose=(0.0, 0.0, 0.0), latency=LATENCY, to_device=None,
                 to_host=None, boot_us=0):
        self.clock = clock
        self.latency = float(latency)
        self.to_device = to_device
        self.to_host = to_host
        self.plant = Plant(params or PlantParams(), *pose)
        self.actuations = []
        self.wire = []
        self.silent_from = None
        self.reset_at = None
        self.port = None
        self.ports_opened = 0
        self._in = []                 # (arrival time, bytes) host -> device, in order
        self._out = []                # (arrival time, bytes) device -> host, in order
        self._t_boot, self._boot_us = clock.now(), int(boot_us)
        self.core = None
        self.hw = ModelHardware(self.plant, clock.now, self._actuated)
        now = clock.now()
        core = DeviceCore(self.hw, self.now_us(now))
        self.core = core
        self._send(core.boot(self.now_us(now)), now)
        clock.add(self)

    # -- the device clock ------------------------------------------------------------
    def _ticks(self, t):
        return round((t - self._t_boot) * 1e6)

    def now_us(self, t):
        """The device clock (uint32 us) at simulated time ``t``."""
        return (self._boot_us + self._ticks(t)) & U32

    def time_of(self, us):
        """Simulated time at which the device clock reads ``us`` (the next such time after boot)."""
        return self._t_boot + ((us - self._boot_us) & U32) / 1e6

    def silent(self, t):
        return self.silent_from is not None and t >= self.silent_from

    # -- the wire ----------------------------------------------------------------------
    def open_port(self, url, baudrate):
        """``open_port`` for the link: a new host end of the wire (the last one opened listens)."""
        self.port = SimPort(self)
        self.ports_opened += 1
        return self.port

    def wire_in(self, data):
        now = self.clock.now()
        if self.to_device is not None:
            data = self.to_device(data, now)
        if data:
            self._in.append((now + self.latency, data))

    def _send(self, data, now):
        if not data or self.silent(now):
            return
        self.wire.append((now, "tx", data))
        if self.to_host is not None:
            data = self.to_host(data, now)
        if data:
            self._out.append((now + self.latency, data))

    def _actuated(self, force, brake_1, brake_2):
        if self.core is not None:
            self.actuations.append((self.clock.now(), force, brake_1, brake_2))

    # -- the agent ---------------------------------------------------------------------
    def next_event(self):
        """Simulated time of the next arrival, device event or reboot."""
        now = self.clock.now()
        times = [q[0][0] for q in (self._in, self._out) if q]
        if self.reset_at is not None:
            times.append(self.reset_at)
        ev = self.core.next_event_us(self.now_us(now))
        if ev is not None:
            times.append(self._t_boot + (self._ticks(now) + ev) / 1e6)
        return min(times) if times else None

    def run(self, now):
        """What the firmware's loop does at ``now``: reboot, take the bytes in, poll, send."""
        core = self.core
        due = now + RESOLUTION            # as the clock: events within RESOLUTION are this instant
        if self.reset_at is not None and due >= self.reset_at:
            self.reset_at = None
            self._t_boot, self._boot_us = now, 0
            self._send(core.boot(0), now)
        while self._in and self._in[0][0] <= due:
            data = self._in.pop(0)[1]
            if not self.silent(now):
                self.wire.append((now, "rx", data))
                self._send(core.receive(data, self.now_us(now)), now)
        self._send(core.poll(self.now_us(now)), now)
        while self._out and self._out[0][0] <= due:
            data = self._out.pop(0)[1]
            port = self.port
            if port is not None and port.is_open:
                port.rx += data
