"""MAMR link protocol: COBS-framed, CRC-16 checked binary messages (docs/protocol.md).

A frame on the wire is ``COBS(header + payload + crc) + b"\\x00"``; the header is
``type u8, seq u16, timestamp u32`` (little-endian), the CRC is CRC-16/CCITT-FALSE
over header and payload.  The C core in ``firmware/mamr_hil/mamr_protocol.c`` is the
same code written for the Arduino; both are checked against ``firmware/test/vectors.txt``.

Decoding one frame raises :class:`ProtocolError` (a ``ValueError``); the streaming
:class:`FrameDecoder` never raises: it counts what it drops and resynchronises at the
next zero byte.
"""

import binascii
import math
import struct
from dataclasses import dataclass, field

PROTOCOL_VERSION = 1

HEADER = struct.Struct("<BHI")
CRC = struct.Struct("<H")
#: longest encoded frame (without the delimiter) a decoder accepts [bytes]
MAX_FRAME = 64

# host -> device
HELLO = 0x01
COMMAND = 0x02
SET_POSE = 0x03
SAFE = 0x04
GET_COUNTERS = 0x05
# device -> host
BOOT = 0x80
HELLO_ACK = 0x81
TELEMETRY = 0x82
COUNTERS = 0x85

#: type -> (name, payload struct, field names)
MESSAGES = {
    HELLO: ("HELLO", struct.Struct("<BIII"), ("version", "period_us", "watchdog_us", "lead_us")),
    COMMAND: ("COMMAND", struct.Struct("<fB"), ("F_d", "brakes")),
    SET_POSE: ("SET_POSE", struct.Struct("<fff"), ("x", "y", "theta")),
    SAFE: ("SAFE", struct.Struct("<"), ()),
    GET_COUNTERS: ("GET_COUNTERS", struct.Struct("<"), ()),
    BOOT: ("BOOT", struct.Struct("<BB"), ("version", "capabilities")),
    HELLO_ACK: ("HELLO_ACK", struct.Struct("<BBBI"), ("version", "result", "capabilities", "watchdog_us")),
    TELEMETRY: ("TELEMETRY", struct.Struct("<fffffBH"),
                ("x", "y", "theta", "wheel_speed_1", "wheel_speed_2", "status", "last_seq")),
    COUNTERS: ("COUNTERS", struct.Struct("<8I"),
               ("rx_ok", "crc_errors", "framing_errors", "invalid", "overruns", "stale_commands",
                "rejected_commands", "watchdog_trips")),
}
NAMES = {t: spec[0] for t, spec in MESSAGES.items()}


def field_codes(type_):
    """struct codes of a message type's fields, one per field ("8I" -> "IIIIIIII")."""
    fmt, out, count = MESSAGES[type_][1].format.lstrip("<"), "", ""
    for c in fmt:
        if c.isdigit():
            count += c
        else:
            out += c * int(count or 1)
            count = ""
    return out


# COMMAND.brakes bits
BRAKE_1 = 0x01   # left
BRAKE_2 = 0x02   # right
# TELEMETRY.status bits
ST_ARMED = 0x01           # handshake done, commands accepted
ST_SAFE = 0x02            # latched safe state: motor off, both brakes on until re-armed
ST_WATCHDOG = 0x04        # the safe state was entered because no valid command came in time
ST_BRAKE_1 = 0x08
ST_BRAKE_2 = 0x10
ST_WHEEL_SPEEDS = 0x20    # wheel speed fields are measured
ST_POSE_VALID = 0x40      # pose fields come from the robot (else use an external pose source)
ST_COMMANDED = 0x80       # a command has been applied since arming
# HELLO_ACK.result
ACK_OK = 0
ACK_BAD_VERSION = 1
ACK_BAD_PERIOD = 2       # period 0 or above MAX_PERIOD_US, or lead >= period
ACK_BAD_WATCHDOG = 3     # watchdog above MAX_WATCHDOG_US
#: longest communication period a HELLO may announce [us] (1 s)
MAX_PERIOD_US = 1_000_000
#: longest watchdog timeout a HELLO may ask for [us] (10 s)
MAX_WATCHDOG_US = 10_000_000
#: the device's watchdog when HELLO asks for 0: DEFAULT_WATCHDOG_US, or DEFAULT_WATCHDOG_PERIODS
#: communication periods if that is longer (at most 3 s).  Why 150 ms: docs/protocol.md, Fail-safe.
#: The C core has the same two numbers (firmware/mamr_hil/mamr_protocol.h; a test compares them).
DEFAULT_WATCHDOG_US = 150_000
DEFAULT_WATCHDOG_PERIODS = 3


def default_watchdog_us(period_us):
    """The device's watchdog timeout [us] for a HELLO that leaves it at 0."""
    return max(DEFAULT_WATCHDOG_US, DEFAULT_WATCHDOG_PERIODS * period_us)


def pose_valid(status):
    """Whether a TELEMETRY with ``status`` carries the robot's own pose (``ST_POSE_VALID``).

    Parameters
    ----------
    status : int
        TELEMETRY.status.

    Returns
    -------
    bool
    """
    return bool(status & ST_POSE_VALID)


def applied_outputs(status, last_force):
    """The motor force and brakes the device applies while its TELEMETRY reports ``status``.

    In the latched safe state, or before the first command since arming, the motor is off
    and both brakes are on; otherwise the device holds its last command's force and the
    brakes the status bits name.

    Parameters
    ----------
    status : int
        TELEMETRY.status.
    last_force : float
        F_d of the last command the device acted on (TELEMETRY.last_seq) [N].

    Returns
    -------
    tuple
        ``(F_d, brake_1, brake_2)``: float, bool, bool.
    """
    if status & ST_SAFE or not status & ST_COMMANDED:
        return 0.0, True, True
    return float(last_force), bool(status & ST_BRAKE_1), bool(status & ST_BRAKE_2)

# capabilities bits (BOOT, HELLO_ACK)
CAP_WHEEL_SPEEDS = 0x01
CAP_POSE = 0x02


class ProtocolError(ValueError):
    """A byte string is not a valid frame."""


class FramingError(ProtocolError):
    """The COBS framing is broken."""


class CrcError(ProtocolError):
    """The CRC does not match."""


class MessageError(ProtocolError):
    """Too short, unknown message type or wrong payload length."""


def crc16(data, crc=0xFFFF):
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); ``crc16(b"123456789") == 0x29B1``.

    ``binascii.crc_hqx`` is this CRC (MSB first, no final xor), in C; the firmware's
    bitwise loop is checked against it by the shared test vectors.
    """
    return binascii.crc_hqx(data, crc)


def cobs_encode(data):
    """Consistent overhead byte stuffing: the result has no zero byte."""
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data):
    """Inverse of :func:`cobs_encode`; raises :class:`FramingError`."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise FramingError("zero byte inside a COBS frame")
        end = i + code
        if end > n:
            raise FramingError("COBS block runs past the end of the frame")
        block = data[i + 1:end]
        if 0 in block:
            raise FramingError("zero byte inside a COBS frame")
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)


@dataclass(frozen=True)
class Message:
    """One decoded message: type, sequence number, sender timestamp [us] and fields."""

    type: int
    seq: int
    timestamp: int
    fields: dict = field(default_factory=dict)

    @property
    def name(self):
        return NAMES.get(self.type, f"0x{self.type:02x}")

    def __getitem__(self, key):
        return self.fields[key]


def message(type_, seq=0, timestamp=0, **values):
    """Build a :class:`Message`, checking the field names."""
    if type_ not in MESSAGES:
        raise MessageError(f"unknown message type 0x{type_:02x}")
    names = MESSAGES[type_][2]
    if set(values) != set(names):
        raise MessageError(f"{NAMES[type_]} takes fields {', '.join(names) or 'none'}")
    return Message(type_, seq & 0xFFFF, timestamp & 0xFFFFFFFF, {n: values[n] for n in names})


def pack(msg):
    """Header, payload and CRC of a message (before COBS)."""
    _, payload, names = MESSAGES[msg.type]
    body = HEADER.pack(msg.type, msg.seq & 0xFFFF, msg.timestamp & 0xFFFFFFFF)
    body += payload.pack(*(msg.fields[n] for n in names))
    return body + CRC.pack(crc16(body))


def encode(msg):
    """Wire bytes of a message: COBS frame plus the zero delimiter."""
    return cobs_encode(pack(msg)) + b"\x00"


def unpack(body):
    """Inverse of :func:`pack`; raises :class:`CrcError` or :class:`MessageError`."""
    if len(body) < HEADER.size + CRC.size:
        raise MessageError(f"frame of {len(body)} bytes is shorter than header and CRC")
    (crc,) = CRC.unpack_from(body, len(body) - CRC.size)
    if crc16(body[:-CRC.size]) != crc:
        raise CrcError("CRC mismatch")
    type_, seq, ts = HEADER.unpack_from(body)
    spec = MESSAGES.get(type_)
    if spec is None:
        raise MessageError(f"unknown message type 0x{type_:02x}")
    _, payload, names = spec
    if len(body) - HEADER.size - CRC.size != payload.size:
        raise MessageError(f"{spec[0]} payload of {len(body) - HEADER.size - CRC.size} bytes "
                           f"(expected {payload.size})")
    values = payload.unpack_from(body, HEADER.size)
    return Message(type_, seq, ts, dict(zip(names, values, strict=False)))


def decode_frame(frame):
    """Decode one frame (with or without its trailing zero); raises :class:`ProtocolError`."""
    frame = bytes(frame)
    if frame.endswith(b"\x00"):
        frame = frame[:-1]
    if not frame:
        raise FramingError("empty frame")
    if len(frame) > MAX_FRAME:
        raise FramingError(f"frame of {len(frame)} bytes is longer than {MAX_FRAME}")
    return unpack(cobs_decode(frame))


COUNTER_NAMES = ("rx_ok", "crc_errors", "framing_errors", "invalid", "overruns")


class FrameDecoder:
    """Streaming decoder: ``feed(bytes)`` returns the messages completed by them.

    Never raises on bad input: a broken frame is counted (``crc_errors``,
    ``framing_errors``, ``invalid`` for short/unknown/wrong-length, ``overruns``
    for frames longer than :data:`MAX_FRAME`) and dropped; decoding restarts
    after the next zero byte.
    """

    def __init__(self):
        self._buf = bytearray()
        self._overrun = False
        self.counters = dict.fromkeys(COUNTER_NAMES, 0)

    def feed(self, data):
        out = []
        buf = self._buf
        for byte in bytes(data):
            if byte != 0:
                if self._overrun:
                    continue
                if len(buf) >= MAX_FRAME:
                    self._overrun = True
                    buf.clear()
                    continue
                buf.append(byte)
                continue
            if self._overrun:
                self._overrun = False
                self.counters["overruns"] += 1
                continue
            if not buf:
                continue
            frame = bytes(buf)
            buf.clear()
            try:
                out.append(unpack(cobs_decode(frame)))
            except CrcError:
                self.counters["crc_errors"] += 1
            except FramingError:
                self.counters["framing_errors"] += 1
            except MessageError:
                self.counters["invalid"] += 1
            else:
                self.counters["rx_ok"] += 1
        return out


def valid_command(msg):
    """A COMMAND the device may act on: finite force and only the two brake bits."""
    f = msg.fields["F_d"]
    return math.isfinite(f) and abs(f) <= 1e3 and not msg.fields["brakes"] & ~(BRAKE_1 | BRAKE_2)


def f32(value):
    """``value`` rounded to float32 (what crosses the wire)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]
