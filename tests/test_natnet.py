"""NatNet packets, the pose tracker's hold/timeout logic (injected clock), the client on sockets.

The frames here are built byte by byte with ``struct.pack`` in the order of the NatNet
SDK's depacketization sample (NatNetClient.py, SDK 4.1), not with the module's encoder,
so a layout mistake in the module cannot hide behind a matching mistake in the test.
"""

import math
import socket
import struct
import time

import pytest

from mamr_cosim.errors import ConfigError, CosimError
from mamr_cosim.hil import natnet as N
from mamr_cosim.hil.natnet_pose import (
    Calibration,
    NatNetPose,
    PoseTracker,
    motive_to_plane,
    parse_url,
    plane_to_motive,
)
from mamr_cosim.hil.natnet_server import NatNetServer

# three rigid bodies: 1 tracked, 2 untracked, 7 tracked
BODIES = [
    (1, (1.25, 0.1, -0.5), (0.0, math.sin(0.3), 0.0, math.cos(0.3)), 0.0005, 1),
    (2, (9.0, 9.0, 9.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0),
    (7, (-0.75, 0.2, 0.25), (0.0, 0.0, math.sin(-0.2), math.cos(-0.2)), 0.001, 1),
]
LABELED = [((1 << 16) | 3, (0.5, 0.25, -1.0), 0.014, 0x02, 0.0003),
           ((1 << 16) | 4, (0.75, 0.25, -1.25), 0.016, 0x05, 0.0004)]
STAMPS = (1_000_000, 1_020_000, 1_070_000)        # mid-exposure, received, transmit (ticks)


def _i(v):
    return struct.pack("<i", v)


def _rb_bytes(rb):
    i, pos, rot, err, params = rb
    return _i(i) + struct.pack("<fff", *pos) + struct.pack("<ffff", *rot) + struct.pack("<f", err) \
        + struct.pack("<h", params)


def _lm_bytes(m):
    i, pos, size, params, residual = m
    return _i(i) + struct.pack("<fff", *pos) + struct.pack("<f", size) + struct.pack("<h", params) \
        + struct.pack("<f", residual)


FRAME_SECTIONS = ["marker set", "unlabeled marker", "rigid body", "skeleton", "asset", "labeled marker",
                  "force plate", "device"]


def sdk_frame(major, minor, frame_number=4711, oversize=None):
    """A NAT_FRAMEOFDATA datagram laid out as the SDK reads it; with ``oversize`` (a section name
    of FRAME_SECTIONS), that section's byte count (4.1) says 4 bytes more than it holds."""
    sized = (major, minor) >= (4, 1)
    names = iter(FRAME_SECTIONS if sized else [n for n in FRAME_SECTIONS if n != "asset"])

    def sec(count, body):
        extra = 4 if next(names) == oversize else 0
        return _i(count) + (_i(len(body) + extra) if sized else b"") + body

    out = _i(frame_number)
    out += sec(1, b"all\0" + _i(2) + struct.pack("<fff", 1, 2, 3) + struct.pack("<fff", 4, 5, 6))
    out += sec(1, struct.pack("<fff", 0.5, 0.5, 0.5))                         # legacy other markers
    out += sec(3, b"".join(_rb_bytes(rb) for rb in BODIES))
    out += sec(1, _i(42) + _i(1) + _rb_bytes((43, (0, 1, 0), (0, 0, 0, 1), 0.0, 1)))  # skeleton 42, one bone
    if sized:
        out += sec(0, b"")                                                     # assets (4.1)
    out += sec(2, b"".join(_lm_bytes(m) for m in LABELED))
    out += sec(1, _i(5) + _i(1) + _i(2) + struct.pack("<ff", 10.0, 11.0))     # force plate 5, 1 channel
    out += sec(0, b"")                                                         # devices
    out += struct.pack("<II", 0x01020304, 17) + struct.pack("<d", 123.456)
    out += struct.pack("<QQQ", *STAMPS)
    if major >= 4:
        out += struct.pack("<II", 123, 0x80000000)
    out += struct.pack("<h", 0x03) + _i(0)                                     # params, end of data
    return struct.pack("<HH", 7, len(out)) + out


@pytest.mark.parametrize("version", [(3, 1), (4, 0), (4, 1)])
def test_frame_fields_where_the_sdk_puts_them(version):
    pkt = sdk_frame(*version)
    f = N.decode_frame(pkt, version)
    assert f.frame_number == 4711
    assert f.marker_sets == [("all", [(1, 2, 3), (4, 5, 6)])]
    assert f.unlabeled_markers == [(0.5, 0.5, 0.5)]
    assert [rb.id for rb in f.rigid_bodies] == [1, 2, 7]
    for rb, (_, pos, rot, err, params) in zip(f.rigid_bodies, BODIES, strict=True):
        assert rb.pos == pytest.approx(pos, abs=1e-6)
        assert rb.rot == pytest.approx(rot, abs=1e-6)
        assert rb.error == pytest.approx(err, rel=1e-6)
        assert rb.tracking_valid == bool(params)
    assert [s[0] for s in f.skeletons] == [42] and f.skeletons[0][1][0].id == 43
    assert len(f.labeled_markers) == 2
    for m, (i, pos, size, params, residual) in zip(f.labeled_markers, LABELED, strict=True):
        assert (m.id, m.params) == (i, params)
        assert m.pos == pytest.approx(pos) and m.size == pytest.approx(size)
        assert m.residual == pytest.approx(residual, rel=1e-6)
    assert f.force_plates == [(5, [[10.0, 11.0]])]
    assert f.devices == []
    assert (f.timecode, f.timecode_sub, f.timestamp) == (0x01020304, 17, 123.456)
    assert (f.stamp_camera_mid_exposure, f.stamp_data_received, f.stamp_transmit) == STAMPS
    if version[0] >= 4:
        assert (f.precision_seconds, f.precision_fraction) == (123, 0x80000000)
    assert f.params == 3 and f.is_recording and f.tracked_models_changed
    # the module's encoder writes the same bytes the SDK layout has
    assert N.encode_frame(f, version) == pkt


def test_the_version_decides_the_layout():
    """A 4.1 frame read as 3.1 (or the reverse) is a decode error, not a wrong pose."""
    with pytest.raises(N.NatNetDecodeError):
        N.decode_frame(sdk_frame(4, 1), (3, 1))
    with pytest.raises(N.NatNetDecodeError):
        N.decode_frame(sdk_frame(3, 1), (4, 1))
    with pytest.raises(N.NatNetDecodeError, match="not supported"):
        N.decode_frame(sdk_frame(3, 1), (2, 9))


@pytest.mark.parametrize("version", [(3, 1), (4, 1)])
def test_truncated_and_wrong_type_are_decode_errors(version):
    pkt = sdk_frame(*version)
    with pytest.raises(N.NatNetDecodeError, match="truncated"):
        N.decode_frame(pkt[:-10], version)                  # datagram shorter than its header says
    cut = pkt[:4 + 60]
    cut = struct.pack("<HH", 7, len(cut) - 4) + cut[4:]     # consistent header, frame cut inside a body
    with pytest.raises(N.NatNetDecodeError):
        N.decode_frame(cut, version)
    with pytest.raises(N.NatNetDecodeError, match="expected NAT_FRAMEOFDATA"):
        N.decode_frame(struct.pack("<HH", 5, 4) + _i(0), version)
    with pytest.raises(N.NatNetDecodeError, match="no header"):
        N.decode_frame(b"\x07", version)
    huge = bytearray(pkt)
    huge[8:12] = _i(10 ** 6)                                 # marker set count beyond the packet
    with pytest.raises(N.NatNetDecodeError, match="impossible"):
        N.decode_frame(bytes(huge), version)


def test_server_info_and_connect_layout():
    name = b"Motive".ljust(256, b"\0")
    payload = name + bytes([3, 1, 2, 0]) + bytes([4, 1, 0, 0]) + struct.pack("<QH?4s", 10_000_000, 1511, True,
                                                                              bytes([239, 255, 42, 99]))
    info = N.decode_server_info(struct.pack("<HH", 1, len(payload)) + payload)
    assert (info.name, info.version, info.natnet_version) == ("Motive", (3, 1, 2, 0), (4, 1, 0, 0))
    assert (info.clock_frequency, info.data_port, info.multicast, info.multicast_group) == \
        (10_000_000, 1511, True, "239.255.42.99")
    assert N.encode_server_info(info) == struct.pack("<HH", 1, len(payload)) + payload
    c = N.encode_connect((4, 1, 0, 0))
    assert struct.unpack_from("<HH", c) == (0, 271) and c[4:8] == b"Ping"
    assert c[4 + 265:4 + 269] == b"\x04\x01\0\0"
    assert N.decode_connect(c) == (4, 1, 0, 0)
    assert N.encode_request(N.NAT_REQUEST_MODELDEF) == b"\x04\x00\x00\x00"


@pytest.mark.parametrize("version", [(3, 1), (4, 1)])
def test_model_definitions_layout(version):
    sized = version >= (4, 1)
    rb = b"MAMR\0" + _i(1) + _i(-1) + struct.pack("<fff", 0, 0, 0) + _i(2) \
        + struct.pack("<fff", 0.1, 0, 0) + struct.pack("<fff", 0, 0, 0.1) + _i(11) + _i(12) \
        + (b"M1\0M2\0" if version[0] >= 4 else b"")
    rb2 = b"Other\0" + _i(5) + _i(-1) + struct.pack("<fff", 0, 0, 0) + _i(0)
    ms = b"MAMR\0" + _i(2) + b"M1\0M2\0"
    camera = b"cam\0" + struct.pack("<fff", 1, 2, 3) + struct.pack("<ffff", 0, 0, 0, 1)
    sets = [(0, ms), (1, rb), (1, rb2)] + ([(5, camera)] if sized else [])
    body = _i(len(sets)) + b"".join(_i(k) + (_i(len(b)) if sized else b"") + b for k, b in sets)
    d = N.decode_model_definitions(struct.pack("<HH", 5, len(body)) + body, version)
    assert [(r.name, r.id) for r in d.rigid_bodies] == [("MAMR", 1), ("Other", 5)]
    assert d.rigid_bodies[0].markers[1][:4] == pytest.approx((0, 0, 0.1, 12))
    assert d.rigid_bodies[0].markers[1][4] == ("M2" if version[0] >= 4 else "")
    assert d.marker_sets == [("MAMR", ["M1", "M2"])]
    assert d.skipped == (1 if sized else 0) and d.complete


@pytest.mark.parametrize("what", FRAME_SECTIONS)
def test_a_section_whose_byte_count_is_wrong_is_a_decode_error_naming_it(what):
    """4.1 gives each frame section its size in bytes; the SDK skips by it, so a size that is 4
    bytes too large must not be decoded as if it were right."""
    good = N.decode_frame(sdk_frame(4, 1), (4, 1))
    assert good.frame_number == 4711
    bad = sdk_frame(4, 1, oversize=what)
    assert len(bad) == len(sdk_frame(4, 1))
    with pytest.raises(N.NatNetDecodeError, match=f"^{what} section is "):
        N.decode_frame(bad, (4, 1))
    # the first section's size sits right after the frame number and the count (packet offset 12)
    if what == "marker set":
        assert struct.unpack_from("<i", bad, 12)[0] == struct.unpack_from("<i", sdk_frame(4, 1), 12)[0] + 4


def test_a_model_definition_whose_byte_count_is_wrong_is_a_decode_error():
    rb = b"MAMR\0" + _i(1) + _i(-1) + struct.pack("<fff", 0, 0, 0) + _i(0)
    for extra, ok in ((0, True), (4, False), (-4, False)):
        body = _i(1) + _i(1) + _i(len(rb) + extra) + rb + (b"\0" * 8)
        packet = struct.pack("<HH", 5, len(body)) + body
        if ok:
            assert [r.name for r in N.decode_model_definitions(packet, (4, 1)).rigid_bodies] == ["MAMR"]
        else:
            with pytest.raises(N.NatNetDecodeError, match=f"data set of type 1 is {len(rb)} bytes, its size "
                                                          f"says {len(rb) + extra}"):
                N.decode_model_definitions(packet, (4, 1))


# -- axes and calibration -----------------------------------------------------------------
@pytest.mark.parametrize("up", ["y", "z"])
def test_axis_map_round_trip_and_direction(up):
    for th in (0.0, 0.5, 2.0, -2.5):
        pos, rot = plane_to_motive(1.5, -0.5, th, up, 0.12)
        x, y, t = motive_to_plane(pos, rot, up)
        assert (x, y) == pytest.approx((1.5, -0.5)) and t == pytest.approx(th)
    if up == "y":
        # Motive Y up: the plane's y is -Z; a body turned +90 deg about +Y points its +X to -Z
        assert motive_to_plane((0, 0, -2.0), (0, math.sin(math.pi / 4), 0, math.cos(math.pi / 4)), "y") == \
            pytest.approx((0.0, 2.0, math.pi / 2))


def test_calibration_from_a_known_pose_and_back():
    raw = (1.0, 2.0, math.radians(80))
    known = (1.1, 1.95, math.radians(90))
    cal = Calibration.from_known_pose(raw, known)
    assert cal.heading == pytest.approx(math.radians(10))
    assert cal.apply(*raw) == pytest.approx(known)
    # the offset lives in the body frame: the same calibration after a turn of 90 deg
    x, y, th = cal.apply(0.0, 0.0, math.radians(170))
    assert th == pytest.approx(math.radians(180))
    assert math.hypot(x, y) == pytest.approx(math.hypot(0.1, 0.05))
    c = Calibration(0.1, 0.0, 0.0)
    assert c.apply(0.0, 0.0, math.pi / 2) == pytest.approx((0.0, 0.1, math.pi / 2))


def test_url_options_and_errors():
    c = parse_url("natnet://10.0.0.5?body=MAMR&up=z&timeout=0.2&offset=0.05,-0.02&heading=-3&local=10.0.0.7"
                  "&multicast=239.255.42.99")
    assert (c.host, c.port, c.body, c.up, c.timeout, c.local, c.multicast) == \
        ("10.0.0.5", 1510, "MAMR", "z", 0.2, "10.0.0.7", "239.255.42.99")
    assert (c.calibration.dx, c.calibration.dy) == (0.05, -0.02)
    assert c.calibration.heading == pytest.approx(math.radians(-3))
    for bad, what in [("natnet://h", "names no rigid body"), ("natnet://h?body=1&up=x", "up must be"),
                      ("natnet://h?body=1&timeout=0", "timeout must be positive"),
                      ("natnet://h?body=1&offset=1", "offset must be"),
                      ("natnet://h?body=1&foo=2", "unknown"),
                      ("natnet://h?body=1&multicast=10.0.0.1", "not a multicast"),
                      ("udp://h?body=1", "must look like"), ("natnet://h:99999?body=1", "port")]:
        with pytest.raises(ConfigError, match=what):
            parse_url(bad)


# -- hold and timeout, injected clock ---------------------------------------------------------
def _frame(n, tracked=True, present=True, x=1.0):
    pos, rot = plane_to_motive(x, 0.5, 0.25, "y", 0.1)
    rbs = [N.RigidBody(1, pos, rot, 0.0, 1 if tracked else 0)] if present else []
    return N.Frame(frame_number=n, rigid_bodies=rbs, stamp_camera_mid_exposure=100_000 * n + 1,
                   stamp_transmit=100_000 * n + 1 + 40_000)


def test_tracker_holds_at_most_the_timeout_then_fails_with_one_line():
    tr = PoseTracker(1, "MAMR", "y", Calibration(), timeout=0.1, clock_frequency=10_000_000,
                     where="Motive at h")
    tr.feed(_frame(1), 10.000)
    assert tr.pose(10.001) == pytest.approx((1.0, 0.5, 0.25))
    tr.feed(_frame(2, tracked=False), 10.008)
    assert tr.pose(10.099) == pytest.approx((1.0, 0.5, 0.25))      # held: 99 ms since the last tracked one
    with pytest.raises(CosimError, match="lost tracking") as e:
        tr.pose(10.1011)
    assert "\n" not in str(e.value) and "held 101 ms (limit 100 ms)" in str(e.value)
    tr.feed(_frame(3), 10.2)                                           # tracked again: fine again
    assert tr.pose(10.25)[0] == pytest.approx(1.0)
    tr.feed(_frame(4, present=False), 10.26)
    with pytest.raises(CosimError, match="no longer in the frames"):
        tr.pose(10.31)
    tr.feed(_frame(9, x=2.0), 10.4)                                     # frames 5..8 lost
    with pytest.raises(CosimError, match="no frame of data for 150 ms"):
        tr.pose(10.55)
    s = tr.stats()
    assert s["lost_frames"] == 4 and s["untracked_frames"] == 1 and s["missing_frames"] == 1
    assert s["latency_p50_ms"] == pytest.approx(4.0) and s["frames"] == 5
    assert s["rate_hz"] == pytest.approx(4 / 0.4)
    tr.feed(_frame(9), 10.6)                                            # a repeated frame number is stale
    assert tr.stats()["stale_frames"] == 1 and tr.good[1] == 10.4


# -- the client and the emulator on sockets ------------------------------------------------------
def _serve(**kw):
    srv = NatNetServer(host="127.0.0.1", port=0, **kw).start()
    srv.publish(0.0, 0.5, -0.25, math.radians(20))
    return srv


def test_client_connects_and_reads_the_pose_both_versions():
    for version in ((3, 1), (4, 1)):
        with _serve(version=version, latency=0.003) as srv:
            src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=1&offset=0.1,0&heading=10").start()
            try:
                time.sleep(0.2)
                x, y, th = src.pose()
                assert math.degrees(th) == pytest.approx(30.0, abs=1e-4)
                assert (x, y) == pytest.approx((0.5 + 0.1 * math.cos(math.radians(30)),
                                                -0.25 + 0.1 * math.sin(math.radians(30))), abs=1e-6)
                s = src.stats()
                assert s["natnet_version"] == f"{version[0]}.{version[1]}"
                assert s["latency_p50_ms"] == pytest.approx(3.0, abs=1.0) and s["bad_packets"] == 0
            finally:
                src.stop()
                src.stop()


def test_wrong_body_name_is_one_line_naming_the_streamed_bodies():
    with _serve() as srv:
        with pytest.raises(ConfigError) as e:
            NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=Robot").start()
    msg = str(e.value)
    assert "\n" not in msg and "no rigid body 'Robot'" in msg and "'MAMR' (ID 1)" in msg


def test_no_server_is_a_one_line_error():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))                   # a port where nobody answers
    port = s.getsockname()[1]
    try:
        with pytest.raises(CosimError, match="no server info from Motive at 127.0.0.1") as e:
            NatNetPose(f"natnet://127.0.0.1:{port}?body=MAMR", connect_timeout=0.3).start()
        assert "\n" not in str(e.value)
    finally:
        s.close()


def test_frames_from_another_address_are_rejected_and_counted():
    with _serve() as srv:
        src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR").start()
        try:
            evil = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                evil.bind(("127.0.0.2", 0))
            except OSError:
                pytest.skip("127.0.0.2 cannot be bound here")
            pos, rot = plane_to_motive(5.0, 5.0, 1.0)
            fake = N.encode_frame(N.Frame(frame_number=10 ** 6, rigid_bodies=[N.RigidBody(1, pos, rot)]),
                                  (4, 1))
            for _ in range(20):
                evil.sendto(fake, src.local_address)
            evil.close()
            deadline = time.monotonic() + 2.0
            while src.stats()["rejected_packets"] < 20 and time.monotonic() < deadline:
                time.sleep(0.01)
            x, y, th = src.pose()
            s = src.stats()
            assert s["rejected_packets"] == 20
            assert (x, y) == pytest.approx((0.5, -0.25), abs=1e-6)       # never the injected pose
            assert s["lost_frames"] == 0 and s["stale_frames"] == 0       # frame 10**6 never counted
        finally:
            src.stop()


def test_bad_packets_from_the_server_are_counted_not_raised():
    with _serve() as srv:
        src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR").start()
        try:
            good = N.encode_frame(N.Frame(frame_number=10 ** 6), (4, 1))
            for junk in (good[:-8], b"\x07\x00", struct.pack("<HH", 7, 8) + b"\xff" * 8):
                srv.cmd.sendto(junk, src.local_address)     # from the server's own address
            deadline = time.monotonic() + 2.0
            while src.stats()["bad_packets"] < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert src.stats()["bad_packets"] == 3 and src.stats()["receive_errors"] == 0
            time.sleep(0.05)
            assert src.pose()[0] == pytest.approx(0.5)     # the receive loop still runs
        finally:
            src.stop()


def test_dropouts_are_lost_frames_and_the_rate_is_the_servers():
    with _serve(rate=200.0, dropout=0.2, seed=3) as srv:
        src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR").start()
        try:
            time.sleep(0.6)
            s = src.stats()
        finally:
            src.stop()
    dropped = srv.counters["dropped"]
    assert dropped > 0
    # every frame the server skipped after the client's first one shows as lost (none got lost on loopback)
    assert 0 < s["lost_frames"] <= dropped
    assert s["frames"] + s["lost_frames"] >= 0.8 * 0.6 * 200 * 0.8


def test_multicast_stream():
    try:
        srv = NatNetServer(host="127.0.0.1", port=0, multicast="239.255.42.99", data_port=0).start()
    except OSError:
        pytest.skip("no multicast on this host")
    with srv:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("", 0))
        port = probe.getsockname()[1]
        probe.close()
        srv.data_port = srv.info.data_port = port
        srv.publish(0.0, 0.5, -0.25, 0.0)
        try:
            src = NatNetPose(f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR&multicast=239.255.42.99"
                             "&local=127.0.0.1", connect_timeout=1.0).start()
        except (CosimError, ConfigError) as exc:
            pytest.skip(f"multicast over loopback does not work here: {exc}")
        try:
            assert src.pose()[:2] == pytest.approx((0.5, -0.25), abs=1e-6)
        finally:
            src.stop()


def test_calibrate_pose_from_a_known_pose_then_the_source_reports_it():
    from mamr_cosim.hil.natnet_pose import calibrate_pose

    with NatNetServer(host="127.0.0.1", port=0, noise=0.001, heading_noise=0.002, seed=5) as srv:
        srv.publish(0.0, 1.0, 0.5, math.radians(20))          # the rigid body's pivot and heading
        url = f"natnet://127.0.0.1:{srv.address[1]}?body=MAMR&timeout=0.5"
        known = (1.1, 0.45, math.radians(30))                  # where the robot's centre of mass is
        cal, n, new_url = calibrate_pose(url, known, seconds=0.5)
        assert n > 30
        assert math.degrees(cal.heading) == pytest.approx(10.0, abs=0.1)
        # the offset is the known point seen from the pivot in the robot's frame (heading 30 deg)
        c, s = math.cos(known[2]), math.sin(known[2])
        assert (cal.dx, cal.dy) == pytest.approx((c * 0.1 + s * -0.05, -s * 0.1 + c * -0.05), abs=1e-3)
        assert "timeout=0.5" in new_url and "offset=" in new_url and "heading=" in new_url
        src = NatNetPose(new_url).start()
        try:
            time.sleep(0.1)
            x, y, th = src.pose()
        finally:
            src.stop()
    assert (x, y) == pytest.approx(known[:2], abs=0.005) and th == pytest.approx(known[2], abs=0.01)
