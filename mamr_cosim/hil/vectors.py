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


def _device_lines(start, caps):
    M, E = P.message, P.encode
    hw = VectorHardware(caps)
    dev = DeviceCore(hw, start)
    lines = [f"dev boot {start} {caps} {_hex(dev.boot(start))}"]

    def state():
        f, b1, b2 = dev.outputs
        return f"{f32hex(f)} {int(b1)} {int(b2)} {dev.status}"

    def rx(dt, data):
        t = (start + dt) & U32
        lines.append(f"dev rx {t} {_hex(data)} {_hex(dev.receive(data, t))} {state()}")

    def poll(dt):
        t = (start + dt) & U32
        lines.append(f"dev poll {t} {_hex(dev.poll(t))} {state()}")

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
    poll(49999)
    poll(50000)
    poll(50001)                                                              # watchdog: > 3 periods
    rx(51000, cmd(8, 3.0, 1))                                                # latched: rejected
    rx(52000, E(M(P.GET_COUNTERS, 9, 0)))
    poll(55900)
    poll(56000)                                                              # the grid kept its phase
    poll(59000)
    rx(60000, E(M(P.HELLO, 10, 0, version=1, period_us=10000, watchdog_us=25000, lead_us=1000)))
    rx(61000, cmd(11, -6.0, 3))
    rx(62000, E(M(P.SAFE, 12, 0)))
    rx(63000, cmd(13, 6.0, 0))
    poll(71000)
    rx(72000, E(M(P.GET_COUNTERS, 14, 0)))
    return lines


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
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(generate())
