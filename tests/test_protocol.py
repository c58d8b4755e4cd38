"""Wire protocol: round trips, fuzzing of the decoder, device logic, C core against the Python side."""

import math
import shutil
import struct
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mamr_cosim.hil import protocol as P
from mamr_cosim.hil import vectors
from mamr_cosim.hil.device import DeviceCore, Hardware

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
VECTORS = FIRMWARE / "test" / "vectors.txt"

f32s = st.floats(width=32, allow_nan=False)
u8, u16, u32 = (st.integers(0, (1 << b) - 1) for b in (8, 16, 32))
_CODE = {"B": u8, "H": u16, "I": u32, "f": f32s}


ALL_TYPES = tuple(sorted(P.MESSAGES))


@st.composite
def messages(draw, types=ALL_TYPES):
    t = draw(st.sampled_from(types))
    names = P.MESSAGES[t][2]
    values = {n: draw(_CODE[c]) for n, c in zip(names, P.field_codes(t), strict=True)}
    return P.message(t, draw(u16), draw(u32), **values)


def test_crc_check_value_and_cobs_edge_cases():
    assert P.crc16(b"123456789") == 0x29B1          # CRC-16/CCITT-FALSE check value
    assert P.crc16(b"") == 0xFFFF
    assert P.cobs_encode(b"") == b"\x01"
    assert P.cobs_encode(b"\x00") == b"\x01\x01"
    assert P.cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    assert P.cobs_encode(bytes(range(1, 256)))[:1] == b"\xff"
    assert len(P.cobs_encode(bytes([1] * 254))) == 256


@pytest.mark.parametrize("type_", sorted(P.MESSAGES))
def test_every_message_type_round_trips(type_):
    @given(messages(types=(type_,)))
    @settings(max_examples=60, deadline=None)
    def check(msg):
        wire = P.encode(msg)
        assert wire.endswith(b"\x00") and b"\x00" not in wire[:-1]
        assert len(wire) - 1 <= P.MAX_FRAME
        back = P.decode_frame(wire)
        assert (back.type, back.seq, back.timestamp) == (msg.type, msg.seq, msg.timestamp)
        assert back.fields == msg.fields
        assert P.FrameDecoder().feed(wire) == [back]
    check()


@given(st.binary(max_size=600))
@settings(max_examples=300, deadline=None)
def test_cobs_round_trip(data):
    enc = P.cobs_encode(data)
    assert 0 not in enc
    assert P.cobs_decode(enc) == data


@given(st.binary(max_size=200))
@settings(max_examples=500, deadline=None)
def test_decode_frame_raises_only_protocol_errors(data):
    try:
        msg = P.decode_frame(data)
    except P.ProtocolError:
        return
    assert msg.type in P.MESSAGES
    assert P.encode(msg)[:-1] == data.rstrip(b"\x00")[: len(P.encode(msg)) - 1]


@given(st.lists(st.binary(max_size=80), max_size=20), st.lists(messages(), min_size=1, max_size=8))
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_decoder_resynchronises_after_garbage(garbage, msgs):
    dec = P.FrameDecoder()
    for chunk in garbage:
        dec.feed(chunk)                            # never raises
    wire = b"\x00" + b"".join(P.encode(m) for m in msgs)
    got = []
    for i in range(0, len(wire), 7):               # arbitrary chunking
        got += dec.feed(wire[i:i + 7])
    assert [(m.type, m.seq, m.fields) for m in got][-len(msgs):] == [(m.type, m.seq, m.fields) for m in msgs]
    # at most one frame can come out of the garbage that was not sent (only if garbage ends in a frame)
    assert len(got) <= len(msgs) + 1


@given(st.lists(messages(), min_size=1, max_size=10), st.data())
@settings(max_examples=300, deadline=None, derandomize=True)
def test_corrupted_frames_are_counted_and_never_delivered(msgs, data):
    wire = bytearray(b"".join(P.encode(m) for m in msgs))
    # corrupt one byte in some frames (a corrupted frame must be dropped, never delivered)
    starts = [0]
    for m in msgs:
        starts.append(starts[-1] + len(P.encode(m)))
    hit = set()
    for k in range(len(msgs)):
        if data.draw(st.booleans()):
            i = data.draw(st.integers(starts[k], starts[k + 1] - 2))
            wire[i] ^= data.draw(st.integers(1, 255))
            hit.add(k)
    dec = P.FrameDecoder()
    got = dec.feed(bytes(wire))
    sent = {(m.type, m.seq, m.timestamp, tuple(m.fields.items())) for m in msgs}
    for m in got:
        assert (m.type, m.seq, m.timestamp, tuple(m.fields.items())) in sent
    intact = [m for k, m in enumerate(msgs) if k not in hit]
    assert len(got) >= len(intact) - 1            # a zero byte made by corruption can swallow a neighbour
    bad = sum(dec.counters[k] for k in ("crc_errors", "framing_errors", "invalid", "overruns"))
    assert bad >= 1 if hit else bad == 0


def test_decode_errors_are_classified():
    msg = P.message(P.COMMAND, 7, 9, F_d=2.0, brakes=1)
    body = bytearray(P.pack(msg))
    body[8] ^= 0x01
    with pytest.raises(P.CrcError):
        P.decode_frame(P.cobs_encode(bytes(body)))
    with pytest.raises(P.FramingError):
        P.decode_frame(b"\x05\x01")
    with pytest.raises(P.MessageError):
        P.decode_frame(P.cobs_encode(b"\x02\x00"))
    short = P.HEADER.pack(P.COMMAND, 1, 1) + b"\x00"
    with pytest.raises(P.MessageError):
        P.decode_frame(P.cobs_encode(short + struct.pack("<H", P.crc16(short))))
    dec = P.FrameDecoder()
    assert dec.feed(b"\x11" * 100 + b"\x00" + P.encode(msg)) == [P.decode_frame(P.encode(msg))]
    assert dec.counters["overruns"] == 1 and dec.counters["rx_ok"] == 1


class _Robot(Hardware):
    capabilities = P.CAP_POSE

    def __init__(self):
        self.out = None

    def actuate(self, force, brake_1, brake_2):
        self.out = (force, brake_1, brake_2)

    def sense(self):
        return (1.0, 2.0, 0.5, 0.0, 0.0)


def _frames(data):
    return P.FrameDecoder().feed(data)


def test_device_fail_safe_latches_until_rearm():
    hw = _Robot()
    dev = DeviceCore(hw, 0)
    assert hw.out == (0.0, True, True) and dev.status & P.ST_SAFE       # boots safe
    hello = P.encode(P.message(P.HELLO, 1, 0, version=1, period_us=10_000, watchdog_us=0, lead_us=2_000))
    ack = _frames(dev.receive(hello, 1_000))[0]
    assert ack.type == P.HELLO_ACK and ack["result"] == P.ACK_OK and ack["watchdog_us"] == 150_000
    cmd = P.encode(P.message(P.COMMAND, 2, 0, F_d=4.0, brakes=P.BRAKE_1))
    tm = _frames(dev.receive(cmd, 2_000))[0]
    assert tm["last_seq"] == 2 and hw.out == (4.0, True, False)
    dev.poll(152_000)                                  # exactly the default 150 ms: still driving
    assert hw.out == (4.0, True, False)
    out = _frames(dev.poll(152_001))
    assert hw.out == (0.0, True, True)
    assert out[-1]["status"] & (P.ST_SAFE | P.ST_WATCHDOG) == P.ST_SAFE | P.ST_WATCHDOG
    later = P.encode(P.message(P.COMMAND, 3, 0, F_d=5.0, brakes=0))
    dev.receive(later, 160_000)
    assert hw.out == (0.0, True, True) and dev.counters["rejected_commands"] == 1     # latched
    dev.receive(hello, 170_000)                        # re-arm handshake
    assert dev.status & P.ST_ARMED and not dev.status & P.ST_SAFE
    dev.receive(later, 171_000)
    assert hw.out == (5.0, False, False)
    assert dev.counters["watchdog_trips"] == 1


def test_a_200_ms_host_stall_ends_in_the_fail_safe_with_the_default_watchdog():
    """The device loop polls every millisecond (injected clock); the host stalls 200 ms between commands."""
    hw = _Robot()
    dev = DeviceCore(hw, 0)
    hello = P.encode(P.message(P.HELLO, 1, 0, version=1, period_us=10_000, watchdog_us=0, lead_us=2_000))
    assert _frames(dev.receive(hello, 0))[0]["watchdog_us"] == P.default_watchdog_us(10_000) == 150_000
    seq, t = 2, 1_000
    for _ in range(10):                                 # on time: every 10 ms
        dev.receive(P.encode(P.message(P.COMMAND, seq, 0, F_d=3.0, brakes=P.BRAKE_1)), t)
        for k in range(1, 10):
            dev.poll(t + 1_000 * k)
        seq, t = seq + 1, t + 10_000
    last = t - 10_000
    # a stall of 100 ms (more than this machine's worst, ~80 ms): the device holds the last command
    for k in range(1, 101):
        dev.poll(last + 1_000 * k)
    assert hw.out == (3.0, True, False) and not dev.latched
    dev.receive(P.encode(P.message(P.COMMAND, seq, 0, F_d=3.0, brakes=P.BRAKE_1)), last + 100_000)
    last, seq = last + 100_000, seq + 1
    # a stall of 200 ms: fail-safe after 150 ms, and the late command is not acted on
    tripped = None
    for k in range(1, 201):
        dev.poll(last + 1_000 * k)
        if tripped is None and dev.latched:
            tripped = 1_000 * k
    assert tripped == 151_000 and hw.out == (0.0, True, True) and dev.watchdog_tripped
    dev.receive(P.encode(P.message(P.COMMAND, seq, 0, F_d=3.0, brakes=P.BRAKE_1)), last + 200_000)
    assert hw.out == (0.0, True, True) and dev.counters["rejected_commands"] == 1


def test_the_c_core_has_the_same_defaults_and_limits():
    import re
    from pathlib import Path

    h = (Path(__file__).parents[1] / "firmware" / "mamr_hil" / "mamr_protocol.h").read_text()
    got = {k: int(v) for k, v in re.findall(r"#define MAMR_(\w+) (\d+)UL?", h)}
    for name in ("DEFAULT_WATCHDOG_US", "DEFAULT_WATCHDOG_PERIODS", "MAX_WATCHDOG_US", "MAX_PERIOD_US"):
        assert got[name] == getattr(P, name), name


def test_device_rejects_bad_version_and_stale_commands():
    hw = _Robot()
    dev = DeviceCore(hw, 0)
    bad = P.encode(P.message(P.HELLO, 1, 0, version=2, period_us=10_000, watchdog_us=0, lead_us=0))
    assert _frames(dev.receive(bad, 10))[0]["result"] == P.ACK_BAD_VERSION
    assert not dev.armed
    dev.receive(P.encode(P.message(P.HELLO, 1, 0, version=1, period_us=10_000, watchdog_us=0, lead_us=0)), 20)
    for seq, f in ((10, 3.0), (10, 3.0), (9, -8.0), (11, 2.0)):
        dev.receive(P.encode(P.message(P.COMMAND, seq, 0, F_d=f, brakes=3)), 30)
    assert hw.out == (2.0, True, True)
    assert dev.counters["stale_commands"] == 1 and dev.counters["rx_ok"] == 6
    nan = P.encode(P.message(P.COMMAND, 12, 0, F_d=math.nan, brakes=3))
    dev.receive(nan, 40)
    assert hw.out == (2.0, True, True) and dev.counters["rejected_commands"] == 1


def _hello(seq, period, watchdog, lead, version=1):
    return P.encode(P.message(P.HELLO, seq, 0, version=version, period_us=period, watchdog_us=watchdog,
                              lead_us=lead))


def test_hello_period_and_watchdog_limits_are_refused_not_wrapped():
    hw = _Robot()
    dev = DeviceCore(hw, 0)
    # the reviewer's frame: 3 x 2e9 us does not fit a uint32 (C wrapped it, Python raised struct.error)
    ack = _frames(dev.receive(_hello(1, 2_000_000_000, 0, 2000), 100))
    assert [m.type for m in ack] == [P.HELLO_ACK] and ack[0]["result"] == P.ACK_BAD_PERIOD
    assert not dev.armed and hw.out == (0.0, True, True) and ack[0]["watchdog_us"] == 0
    for period, watchdog, lead, result in ((P.MAX_PERIOD_US + 1, 0, 0, P.ACK_BAD_PERIOD),
                                           ((1 << 32) - 1, (1 << 32) - 1, 0, P.ACK_BAD_PERIOD),
                                           (10_000, P.MAX_WATCHDOG_US + 1, 0, P.ACK_BAD_WATCHDOG),
                                           (10_000, (1 << 32) - 1, 2_000, P.ACK_BAD_WATCHDOG)):
        assert _frames(dev.receive(_hello(2, period, watchdog, lead), 200))[0]["result"] == result
        assert not dev.armed
    # at the limits: accepted; the default watchdog of the longest period is 3 s
    ack = _frames(dev.receive(_hello(3, P.MAX_PERIOD_US, 0, 0), 300))[0]
    assert ack["result"] == P.ACK_OK and ack["watchdog_us"] == 3 * P.MAX_PERIOD_US
    ack = _frames(dev.receive(_hello(4, 10_000, P.MAX_WATCHDOG_US, 2_000), 400))[0]
    assert ack["result"] == P.ACK_OK and ack["watchdog_us"] == P.MAX_WATCHDOG_US
    dev.receive(P.encode(P.message(P.COMMAND, 5, 0, F_d=2.0, brakes=0)), 500)
    # a refused HELLO while armed changes nothing: same outputs, same watchdog
    ack = _frames(dev.receive(_hello(6, 2_000_000_000, 0, 2000), 600))
    assert [m.type for m in ack] == [P.HELLO_ACK] and ack[0]["result"] == P.ACK_BAD_PERIOD
    assert ack[0]["watchdog_us"] == P.MAX_WATCHDOG_US and hw.out == (2.0, False, False) and dev.armed
    dev.poll(500 + P.MAX_WATCHDOG_US)
    assert hw.out == (2.0, False, False)
    dev.poll(500 + P.MAX_WATCHDOG_US + 1)
    assert hw.out == (0.0, True, True) and dev.watchdog_tripped


_EXTREME_U32 = st.one_of(u32, st.sampled_from(
    [0, 1, 2, 999, 1000, 10_000, P.MAX_PERIOD_US - 1, P.MAX_PERIOD_US, P.MAX_PERIOD_US + 1,
     P.MAX_WATCHDOG_US - 1, P.MAX_WATCHDOG_US, P.MAX_WATCHDOG_US + 1, 1_431_655_765, 1_431_655_766,
     2_000_000_000, (1 << 31) - 1, 1 << 31, (1 << 32) - 2, (1 << 32) - 1]))


@st.composite
def device_events(draw):
    """A device session: HELLOs at the extremes, other frames, garbage, corruption, polls."""
    kind = draw(st.sampled_from(["hello", "hello", "command", "frame", "garbage", "poll", "poll"]))
    if kind == "hello":
        version = draw(st.sampled_from([1, 1, 1, 0, 2, 255]))
        data = _hello(draw(u16), draw(_EXTREME_U32), draw(_EXTREME_U32), draw(_EXTREME_U32), version)
    elif kind == "command":
        data = P.encode(P.message(P.COMMAND, draw(u16), draw(u32), F_d=draw(st.floats(width=32)),
                                  brakes=draw(u8)))
    elif kind == "frame":
        data = P.encode(draw(messages()))
    elif kind == "garbage":
        data = draw(st.binary(max_size=80))
    else:
        data = None
    if data and draw(st.booleans()):
        raw = bytearray(data)
        raw[draw(st.integers(0, len(raw) - 1))] ^= draw(st.integers(1, 255))
        data = bytes(raw)
    return data, draw(st.sampled_from([0, 1, 1000, 10_000, P.MAX_PERIOD_US, P.MAX_WATCHDOG_US, 1 << 31]))


@given(st.integers(0, (1 << 32) - 1), st.lists(device_events(), max_size=30))
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_device_raises_nothing_on_any_stream_and_hello_extremes(start, events):
    hw = _Robot()
    dev = DeviceCore(hw, start)
    t = start
    for data, dt in events:
        t = (t + dt) & 0xFFFFFFFF
        out = dev.receive(data, t) if data is not None else dev.poll(t)    # never raises
        wait = dev.next_event_us(t)
        assert wait is None or 0 <= wait < 1 << 31
        dec = P.FrameDecoder()
        for m in dec.feed(out):
            if m.type == P.HELLO_ACK and m["result"] == P.ACK_OK:
                assert m["watchdog_us"] <= P.MAX_WATCHDOG_US
        assert dec.counters["rx_ok"] >= 1 if out else True
        assert sum(dec.counters[k] for k in ("crc_errors", "framing_errors", "invalid", "overruns")) == 0
        if dev.armed:
            assert 0 < dev.period_us <= P.MAX_PERIOD_US and dev.lead_us < dev.period_us
            assert 0 < dev.watchdog_us <= P.MAX_WATCHDOG_US


def test_shared_vectors_are_what_the_python_side_produces():
    assert VECTORS.read_text() == vectors.generate(), f"run: python -m mamr_cosim.hil.vectors > {VECTORS}"
    kinds = [line.split()[0] for line in VECTORS.read_text().splitlines() if not line.startswith("#")]
    assert {k: kinds.count(k) for k in set(kinds)} == {"crc": 5, "cobs": 18, "frame": 52, "stream": 6,
                                                       "dev": 100}
    # every message type is in the frame vectors
    types = {int(line.split()[2]) for line in VECTORS.read_text().splitlines() if line.startswith("frame")}
    assert types == set(P.MESSAGES)


@pytest.fixture(scope="module")
def c_harness(tmp_path_factory):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not installed")
    exe = tmp_path_factory.mktemp("fw") / "test_vectors"
    src = FIRMWARE / "mamr_hil"
    subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{src}",
                    str(src / "mamr_protocol.c"), str(src / "mamr_device.c"),
                    str(FIRMWARE / "test" / "test_vectors.c"), "-lm", "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def test_c_core_agrees_with_python_on_shared_vectors(c_harness):
    r = subprocess.run([str(c_harness), str(VECTORS)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stdout
    assert r.stdout.strip() == "181 vectors, 0 failures"


def test_c_core_agrees_with_python_on_random_hello_extremes(c_harness, tmp_path):
    """Random sessions of HELLOs at the period/watchdog extremes, commands and polls, across the wrap."""
    import random

    rng = random.Random(11)
    U32 = (1 << 32) - 1
    edge = [0, 1, 999, 10_000, P.MAX_PERIOD_US, P.MAX_PERIOD_US + 1, P.MAX_WATCHDOG_US,
            P.MAX_WATCHDOG_US + 1, 1_431_655_766, 2_000_000_000, 1 << 31, U32]

    def value():
        if rng.random() < 0.8:
            return rng.choice(edge) + rng.choice([-1, 0, 0, 1]) & U32
        return rng.getrandbits(32)

    lines, results = [], []
    for _ in range(60):
        start = rng.choice([0, U32 - 2_000_000, rng.getrandbits(32)])
        session = vectors.DeviceSession(start, rng.choice([0, P.CAP_POSE]))
        dt = 0
        for _ in range(rng.randrange(5, 25)):
            dt += rng.choice([0, 1, 500, 10_000, 1_000_000, P.MAX_WATCHDOG_US, rng.getrandbits(31)])
            r = rng.random()
            if r < 0.4:
                period, watchdog = rng.choice([10_000, value()]), rng.choice([0, 30_000, value()])
                lead = rng.choice([0, 2_000, value()])
                version = rng.choice([1, 1, 1, 2])
                out = session.rx(dt, _hello(rng.getrandbits(16), period, watchdog, lead, version))
                results += [m["result"] for m in _frames(out) if m.type == P.HELLO_ACK]
            elif r < 0.65:
                session.rx(dt, P.encode(P.message(P.COMMAND, rng.getrandbits(16), 0,
                                                  F_d=P.f32(rng.uniform(-50, 50)), brakes=rng.randrange(4))))
            else:
                session.poll(dt)
        lines += session.lines
    path = tmp_path / "hello_extremes.txt"
    path.write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(c_harness), str(path)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stdout[-2000:]
    assert r.stdout.strip() == f"{len(lines)} vectors, 0 failures"
    # every answer occurs: accepted, wrong version, bad period, bad watchdog
    answers = (P.ACK_OK, P.ACK_BAD_VERSION, P.ACK_BAD_PERIOD, P.ACK_BAD_WATCHDOG)
    assert min(results.count(k) for k in answers) > 10


def test_c_harness_fails_on_a_wrong_vector(c_harness, tmp_path):
    lines = VECTORS.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("dev poll") and " - " not in line)
    parts = lines[i].split()
    parts[-1] = str(int(parts[-1]) ^ P.ST_SAFE)         # claim a different status
    lines[i] = " ".join(parts)
    j = next(k for k, line in enumerate(lines) if line.startswith("crc"))
    lines[j] = lines[j][:-1] + ("0" if lines[j][-1] != "0" else "1")
    bad = tmp_path / "vectors.txt"
    bad.write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(c_harness), str(bad)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1
    assert r.stdout.strip().endswith("181 vectors, 2 failures")


def test_the_outputs_a_telemetry_status_says_the_device_applies():
    """Safe, or no command since arming: motor off, both brakes on; else the last force, the brake bits."""
    armed = P.ST_ARMED | P.ST_COMMANDED
    assert P.applied_outputs(armed, 4.5) == (4.5, False, False)
    assert P.applied_outputs(armed | P.ST_BRAKE_1, -2) == (-2.0, True, False)
    assert P.applied_outputs(armed | P.ST_BRAKE_2 | P.ST_POSE_VALID, 1.0) == (1.0, False, True)
    assert P.applied_outputs(P.ST_ARMED | P.ST_BRAKE_1, 4.5) == (0.0, True, True)      # not commanded yet
    assert P.applied_outputs(armed | P.ST_SAFE, 4.5) == (0.0, True, True)
    assert P.applied_outputs(armed | P.ST_SAFE | P.ST_WATCHDOG, 4.5) == (0.0, True, True)
    assert isinstance(P.applied_outputs(armed, 3)[0], float)


def test_a_telemetry_pose_is_the_robots_only_with_its_status_bit():
    assert P.pose_valid(P.ST_POSE_VALID | P.ST_ARMED) is True
    assert P.pose_valid(0xFF & ~P.ST_POSE_VALID) is False
