"""Shared test vectors of the protocol and the device logic (``firmware/test/vectors.txt``).

``python -m mamr_cosim.hil.vectors > firmware/test/vectors.txt`` writes them from this
Python implementation; ``firmware/test/test_vectors.c`` checks the C core against the
same file.  Line formats (hex without spaces, ``-`` for nothing, floats as the 8 hex
digits of their float32 bits):

``crc DATA CRC`` / ``cobs RAW ENCODED`` /
``frame WIRE TYPE SEQ TIMESTAMP FIELD...`` /
``stream BYTES RX_OK CRC FRAMING INVALID OVERRUNS TYPE:SEQ,...`` /
``dev boot T_US CAPS TX`` / ``dev rx T_US BYTES TX F B1 B2 STATUS`` / ``dev poll T_US TX F B1 B2 STATUS``
"""

import random
import struct
import sys

from . import protocol as P
from .device import DeviceCore, Hardware

U32 = 0xFFFFFFFF


def f32hex(v):
    return struct.pack(">f", v).hex()


def _hex(b):
    return b.hex() if b else "-"


def field_tokens(msg):
    names = P.MESSAGES[msg.type][2]
    codes = P.field_codes(msg.type)
    return [f32hex(msg.fields[n]) if c == "f" else str(msg.fields[n])
            for n, c in zip(names, codes, strict=True)]


class VectorHardware(Hardware):
    """The fixed robot the C test harness emulates too."""

    def __init__(self, capabilities):
        self.capabilities = capabilities
        self.pose = [0.5, -0.25, 1.5]
        self.wheels = [0.125, -0.0625]
        self.out = (0.0, True, True)

    def actuate(self, force, brake_1, brake_2):
        self.out = (force, brake_1, brake_2)

    def sense(self):
        return (*self.pose, *self.wheels)

    def set_pose(self, x, y, theta):
        self.pose = [x, y, theta]


def _messages(rng):
    M = P.message
    out = [
        M(P.HELLO, 1, 123456, version=1, period_us=10000, watchdog_us=0, lead_us=2000),
        M(P.HELLO, 65535, U32, version=7, period_us=U32, watchdog_us=30000, lead_us=0),
        M(P.COMMAND, 2, 0, F_d=2.5, brakes=P.BRAKE_2),
        M(P.COMMAND, 0, 1, F_d=-15.0, brakes=3),
        M(P.COMMAND, 256, 65536, F_d=0.0, brakes=0),
        M(P.SET_POSE, 3, 99, x=0.0, y=1.0, theta=P.f32(0.5235987755982988)),
        M(P.SAFE, 4, 5),
        M(P.GET_COUNTERS, 5, 6),
        M(P.BOOT, 0, 0, version=1, capabilities=3),
        M(P.HELLO_ACK, 1, 1000, version=1, result=0, capabilities=3, watchdog_us=30000),
        M(P.TELEMETRY, 7, 2000, x=P.f32(1.25), y=P.f32(-0.001), theta=P.f32(-3.14159), wheel_speed_1=0.0,
          wheel_speed_2=P.f32(0.3), status=0xF1, last_seq=6),
        M(P.COUNTERS, 8, 3000, rx_ok=1, crc_errors=2, framing_errors=3, invalid=4, overruns=5,
          stale_commands=6, rejected_commands=7, watchdog_trips=U32),
    ]
    for _ in range(40):
        t = rng.choice(sorted(P.MESSAGES))
        names = P.MESSAGES[t][2]
        vals = {}
        for n, c in zip(names, P.field_codes(t), strict=True):
            if c == "f":
                vals[n] = P.f32(rng.uniform(-20, 20))
            else:
                vals[n] = rng.randrange(1 << (8 * struct.calcsize(c)))
        out.append(M(t, rng.randrange(65536), rng.randrange(1 << 32), **vals))
    return out


def _stream(rng, msgs):
    wire = b"".join(P.encode(m) for m in msgs)
    return [
        wire,
        b"\x00\x00" + wire[:5] + b"\x00" + wire,                 # a truncated frame, then good ones
        bytes(rng.randrange(256) for _ in range(300)) + b"\x00" + wire,   # garbage, then resync
        b"\x11" * 200 + b"\x00" + P.encode(msgs[2]),             # overrun, then resync
        bytes([0x02, 0x01, 0x00, 0x05, 0x00]),                   # short and broken frames
        P.encode(msgs[3])[:-3] + bytes([P.encode(msgs[3])[-3] ^ 0x40]) + P.encode(msgs[3])[-2:],
    ]


class DeviceSession:
    """A :class:`DeviceCore` on :class:`VectorHardware`, recording ``dev`` vector lines.

    Times are given relative to ``start`` (the boot time; uint32, wrapping).
    """

    def __init__(self, start, caps):
        self.start = start
        self.dev = DeviceCore(VectorHardware(caps), start)
        self.lines = [f"dev boot {start} {caps} {_hex(self.dev.boot(start))}"]

    def _state(self):
        f, b1, b2 = self.dev.outputs
        return f"{f32hex(f)} {int(b1)} {int(b2)} {self.dev.status}"

    def rx(self, dt, data):
        """Feed ``data`` at ``start + dt``; returns the bytes the device sent."""
        t = (self.start + dt) & U32
        out = self.dev.receive(data, t)
        self.lines.append(f"dev rx {t} {_hex(data)} {_hex(out)} {self._state()}")
        return out

    def poll(self, dt):
        """Poll at ``start + dt``; returns the bytes the device sent."""
        t = (self.start + dt) & U32
        out = self.dev.poll(t)
        self.lines.append(f"dev poll {t} {_hex(out)} {self._state()}")
        return out


def _device_lines(start, caps):
    M, E = P.message, P.encode
    session = DeviceSession(start, caps)
    rx, poll, lines = session.rx, session.poll, session.lines

    def cmd(seq, f, brakes):
        return E(M(P.COMMAND, seq, 0, F_d=f, brakes=brakes))

    rx(1000, E(M(P.COMMAND, 1, 0, F_d=3.0, brakes=1)))                       # unarmed: rejected
    rx(1500, E(M(P.HELLO, 1, 0, version=9, period_us=10000, watchdog_us=0, lead_us=2000)))
    rx(1800, E(M(P.HELLO, 1, 0, version=1, period_us=1000, watchdog_us=0, lead_us=2000)))
    rx(2000, E(M(P.HELLO, 2, 0, version=1, period_us=10000, watchdog_us=0, lead_us=2000)))
    poll(5000)
    poll(10000)
    rx(11000, E(M(P.SET_POSE, 3, 0, x=0.0, y=1.0, theta=P.f32(0.5))))
    rx(12000, cmd(5, 2.5, 2))
    rx(13000, cmd(5, 2.5, 2))                                                # repeated frame: harmless
    rx(14000, cmd(4, -9.0, 3))                                               # older: stale
    bad = bytearray(cmd(6, 7.0, 1))
    bad[3] ^= 0x10
    rx(15000, bytes(bad))                                                    # corrupted: never acted on
    rx(16000, cmd(6, 1.0, 4))                                                # bad brake bits
    rx(17000, cmd(6, float("nan"), 1))
    rx(18000, cmd(6, 2000.0, 1))
    rx(20000, b"\x05\x99\x00" + cmd(6, -4.0, 1) + cmd(7, 5.0, 0))           # garbage then two commands
    poll(27999)
    poll(28000)
    d = P.default_watchdog_us(10000) - 30000          # the times below were written for a 30 ms watchdog
    poll(d + 49999)
    poll(d + 50000)
    poll(d + 50001)                                                          # watchdog: > default after cmd 7
    rx(d + 51000, cmd(8, 3.0, 1))                                            # latched: rejected
    rx(d + 52000, E(M(P.GET_COUNTERS, 9, 0)))
    poll(d + 55900)
    poll(d + 56000)                                                          # the grid kept its phase
    poll(d + 59000)
    rx(d + 60000, E(M(P.HELLO, 10, 0, version=1, period_us=10000, watchdog_us=25000, lead_us=1000)))
    rx(d + 61000, cmd(11, -6.0, 3))
    rx(d + 62000, E(M(P.SAFE, 12, 0)))
    rx(d + 63000, cmd(13, 6.0, 0))
    poll(d + 71000)
    rx(d + 72000, E(M(P.GET_COUNTERS, 14, 0)))
    return lines


def _hello_limit_lines(start):
    """HELLO period and watchdog at and beyond their maxima (docs/protocol.md, Session)."""
    M, E = P.message, P.encode
    session = DeviceSession(start, P.CAP_POSE)
    rx, poll = session.rx, session.poll

    def hello(seq, period, watchdog, lead):
        return E(M(P.HELLO, seq, 0, version=1, period_us=period, watchdog_us=watchdog, lead_us=lead))

    def cmd(seq, f, brakes):
        return E(M(P.COMMAND, seq, 0, F_d=f, brakes=brakes))

    mp, mw = P.MAX_PERIOD_US, P.MAX_WATCHDOG_US
    rx(1000, hello(1, 2_000_000_000, 0, 2000))            # 3 periods would wrap a uint32: refused
    rx(2000, hello(2, mp + 1, 0, 2000))
    rx(3000, hello(3, U32, 30000, 0))
    rx(4000, hello(4, 10000, mw + 1, 2000))                # watchdog too long: refused
    rx(5000, hello(5, 10000, U32, 2000))
    rx(6000, cmd(6, 1.0, 0))                               # still unarmed: rejected
    rx(7000, hello(7, mp, 0, mp - 1))                      # longest period: default watchdog 3 s
    rx(8000, cmd(8, 2.0, 1))
    poll(8000 + 3 * mp)
    poll(8000 + 3 * mp + 1)                                # tripped after exactly 3 periods
    rx(3_100_000, hello(9, 10000, mw, 2000))               # longest watchdog
    rx(3_101_000, cmd(10, -3.0, 2))
    rx(3_102_000, hello(11, 2_000_000_000, 0, 2000))       # refused while armed: nothing changes
    rx(3_103_000, cmd(12, 4.0, 0))
    poll(3_103_000 + mw)
    poll(3_103_000 + mw + 1)
    rx(13_200_000, E(M(P.GET_COUNTERS, 13, 0)))
    return session.lines


def generate():
    rng = random.Random(3)
    lines = ["# MAMR protocol shared test vectors (generated by mamr_cosim.hil.vectors; do not edit)"]
    for data in (b"", b"123456789", b"\x00", b"\xff" * 10, bytes(range(64))):
        lines.append(f"crc {_hex(data)} {P.crc16(data):04x}")
    cases = [b"\x00", b"\x00\x00", b"\x11\x22\x00\x33", b"\x11\x00", bytes(range(1, 255)),
             bytes(range(1, 256)), bytes([1] * 300), bytes(range(0, 256))]
    cases += [bytes(rng.randrange(4) for _ in range(rng.randrange(1, 60))) for _ in range(10)]
    for raw in cases:
        lines.append(f"cobs {raw.hex()} {P.cobs_encode(raw).hex()}")
    msgs = _messages(rng)
    for m in msgs:
        lines.append(f"frame {P.encode(m).hex()} {m.type} {m.seq} {m.timestamp} " + " ".join(field_tokens(m)))
    for data in _stream(rng, msgs):
        dec = P.FrameDecoder()
        got = dec.feed(data)
        c = dec.counters
        seen = ",".join(f"{m.type}:{m.seq}" for m in got) or "-"
        lines.append(f"stream {_hex(data)} {c['rx_ok']} {c['crc_errors']} {c['framing_errors']} "
                     f"{c['invalid']} {c['overruns']} {seen}")
    lines += _device_lines(0, P.CAP_WHEEL_SPEEDS | P.CAP_POSE)
    lines += _device_lines(U32 - 30000, 0)                                   # the clock wraps mid-run
    lines += _hello_limit_lines(0)
    lines += _hello_limit_lines(U32 - 5_000_000)                             # and across the wrap
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(generate())
