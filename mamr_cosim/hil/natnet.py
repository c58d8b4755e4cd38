"""NatNet packets (OptiTrack Motive's streaming protocol): constants, encoder and decoder.

Written against the packet layout of NaturalPoint's NatNet SDK (the depacketization
sample ``NatNetClient.py`` of SDK 4.1, and ``NatNetTypes.h``); see docs/rig.md for why
no PyPI client is used.  Every packet is little-endian::

    uint16 message id | uint16 payload bytes | payload

Supported bitstream versions: 3.0 to 4.x (Motive 2.0 and later).  What changes with the
version (the SDK's own conditions):

- 3.0: rigid-body markers moved out of the frame into the model definition; labelled
  markers gain a residual; the frame suffix gains three uint64 high-resolution
  timestamps (camera mid-exposure, data received, transmit) in ticks of the server
  info's ``HighResClockFrequency``.
- 4.0: rigid-body descriptions carry marker names; the suffix carries a precision
  timestamp (uint32 seconds, uint32 fraction) before the parameters.
- 4.1: every section of a frame (and every data set of a model definition) is followed
  by its size in bytes (int32) after its count; an asset section follows the skeletons.

Decoding raises only :class:`NatNetDecodeError` (a ``ValueError``) for a packet that is
truncated, has an impossible count, or is of another message type than asked for; the
receive loop counts those and carries on.
"""

import struct
from dataclasses import dataclass, field

# -- message ids (NatNetClient.py / NatNetTypes.h) ---------------------------------------
NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

MESSAGE_NAMES = {v: k for k, v in dict(globals()).items() if k.startswith("NAT_")}

# -- data set types of a model definition --------------------------------------------------
DS_MARKERSET = 0
DS_RIGIDBODY = 1
DS_SKELETON = 2
DS_FORCEPLATE = 3
DS_DEVICE = 4
DS_CAMERA = 5
DS_ASSET = 6

#: default ports and multicast group of Motive's streaming pane
COMMAND_PORT = 1510
DATA_PORT = 1511
MULTICAST_GROUP = "239.255.42.99"
#: bytes of a name in the sender description (MAX_NAMELENGTH)
MAX_NAMELENGTH = 256
#: size of the NAT_CONNECT payload the SDK sample sends ("Ping", requested version at 265..268)
CONNECT_PAYLOAD = 271
CONNECT_VERSION_OFFSET = 265
#: rigid body ``params`` bit 0: tracking valid this frame
RB_TRACKING_VALID = 0x01
#: frame suffix ``params``: bit 0 recording, bit 1 tracked models changed
FRAME_RECORDING = 0x01
FRAME_MODELS_CHANGED = 0x02
#: oldest and newest bitstream major versions this module reads
MIN_MAJOR = 3
MAX_MAJOR = 4

HEADER = struct.Struct("<HH")
_I = struct.Struct("<i")
_RB = struct.Struct("<i3f4ffh")          # id, x, y, z, qx, qy, qz, qw, mean error, params: 38 bytes
_LM = struct.Struct("<i3ffhf")           # id, x, y, z, size, params, residual: 30 bytes
_V3 = struct.Struct("<3f")
_SUFFIX_TIME = struct.Struct("<IId")     # timecode, timecode sub, timestamp
_STAMPS = struct.Struct("<QQQ")          # mid-exposure, data received, transmit [ticks]
_PREC = struct.Struct("<II")             # precision timestamp seconds, fraction
_SERVER_TAIL = struct.Struct("<QH?4s")   # high-res clock frequency, data port, is multicast, group


class NatNetDecodeError(ValueError):
    """A packet that cannot be read (truncated, impossible count, wrong type)."""


def version_tuple(version):
    """(major, minor) of a version given as a tuple or a string like ``"4.1"``."""
    if isinstance(version, str):
        parts = version.split(".")
        return int(parts[0]), int(parts[1]) if len(parts) > 1 else 0
    return int(version[0]), int(version[1]) if len(version) > 1 else 0


def has_sizes(version):
    """True when frame sections and model data sets carry their byte count (4.1 and later)."""
    major, minor = version_tuple(version)
    return (major, minor) >= (4, 1)


# -- data -------------------------------------------------------------------------------
@dataclass
class ServerInfo:
    """NAT_SERVERINFO: the sender description (sSender_Server of NatNetTypes.h)."""

    name: str = "Motive"
    version: tuple = (3, 1, 0, 0)                 # application version
    natnet_version: tuple = (4, 1, 0, 0)          # bitstream version of the frames
    clock_frequency: int = 10_000_000             # ticks per second of the frame's uint64 timestamps
    data_port: int = DATA_PORT
    multicast: bool = False
    multicast_group: str = MULTICAST_GROUP


@dataclass
class RigidBodyDescription:
    """One rigid body of a model definition (data set type 1)."""

    name: str
    id: int
    parent_id: int = -1
    offset: tuple = (0.0, 0.0, 0.0)
    markers: list = field(default_factory=list)    # (x, y, z, active label, name) per marker


@dataclass
class ModelDefinitions:
    """NAT_MODELDEF: what the server streams."""

    marker_sets: list = field(default_factory=list)      # (name, [marker names])
    rigid_bodies: list = field(default_factory=list)     # RigidBodyDescription
    skeletons: list = field(default_factory=list)        # (name, id, [RigidBodyDescription])
    skipped: int = 0                                      # data sets of other types (4.1: skipped by size)
    complete: bool = True                                 # False: stopped at an unknown type (before 4.1)


@dataclass
class RigidBody:
    """A rigid body of a frame: position [m], quaternion (qx, qy, qz, qw), mean marker error [m]."""

    id: int
    pos: tuple
    rot: tuple
    error: float = 0.0
    params: int = RB_TRACKING_VALID

    @property
    def tracking_valid(self):
        return bool(self.params & RB_TRACKING_VALID)


@dataclass
class LabeledMarker:
    """A labelled marker: id (model id << 16 | marker id), position [m], size [m], params, residual."""

    id: int
    pos: tuple
    size: float = 0.014
    params: int = 0
    residual: float = 0.0


@dataclass
class Frame:
    """NAT_FRAMEOFDATA."""

    frame_number: int = 0
    marker_sets: list = field(default_factory=list)        # (name, [(x, y, z)])
    unlabeled_markers: list = field(default_factory=list)  # (x, y, z)
    rigid_bodies: list = field(default_factory=list)       # RigidBody
    skeletons: list = field(default_factory=list)          # (id, [RigidBody])
    assets: list = field(default_factory=list)             # (id, [RigidBody], [LabeledMarker]) (4.1)
    labeled_markers: list = field(default_factory=list)    # LabeledMarker
    force_plates: list = field(default_factory=list)       # (id, [[float, ...] per channel])
    devices: list = field(default_factory=list)            # (id, [[float, ...] per channel])
    timecode: int = 0
    timecode_sub: int = 0
    timestamp: float = 0.0                                 # [s] since the server started
    stamp_camera_mid_exposure: int = 0                     # [ticks of ServerInfo.clock_frequency]
    stamp_data_received: int = 0
    stamp_transmit: int = 0
    precision_seconds: int = 0                             # 4.0 and later
    precision_fraction: int = 0
    params: int = 0

    @property
    def is_recording(self):
        return bool(self.params & FRAME_RECORDING)

    @property
    def tracked_models_changed(self):
        return bool(self.params & FRAME_MODELS_CHANGED)

    def rigid_body(self, body_id):
        """The rigid body with streaming id ``body_id`` in this frame, or None."""
        for rb in self.rigid_bodies:
            if rb.id == body_id:
                return rb
        return None


# -- reading ----------------------------------------------------------------------------
class _Reader:
    def __init__(self, data):
        self.data = memoryview(data)
        self.pos = 0

    def take(self, st):
        try:
            v = st.unpack_from(self.data, self.pos)
        except struct.error:
            raise NatNetDecodeError(f"packet truncated at byte {self.pos + 4} "
                                    f"(needs {st.size} more)") from None
        self.pos += st.size
        return v

    def int(self):
        return self.take(_I)[0]

    def count(self, min_bytes, what):
        n = self.int()
        if n < 0 or n * min_bytes > len(self.data) - self.pos:
            raise NatNetDecodeError(f"impossible {what} count {n} at byte {self.pos}")
        return n

    def cstring(self):
        rest = bytes(self.data[self.pos:])
        end = rest.find(b"\0")
        if end < 0:
            raise NatNetDecodeError(f"unterminated string at byte {self.pos + 4}")
        self.pos += end + 1
        return rest[:end].decode("utf-8", "replace")

    def skip(self, n):
        if n < 0 or self.pos + n > len(self.data):
            raise NatNetDecodeError(f"section of {n} bytes runs past the end at byte {self.pos + 4}")
        self.pos += n


def split_packet(packet):
    """(message id, payload) of one datagram; the payload is cut to the header's size.

    Raises
    ------
    NatNetDecodeError
        When the datagram is shorter than its header says.
    """
    if len(packet) < HEADER.size:
        raise NatNetDecodeError(f"packet of {len(packet)} bytes has no header")
    msg_id, size = HEADER.unpack_from(packet)
    if len(packet) - HEADER.size < size:
        raise NatNetDecodeError(f"packet truncated: header says {size} payload bytes, "
                                f"{len(packet) - HEADER.size} arrived")
    return msg_id, bytes(packet[HEADER.size:HEADER.size + size])


def _expect(packet, msg_id):
    got, payload = split_packet(packet)
    if got != msg_id:
        raise NatNetDecodeError(f"expected {MESSAGE_NAMES.get(msg_id, msg_id)}, got message id {got}")
    return payload


def _check_version(version):
    major, minor = version_tuple(version)
    if not MIN_MAJOR <= major <= MAX_MAJOR:
        raise NatNetDecodeError(f"NatNet bitstream {major}.{minor} is not supported (3.0 to 4.x)")
    return major, minor


def decode_server_info(packet):
    """:class:`ServerInfo` of a NAT_SERVERINFO datagram."""
    r = _Reader(_expect(packet, NAT_SERVERINFO))
    raw = bytes(r.take(struct.Struct(f"<{MAX_NAMELENGTH}s"))[0])
    name = raw.split(b"\0", 1)[0].decode("utf-8", "replace")
    v = r.take(struct.Struct("<4B4B"))
    info = ServerInfo(name=name, version=tuple(v[:4]), natnet_version=tuple(v[4:]))
    if len(r.data) - r.pos >= _SERVER_TAIL.size:      # NatNet 3.0 and later
        freq, port, mc, group = r.take(_SERVER_TAIL)
        info.clock_frequency, info.data_port, info.multicast = freq, port, bool(mc)
        info.multicast_group = ".".join(str(b) for b in group)
    return info


def decode_connect(packet):
    """Requested bitstream version (4 ints) of a NAT_CONNECT datagram, (0, 0, 0, 0) if none."""
    payload = _expect(packet, NAT_CONNECT)
    if len(payload) >= CONNECT_VERSION_OFFSET + 4:
        return tuple(payload[CONNECT_VERSION_OFFSET:CONNECT_VERSION_OFFSET + 4])
    return (0, 0, 0, 0)


def _read_rb_description(r, major):
    name = r.cstring()
    rb_id, parent = r.take(struct.Struct("<ii"))
    offset = r.take(_V3)
    n = r.count(16, "rigid body marker")
    pos = [r.take(_V3) for _ in range(n)]
    labels = [r.int() for _ in range(n)]
    names = [r.cstring() for _ in range(n)] if major >= 4 else [""] * n
    return RigidBodyDescription(name, rb_id, parent, tuple(offset),
                                [(*p, lab, nm) for p, lab, nm in zip(pos, labels, names, strict=True)])


def decode_model_definitions(packet, version):
    """:class:`ModelDefinitions` of a NAT_MODELDEF datagram for bitstream ``version``."""
    major, _ = _check_version(version)
    sized = has_sizes(version)
    r = _Reader(_expect(packet, NAT_MODELDEF))
    out = ModelDefinitions()
    for _ in range(r.count(4, "data set")):
        kind = r.int()
        size = r.int() if sized else None
        start = r.pos
        if kind == DS_MARKERSET:
            name = r.cstring()
            out.marker_sets.append((name, [r.cstring() for _ in range(r.count(1, "marker name"))]))
        elif kind == DS_RIGIDBODY:
            out.rigid_bodies.append(_read_rb_description(r, major))
        elif kind == DS_SKELETON:
            name = r.cstring()
            sk_id = r.int()
            bones = [_read_rb_description(r, major) for _ in range(r.count(24, "bone"))]
            out.skeletons.append((name, sk_id, bones))
        elif sized:
            r.skip(size)
            out.skipped += 1
            continue
        else:
            out.complete = False         # layout of this type unknown here, no size to skip it by
            break
        if sized and r.pos - start != size:
            raise NatNetDecodeError(f"data set of type {kind} is {r.pos - start} bytes, its size says {size}")
    return out


def _read_rb(r):
    i, x, y, z, qx, qy, qz, qw, err, params = r.take(_RB)
    return RigidBody(i, (x, y, z), (qx, qy, qz, qw), err, params & 0xFFFF)


def _read_lm(r):
    i, x, y, z, size, params, residual = r.take(_LM)
    return LabeledMarker(i, (x, y, z), size, params & 0xFFFF, residual)


def _channels(r):
    ident = r.int()
    chans = []
    for _ in range(r.count(4, "channel")):
        n = r.count(4, "channel frame")
        chans.append(list(r.take(struct.Struct(f"<{n}f"))))
    return ident, chans


def decode_frame(packet, version):
    """:class:`Frame` of a NAT_FRAMEOFDATA datagram for bitstream ``version``."""
    major, minor = _check_version(version)
    sized = has_sizes(version)
    r = _Reader(_expect(packet, NAT_FRAMEOFDATA))
    f = Frame(frame_number=r.int())

    def section(min_bytes, what, read_one):
        n = r.count(min_bytes, what)
        size = r.int() if sized else None
        start = r.pos
        items = [read_one() for _ in range(n)]
        if sized and r.pos - start != size:
            raise NatNetDecodeError(f"{what} section is {r.pos - start} bytes, its size says {size}")
        return items

    def marker_set():
        name = r.cstring()
        return name, [r.take(_V3) for _ in range(r.count(12, "marker"))]

    def skeleton():
        sk_id = r.int()
        return sk_id, [_read_rb(r) for _ in range(r.count(_RB.size, "bone"))]

    def asset():
        a_id = r.int()
        rbs = [_read_rb(r) for _ in range(r.count(_RB.size, "asset rigid body"))]
        return a_id, rbs, [_read_lm(r) for _ in range(r.count(_LM.size, "asset marker"))]

    f.marker_sets = section(5, "marker set", marker_set)
    f.unlabeled_markers = section(12, "unlabeled marker", lambda: r.take(_V3))
    f.rigid_bodies = section(_RB.size, "rigid body", lambda: _read_rb(r))
    f.skeletons = section(8, "skeleton", skeleton)
    if sized:
        f.assets = section(12, "asset", asset)
    f.labeled_markers = section(_LM.size, "labeled marker", lambda: _read_lm(r))
    f.force_plates = section(8, "force plate", lambda: _channels(r))
    f.devices = section(8, "device", lambda: _channels(r))
    f.timecode, f.timecode_sub, f.timestamp = r.take(_SUFFIX_TIME)
    f.stamp_camera_mid_exposure, f.stamp_data_received, f.stamp_transmit = r.take(_STAMPS)
    if major >= 4:
        f.precision_seconds, f.precision_fraction = r.take(_PREC)
    f.params = r.take(struct.Struct("<h"))[0] & 0xFFFF
    # an int32 end-of-data tag (0) follows in Motive's packets; nothing is read from it
    return f


# -- writing ----------------------------------------------------------------------------
def packet(msg_id, payload=b""):
    """One datagram: header and payload."""
    if len(payload) > 0xFFFF:
        raise ValueError(f"NatNet payload of {len(payload)} bytes does not fit the 16-bit size")
    return HEADER.pack(msg_id, len(payload)) + bytes(payload)


def _cstr(text):
    return text.encode("utf-8") + b"\0"


def encode_connect(version=(4, 1, 0, 0)):
    """NAT_CONNECT as the SDK sample sends it ("Ping", the requested version at bytes 265..268)."""
    payload = bytearray(CONNECT_PAYLOAD)
    payload[0:4] = b"Ping"
    payload[CONNECT_VERSION_OFFSET:CONNECT_VERSION_OFFSET + 4] = bytes(tuple(version)[:4])
    return packet(NAT_CONNECT, payload)


def encode_request(msg_id, text=""):
    """A request without a body (NAT_REQUEST_MODELDEF, NAT_KEEPALIVE, ...) or with a command string."""
    return packet(msg_id, _cstr(text) if text else b"")


def encode_server_info(info):
    """NAT_SERVERINFO for a :class:`ServerInfo`."""
    name = info.name.encode("utf-8")[:MAX_NAMELENGTH - 1].ljust(MAX_NAMELENGTH, b"\0")
    payload = name + bytes(tuple(info.version)[:4]) + bytes(tuple(info.natnet_version)[:4])
    group = bytes(int(b) for b in info.multicast_group.split("."))
    payload += _SERVER_TAIL.pack(info.clock_frequency, info.data_port, info.multicast, group)
    return packet(NAT_SERVERINFO, payload)


def _rb_description(d, major):
    out = _cstr(d.name) + struct.pack("<ii", d.id, d.parent_id) + _V3.pack(*d.offset)
    out += _I.pack(len(d.markers))
    out += b"".join(_V3.pack(*m[:3]) for m in d.markers)
    out += b"".join(_I.pack(m[3]) for m in d.markers)
    if major >= 4:
        out += b"".join(_cstr(m[4]) for m in d.markers)
    return out


def encode_model_definitions(defs, version):
    """NAT_MODELDEF for :class:`ModelDefinitions` in bitstream ``version``."""
    major, _ = version_tuple(version)
    sized = has_sizes(version)
    sets = [(DS_MARKERSET, _cstr(n) + _I.pack(len(m)) + b"".join(_cstr(x) for x in m))
            for n, m in defs.marker_sets]
    sets += [(DS_RIGIDBODY, _rb_description(d, major)) for d in defs.rigid_bodies]
    sets += [(DS_SKELETON, _cstr(n) + _I.pack(i) + _I.pack(len(b))
              + b"".join(_rb_description(d, major) for d in b)) for n, i, b in defs.skeletons]
    out = _I.pack(len(sets))
    for kind, body in sets:
        out += _I.pack(kind) + (_I.pack(len(body)) if sized else b"") + body
    return packet(NAT_MODELDEF, out)


def _enc_rb(rb):
    return _RB.pack(rb.id, *rb.pos, *rb.rot, rb.error, _i16(rb.params))


def _enc_lm(m):
    return _LM.pack(m.id, *m.pos, m.size, _i16(m.params), m.residual)


def _i16(v):
    v &= 0xFFFF
    return v - 0x10000 if v >= 0x8000 else v


def _enc_channels(item):
    ident, chans = item
    return _I.pack(ident) + _I.pack(len(chans)) + b"".join(
        _I.pack(len(c)) + struct.pack(f"<{len(c)}f", *c) for c in chans)


def encode_frame(frame, version):
    """NAT_FRAMEOFDATA for a :class:`Frame` in bitstream ``version`` (ends with the end-of-data tag)."""
    major, _ = version_tuple(version)
    sized = has_sizes(version)

    def section(items, enc):
        body = b"".join(enc(x) for x in items)
        return _I.pack(len(items)) + (_I.pack(len(body)) if sized else b"") + body

    out = _I.pack(frame.frame_number)
    out += section(frame.marker_sets, lambda ms: _cstr(ms[0]) + _I.pack(len(ms[1]))
                   + b"".join(_V3.pack(*p) for p in ms[1]))
    out += section(frame.unlabeled_markers, lambda p: _V3.pack(*p))
    out += section(frame.rigid_bodies, _enc_rb)
    out += section(frame.skeletons, lambda s: _I.pack(s[0]) + _I.pack(len(s[1]))
                   + b"".join(_enc_rb(b) for b in s[1]))
    if sized:
        out += section(frame.assets, lambda a: _I.pack(a[0]) + _I.pack(len(a[1]))
                       + b"".join(map(_enc_rb, a[1])) + _I.pack(len(a[2])) + b"".join(map(_enc_lm, a[2])))
    out += section(frame.labeled_markers, _enc_lm)
    out += section(frame.force_plates, _enc_channels)
    out += section(frame.devices, _enc_channels)
    out += _SUFFIX_TIME.pack(frame.timecode, frame.timecode_sub, frame.timestamp)
    out += _STAMPS.pack(frame.stamp_camera_mid_exposure, frame.stamp_data_received, frame.stamp_transmit)
    if major >= 4:
        out += _PREC.pack(frame.precision_seconds, frame.precision_fraction)
    out += struct.pack("<h", _i16(frame.params)) + _I.pack(0)
    return packet(NAT_FRAMEOFDATA, out)
