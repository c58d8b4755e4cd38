"""The ``natnet://`` URL of a pose source, parsed and checked (docs/rig.md).

``natnet://HOST[:PORT]?body=NAME_OR_ID[&up=y|z][&multicast=GROUP][&local=IP][&timeout=S]
[&offset=DX,DY][&heading=DEG][&obstacles=NAME:circle:R,NAME:box:W,H,...]``: the obstacles
are other rigid bodies of the same frames, by name, with their shapes
(:func:`parse_obstacle_bodies`).
"""

import math
import socket
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlsplit

from ..errors import ConfigError
from . import natnet as N
from .motive_frame import Calibration
from .natnet_tracker import DEFAULT_TIMEOUT

_QUERY_KEYS = ("body", "up", "multicast", "local", "timeout", "offset", "heading", "obstacles")


@dataclass
class NatNetConfig:
    """A parsed ``natnet://`` URL."""

    url: str
    host: str
    port: int = N.COMMAND_PORT
    body: str = None
    up: str = "y"
    multicast: str = None
    local: str = None
    timeout: float = DEFAULT_TIMEOUT
    calibration: Calibration = None
    obstacles: tuple = ()


def parse_url(url, need_body=True):
    """:class:`NatNetConfig` of a ``natnet://`` URL; ConfigError (one line) for a bad one."""
    text = str(url)
    parts = urlsplit(text)
    if parts.scheme != "natnet" or not parts.hostname:
        raise ConfigError(f"pose source '{text}' must look like natnet://HOST[:PORT]?body=NAME_OR_ID")
    try:
        port = parts.port or N.COMMAND_PORT
    except ValueError:
        raise ConfigError(f"pose source '{text}': the port is not a number from 1 to 65535") from None
    q = dict(parse_qsl(parts.query, keep_blank_values=True))
    unknown = sorted(set(q) - set(_QUERY_KEYS))
    if unknown:
        raise ConfigError(f"pose source '{text}': unknown option(s) {', '.join(unknown)} "
                          f"(known: {', '.join(_QUERY_KEYS)})")
    cfg = NatNetConfig(text, parts.hostname, port, body=q.get("body") or None)
    if need_body and cfg.body is None:
        raise ConfigError(f"pose source '{text}' names no rigid body; add ?body=NAME_OR_ID")
    cfg.up = q.get("up", "y").lower()
    if cfg.up not in ("y", "z"):
        raise ConfigError(f"pose source '{text}': up must be y or z (got {q['up']!r})")
    if "multicast" in q:
        cfg.multicast = q["multicast"] or N.MULTICAST_GROUP
        _check_ip(text, "multicast", cfg.multicast)
        if not 224 <= int(cfg.multicast.split(".")[0]) <= 239:
            raise ConfigError(f"pose source '{text}': {cfg.multicast} is not a multicast group "
                              "(224.x to 239.x)")
    if "local" in q:
        cfg.local = q["local"]
        _check_ip(text, "local", cfg.local)

    def number(key, default):
        try:
            v = float(q.get(key, default))
        except ValueError:
            raise ConfigError(f"pose source '{text}': {key}={q[key]!r} is not a number") from None
        if not math.isfinite(v):
            raise ConfigError(f"pose source '{text}': {key} must be finite")
        return v

    cfg.timeout = number("timeout", DEFAULT_TIMEOUT)
    if not cfg.timeout > 0:
        raise ConfigError(f"pose source '{text}': timeout must be positive (got {cfg.timeout:g})")
    dx = dy = 0.0
    if "offset" in q:
        try:
            dx, dy = (float(v) for v in q["offset"].split(","))
        except ValueError:
            raise ConfigError(f"pose source '{text}': offset must be DX,DY in metres "
                              f"(got {q['offset']!r})") from None
    cfg.calibration = Calibration(dx, dy, math.radians(number("heading", 0.0)))
    if "obstacles" in q:
        try:
            cfg.obstacles = tuple(parse_obstacle_bodies(q["obstacles"]))
        except ValueError as exc:
            raise ConfigError(f"pose source '{text}': {exc}") from None
        if cfg.body is not None and any(s.name == cfg.body for s in cfg.obstacles):
            raise ConfigError(f"pose source '{text}': the robot's body '{cfg.body}' is named as an obstacle")
    return cfg


def parse_obstacle_bodies(text):
    """The tracked bodies of ``NAME:circle:R,NAME:box:W,H,...`` (a box's size has a comma too).

    Parameters
    ----------
    text : str
        The ``obstacles`` option.

    Returns
    -------
    list of TrackedShape

    Raises
    ------
    ObstacleError
        A ``ValueError``, one line: an unknown shape, a wrong count, a name twice.
    """
    from ..model.movers import parse_movers
    from ..model.obstacles import ObstacleError

    entries = []
    for token in str(text).split(","):
        if ":" in token or not entries:
            entries.append(token)
        else:
            entries[-1] += "," + token
    if not any(e.strip() for e in entries):
        raise ObstacleError("obstacles= names no body (NAME:circle:R or NAME:box:W,H, comma-separated)")
    return parse_movers(";".join(entries))


def _check_ip(text, key, value):
    try:
        socket.inet_aton(value)
        if value.count(".") != 3:
            raise OSError
    except OSError:
        raise ConfigError(f"pose source '{text}': {key}={value!r} is not an IPv4 address") from None
