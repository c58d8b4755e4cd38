"""Looking at what Motive streams without a run: ``mamr-cosim mocap-check`` and ``calibrate-pose``."""

import math
import time
from urllib.parse import parse_qsl, urlsplit

from ..errors import CosimError
from .motive_frame import Calibration, motive_to_plane
from .natnet_client import NatNetClient
from .natnet_tracker import PoseTracker, select_body
from .natnet_url import parse_url


def _listen(url, seconds, clock, on_frame=None, need_body=False):
    """Connect, receive for ``seconds``; (cfg, client, tracker, body) with the client closed."""
    cfg = parse_url(url, need_body=need_body)
    client = NatNetClient(cfg, clock)
    try:
        client.connect()
        body = select_body(client.models, cfg.body, cfg.url) if cfg.body else (None, None)
        tracker = PoseTracker(body[0], body[1], cfg.up, cfg.calibration, cfg.timeout,
                              client.info.clock_frequency, client.where)
        client.tracker = tracker
        client.on_frame = on_frame
        client.start()
        time.sleep(seconds)
    finally:
        client.close()
    return cfg, client, tracker, body


def mocap_check(url, seconds=2.0, clock=time.monotonic):
    """What Motive streams, for ``mamr-cosim mocap-check``: bodies, rate, latency, the body's plane pose.

    Returns
    -------
    dict
        ``bodies`` (name, id, seen in the frames), ``frames``, ``rate_hz``, latency
        percentiles, ``lost_frames``, ``rejected_packets``, ``bad_packets``, and for the
        URL's body ``x``, ``y`` [m], ``theta_deg`` (calibrated; None when not tracked).
    """
    cfg, client, tracker, (body_id, body_name) = _listen(url, seconds, clock)
    s = tracker.stats()
    out = {"server": client.info.name, "natnet_version": ".".join(str(v) for v in client.version),
           "bodies": [{"name": d.name, "id": d.id, "seen": d.id in tracker.bodies_seen}
                      for d in client.models.rigid_bodies],
           "seconds": seconds}
    out.update({k: s[k] for k in ("frames", "rate_hz", "latency_p50_ms", "latency_p99_ms", "lost_frames",
                                  "untracked_frames", "rejected_packets", "bad_packets")})
    if body_name is not None:
        good = tracker.good
        out.update({"body": body_name, "body_id": body_id, "tracked": tracker.state == "ok"})
        if good is not None:
            (x, y, th), rx = good[0], good[1]
            out.update({"x": x, "y": y, "theta_deg": math.degrees(th),
                        "pose_age_ms": round(1e3 * (clock() - rx + good[2]), 3)})
        else:
            out.update({"x": None, "y": None, "theta_deg": None, "pose_age_ms": None})
    return out


def calibrate_pose(url, known, seconds=1.0, clock=time.monotonic):
    """Calibration that maps the rigid body onto the robot placed at ``known`` (x, y, theta).

    Averages the rigid body's uncalibrated plane pose over ``seconds`` (heading as a
    circular mean) and returns ``(Calibration, samples, url)``: the URL with ``offset``
    and ``heading`` set to the result.
    """
    raw = []
    cfg = parse_url(url)

    def take(frame, rx):
        rb = frame.rigid_body(body[0]) if body[0] is not None else None
        if rb is not None and rb.tracking_valid:
            raw.append(motive_to_plane(rb.pos, rb.rot, cfg.up))

    body = [None]
    client = NatNetClient(cfg, clock)
    try:
        client.connect()
        body = select_body(client.models, cfg.body, cfg.url)
        client.on_frame = take
        client.start()
        time.sleep(seconds)
    finally:
        client.close()
    if not raw:
        raise CosimError(f"{client.where}: rigid body '{body[1]}' (ID {body[0]}) was not tracked in "
                         f"{seconds:g} s; nothing to calibrate from")
    n = len(raw)
    mean = (sum(p[0] for p in raw) / n, sum(p[1] for p in raw) / n,
            math.atan2(sum(math.sin(p[2]) for p in raw), sum(math.cos(p[2]) for p in raw)))
    cal = Calibration.from_known_pose(mean, known)
    parts = urlsplit(cfg.url)
    q = [(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True) if k not in ("offset", "heading")]
    q += [("offset", f"{cal.dx:.4f},{cal.dy:.4f}"), ("heading", f"{math.degrees(cal.heading):.3f}")]
    new_url = f"natnet://{parts.netloc}?" + "&".join(f"{k}={v}" for k, v in q)
    return cal, n, new_url
