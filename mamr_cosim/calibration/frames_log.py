"""A HIL frame log read on the robot's own clock: when each command took effect, when each pose was taken."""

import bisect
from pathlib import Path

from ..errors import ConfigError
from .logged_run import LoggedRun


def load_frames_log(path, name=None, params=None):
    """A HIL frame log with the robot's own clock: exact times of each command and each pose.

    Every command the device acts on is answered at once by a TELEMETRY stamped with
    the device's clock at that moment (docs/protocol.md), and every periodic sample is
    stamped when it was taken.  So the log gives, on one clock, when each force and
    brake state took effect and when each pose the master saw was measured, free of the
    host's timing jitter.  Used for run folders whose pose came from the device's
    telemetry (virtual robot, odometry); a pose from another source (motion capture)
    has no device timestamp and the run is read on the master's grid instead.

    Parameters
    ----------
    path : str or Path
        ``frames.log`` of a HIL run folder.
    name : str, optional
        Run name (default: the folder's name).
    params : dict, optional
        Plant parameters recorded with the run.

    Returns
    -------
    LoggedRun or None
        None when the log's samples do not carry the device's pose.
    """
    from ..hil import protocol as P
    from ..hil.link import frame_log_error, read_frame_log

    path = Path(path)
    commands = {}
    telemetry = []          # (device time [us, unwrapped], message)
    samples = []            # (telemetry index, (x, y, theta))
    wrap = 0
    last_ts = None
    for n, kind, data in read_frame_log(path):
        if kind == "tx":
            if data.type == P.COMMAND:
                commands[data.seq] = data.fields["F_d"]
        elif kind == "rx":
            for m in data:
                if m.type != P.TELEMETRY:
                    continue
                if last_ts is not None and m.timestamp < last_ts and last_ts - m.timestamp > 1 << 31:
                    wrap += 1 << 32
                last_ts = m.timestamp
                telemetry.append((m.timestamp + wrap, m))
        elif kind == "sample":
            if len(data[1]) < 3:
                raise frame_log_error(path, n, "a sample needs x y theta")
            samples.append((len(telemetry) - 1, tuple(data[1][:3])))
    if len(samples) < 3 or not telemetry:
        raise ConfigError(f"frame log '{path}' holds fewer than 3 samples")
    for i, pose in samples:
        if i < 0:
            return None
        f = telemetry[i][1].fields
        if not P.pose_valid(f["status"]) or any(
                abs(a - b) > 1e-9 for a, b in zip(pose, (f["x"], f["y"], f["theta"]), strict=True)):
            return None
    first = samples[0][0]
    # the outputs in force from each telemetry on (the device answers each change at once)
    times, cmd = [], []
    for ts, m in telemetry[first:]:
        c = P.applied_outputs(m.fields["status"], commands.get(m.fields["last_seq"], 0.0))
        t = (ts - telemetry[first][0]) * 1e-6
        if times and t <= times[-1]:
            cmd[-1] = c                 # same microsecond: the later state wins
            continue
        times.append(t)
        cmd.append(c)
    t0 = telemetry[first][0]
    index = {first + k: bisect.bisect_right(times, (ts - t0) * 1e-6 + 1e-12) - 1
             for k, (ts, _) in enumerate(telemetry[first:])}
    sample_at, pose, seen = [], [], set()
    for i, p in samples:
        j = index[i]
        if j in seen:               # a stale sample: the same measurement twice
            continue
        seen.add(j)
        sample_at.append(j)
        pose.append(p)
    last = sample_at[-1]
    return LoggedRun(name or path.parent.name, times[:last + 1], [c[0] for c in cmd[:last]],
                     [c[1] for c in cmd[:last]], [c[2] for c in cmd[:last]], sample_at, pose,
                     dict(params or {}), str(path), 0.0, "device")
