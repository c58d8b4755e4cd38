"""The device side of the link: handshake, commands, telemetry schedule and fail-safe.

:class:`DeviceCore` is the logic of ``firmware/mamr_hil/mamr_device.c`` line for line
(the shared test vectors run both); it knows no clock and no hardware.  Time comes in
as microseconds (uint32, wrapping), the actuators and the pose go through a small
:class:`Hardware` object.
"""

import math

from . import protocol as P

U32 = 0xFFFFFFFF
#: most a late command moves the telemetry sampling grid later [us] (tracks clock drift, not stalls)
SAMPLE_SLEW_US = 10
#: force magnitude a command may carry and still be acted on [N]
COMMAND_F_LIMIT = 1e3

DEVICE_COUNTERS = ("rx_ok", "crc_errors", "framing_errors", "invalid", "overruns", "stale_commands",
                   "rejected_commands", "watchdog_trips")


def _after(a, b):
    """True when uint32 time ``a`` is at or after ``b``."""
    return ((a - b) & U32) < 0x80000000


def _i32(v):
    v &= U32
    return v - 0x100000000 if v >= 0x80000000 else v


def _i16(v):
    v &= 0xFFFF
    return v - 0x10000 if v >= 0x8000 else v


class Hardware:
    """What the device core drives and reads; the firmware has the same hooks."""

    capabilities = 0

    def actuate(self, force, brake_1, brake_2):
        """Set the drive force [N] and the brakes (True = on)."""

    def sense(self):
        """(x, y, theta, wheel_speed_1, wheel_speed_2) as the robot knows them."""
        return (0.0, 0.0, 0.0, 0.0, 0.0)

    def set_pose(self, x, y, theta):
        """Set the robot's pose origin (odometry, or the emulator's model)."""


class DeviceCore:
    """Protocol state machine of the robot.

    States: after boot the device is *unarmed* and in the safe state (motor off,
    both brakes on).  A HELLO with the right version arms it; commands are applied
    from then on.  If no valid command arrives within the watchdog timeout after the
    first one, or a SAFE message arrives, the safe state is latched (``ST_SAFE``):
    commands are rejected until the next HELLO (the re-arm handshake).
    """

    def __init__(self, hardware, now_us=0):
        self.hw = hardware
        self.boot(now_us)

    def boot(self, now_us):
        """Power-on state; returns the BOOT announcement frame."""
        self.decoder = P.FrameDecoder()
        self.counters = dict.fromkeys(DEVICE_COUNTERS, 0)
        self.armed = False
        self.latched = True
        self.watchdog_tripped = False
        self.commanded = False
        self.period_us = 0
        self.watchdog_us = 0
        self.lead_us = 0
        self.last_cmd_us = 0
        self.last_seq = 0
        self.next_tlm_us = 0
        self.tx_seq = 0
        self.force = 0.0
        self.brakes = P.BRAKE_1 | P.BRAKE_2
        self._out = []
        self._drive()
        self._send(P.BOOT, now_us, version=P.PROTOCOL_VERSION, capabilities=self.hw.capabilities)
        return self._take()

    # -- outputs -------------------------------------------------------------------
    def _drive(self):
        if self.latched or not self.commanded:
            self.hw.actuate(0.0, True, True)
        else:
            self.hw.actuate(self.force, bool(self.brakes & P.BRAKE_1), bool(self.brakes & P.BRAKE_2))

    @property
    def outputs(self):
        """(force, brake_1, brake_2) the device drives now."""
        if self.latched or not self.commanded:
            return 0.0, True, True
        return self.force, bool(self.brakes & P.BRAKE_1), bool(self.brakes & P.BRAKE_2)

    @property
    def status(self):
        f, b1, b2 = self.outputs
        s = (P.ST_ARMED if self.armed else 0) | (P.ST_SAFE if self.latched else 0)
        s |= P.ST_WATCHDOG if self.watchdog_tripped else 0
        s |= (P.ST_BRAKE_1 if b1 else 0) | (P.ST_BRAKE_2 if b2 else 0)
        s |= P.ST_COMMANDED if self.commanded else 0
        if self.hw.capabilities & P.CAP_WHEEL_SPEEDS:
            s |= P.ST_WHEEL_SPEEDS
        if self.hw.capabilities & P.CAP_POSE:
            s |= P.ST_POSE_VALID
        return s

    def _send(self, type_, now_us, **values):
        self._out.append(P.encode(P.message(type_, self.tx_seq, now_us, **values)))
        self.tx_seq = (self.tx_seq + 1) & 0xFFFF

    def _take(self):
        out, self._out = b"".join(self._out), []
        return out

    def _telemetry(self, now_us):
        x, y, th, w1, w2 = self.hw.sense()
        self._send(P.TELEMETRY, now_us, x=x, y=y, theta=th, wheel_speed_1=w1, wheel_speed_2=w2,
                   status=self.status, last_seq=self.last_seq)

    def _sample(self, now_us):
        """The periodic telemetry, on a fixed grid of the device clock."""
        self._telemetry(now_us)
        nxt = (self.next_tlm_us + self.period_us) & U32
        if _after(now_us, nxt):                 # fell a period or more behind: skip, keeping the phase
            nxt = (nxt + (((now_us - nxt) & U32) // self.period_us + 1) * self.period_us) & U32
        self.next_tlm_us = nxt

    def _align(self, now_us, first):
        """Put the sampling grid ``lead`` before the host's next communication point.

        The earliest command arrival sets the phase (a late command is a late host, not a
        new phase); a late one moves it by at most SAMPLE_SLEW_US, which follows clock drift.
        """
        cand = (now_us + self.period_us - self.lead_us) & U32
        # a sample due now and not yet sent (the command came in the same pass) is this
        # period's: the command places the one after it
        back = self.period_us if _i32(self.next_tlm_us - now_us) <= 0 else 0
        d = _i32(cand - self.next_tlm_us - back)
        if first:
            self.next_tlm_us = cand
        elif d < 0:
            self.next_tlm_us = (cand - back) & U32
        else:
            self.next_tlm_us = (self.next_tlm_us + min(d, SAMPLE_SLEW_US)) & U32

    def _latch(self, watchdog):
        self.latched = True
        if watchdog:
            self.watchdog_tripped = True
            self.counters["watchdog_trips"] += 1
        self._drive()

    # -- inputs --------------------------------------------------------------------
    def receive(self, data, now_us):
        """Bytes from the host at ``now_us``; returns the bytes to send back."""
        dec, counters = self.decoder, self.counters
        for i in range(len(data)):
            msgs = dec.feed(data[i:i + 1])
            for k in P.COUNTER_NAMES:
                counters[k] = dec.counters[k]
            for msg in msgs:
                self._handle(msg, now_us)
        return self._take()

    def _handle(self, msg, now_us):
        t = msg.type
        if t == P.HELLO:
            f = msg.fields
            if f["version"] != P.PROTOCOL_VERSION:
                result = P.ACK_BAD_VERSION
            elif not 0 < f["period_us"] <= P.MAX_PERIOD_US or f["lead_us"] >= f["period_us"]:
                result = P.ACK_BAD_PERIOD
            elif f["watchdog_us"] > P.MAX_WATCHDOG_US:
                result = P.ACK_BAD_WATCHDOG
            else:
                result = P.ACK_OK
                self.armed = True
                self.latched = False
                self.watchdog_tripped = False
                self.commanded = False
                self.period_us = f["period_us"]
                self.watchdog_us = f["watchdog_us"] or P.default_watchdog_us(f["period_us"])
                self.lead_us = f["lead_us"]
                self._drive()
            self._send(P.HELLO_ACK, now_us, version=P.PROTOCOL_VERSION, result=result,
                       capabilities=self.hw.capabilities, watchdog_us=self.watchdog_us)
            if result == P.ACK_OK:
                self._telemetry(now_us)
                self.next_tlm_us = (now_us + self.period_us - self.lead_us) & U32
        elif t == P.COMMAND:
            if not self.armed or self.latched or not P.valid_command(msg):
                self.counters["rejected_commands"] += 1
                self._telemetry(now_us)
                return
            if self.commanded and _i16(msg.seq - self.last_seq) < 0:
                self.counters["stale_commands"] += 1
                return
            self.force = msg.fields["F_d"]
            self.brakes = msg.fields["brakes"]
            self.last_seq = msg.seq
            self.last_cmd_us = now_us
            first = not self.commanded
            self.commanded = True
            self._drive()
            self._telemetry(now_us)
            self._align(now_us, first)
        elif t == P.SET_POSE:
            f = msg.fields
            if all(math.isfinite(f[k]) for k in ("x", "y", "theta")):
                self.hw.set_pose(f["x"], f["y"], f["theta"])
            self._telemetry(now_us)
        elif t == P.SAFE:
            self._latch(False)
            self._telemetry(now_us)
        elif t == P.GET_COUNTERS:
            self._send(P.COUNTERS, now_us, **{k: v & U32 for k, v in self.counters.items()})  # C wraps
        # frames of the device's own types are ignored

    def poll(self, now_us):
        """Watchdog and telemetry schedule at ``now_us``; returns the bytes to send."""
        if (self.armed and not self.latched and self.commanded
                and _after(now_us, self.last_cmd_us + self.watchdog_us + 1)):
            self._latch(True)
            self._telemetry(now_us)
        elif self.armed and self.period_us and _after(now_us, self.next_tlm_us):
            self._sample(now_us)
        return self._take()

    def next_event_us(self, now_us):
        """Microseconds from ``now_us`` to the next thing :meth:`poll` will do (None: nothing)."""
        if not self.armed or not self.period_us:
            return None
        waits = [(self.next_tlm_us - now_us) & U32]
        if not self.latched and self.commanded:
            waits.append((self.last_cmd_us + self.watchdog_us + 1 - now_us) & U32)
        w = min(waits)
        return 0 if w >= 0x80000000 else w
