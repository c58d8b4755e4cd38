"""``mamr-cosim virtual-robot``: the device emulator on a pseudo-terminal."""

import json
import sys
import time

from ..errors import ConfigError


def add_virtual_robot_parser(sub):
    vr = sub.add_parser("virtual-robot",
                        help="emulate the robot on a pseudo-terminal (prints the port path first)",
                        description="Run the plant model in real time behind the device protocol on a new "
                                    "pseudo-terminal. The first line on stdout is the port path; give it to "
                                    "'mamr-cosim run --plant PATH'. Events go to stderr. Stop with Ctrl-C.")
    vr.add_argument("--drop", type=float, default=0.0, metavar="RATE", help="drop bytes at this rate (0..1)")
    vr.add_argument("--corrupt", type=float, default=0.0, metavar="RATE",
                    help="corrupt bytes at this rate (0..1)")
    vr.add_argument("--delay", type=float, default=0.0, metavar="RATE",
                    help="delay bytes (and all after them) at this rate (0..1)")
    vr.add_argument("--delay-time", type=float, default=0.02, metavar="S",
                    help="how long a delayed byte is held [s] (default %(default)s)")
    vr.add_argument("--fault-dir", default="both", choices=["both", "tx", "rx"],
                    help="which direction the byte faults hit: tx = device to host (default %(default)s)")
    vr.add_argument("--stop-after", type=float, metavar="S",
                    help="stop answering (and listening) this many seconds after start")
    vr.add_argument("--reset-at", type=float, metavar="S",
                    help="reboot the device this many seconds after start")
    vr.add_argument("--seed", type=int, default=0, help="seed of the fault injection (default %(default)s)")
    vr.add_argument("--events", metavar="FILE",
                    help="also write every event (each actuation too) as JSON lines")
    vr.add_argument("--pose-noise", type=float, default=0.0, metavar="M",
                    help="standard deviation of the reported x and y [m] (Gaussian, seeded by --seed)")
    vr.add_argument("--heading-noise", type=float, default=0.0, metavar="DEG",
                    help="standard deviation of the reported heading [deg] (Gaussian, seeded by --seed)")
    vr.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a plant model parameter of the emulated robot, e.g. mu_k=0.5 (repeatable)")
    mc = vr.add_argument_group("motion capture (the robot then reports no pose, as the paper's firmware)")
    mc.add_argument("--natnet", metavar="HOST:PORT",
                    help="also act as Motive: answer NatNet on this command port and stream rigid body "
                         "'MAMR' (ID 1); e.g. 127.0.0.1:1510")
    mc.add_argument("--mocap-rate", type=float, default=120.0, metavar="HZ",
                    help="NatNet frames per second (default %(default)s)")
    mc.add_argument("--mocap-latency", type=float, default=0.004, metavar="S",
                    help="mid-exposure to transmit time of every frame [s] (default %(default)s)")
    mc.add_argument("--mocap-noise", type=float, default=0.0, metavar="M",
                    help="position noise, standard deviation per axis [m] (default 0)")
    mc.add_argument("--mocap-heading-noise", type=float, default=0.0, metavar="DEG",
                    help="heading noise, standard deviation [deg] (default 0)")
    mc.add_argument("--mocap-dropout", type=float, default=0.0, metavar="RATE",
                    help="probability that a frame is not sent (0..1)")
    mc.add_argument("--mocap-stop-after", type=float, metavar="S",
                    help="stop streaming frames this many seconds after the first NatNet client connects")
    mc.add_argument("--mocap-multicast", metavar="GROUP",
                    help="stream to this multicast group instead of unicast")
    mc.add_argument("--obstacle", action="append", default=[], metavar="SPEC",
                    help="stream an obstacle body too: circle:X,Y,R or box:X,Y,W,H,DEG, moving with @VX,VY "
                         "(named o1, o2, ... as in 'run'; repeatable; its clock starts at the first "
                         "NatNet connect)")
    mc.add_argument("--obstacle-path", action="append", default=[], metavar="NAME=FILE.csv",
                    help="stream an obstacle body on the path of FILE.csv (t,x,y,theta), "
                         "NAME[:circle:R|:box:W,H] as in 'run' (repeatable)")
    mc.add_argument("--natnet-version", default="4.1", choices=["3.0", "3.1", "4.0", "4.1"],
                    help="NatNet bitstream version of the frames (default %(default)s)")
    vr.set_defaults(func=cmd_virtual_robot)
    return vr


def _natnet_options(args, report):
    """NatNetServer keyword arguments from ``--natnet`` and the ``--mocap-*`` options (None without)."""
    import math

    if args.natnet is None:
        if args.obstacle or args.obstacle_path:
            raise ConfigError("--obstacle and --obstacle-path stream obstacle bodies over NatNet: "
                              "give --natnet")
        return None
    host, sep, port = args.natnet.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--natnet '{args.natnet}' must be HOST:PORT, e.g. 127.0.0.1:1510")
    if not (math.isfinite(args.mocap_rate) and args.mocap_rate > 0):
        raise ConfigError(f"--mocap-rate must be positive (got {args.mocap_rate})")
    for name in ("mocap_latency", "mocap_noise", "mocap_heading_noise"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"--{name.replace('_', '-')} must be zero or positive (got {v})")
    if not 0.0 <= args.mocap_dropout <= 1.0:
        raise ConfigError(f"--mocap-dropout must be between 0 and 1 (got {args.mocap_dropout})")
    if args.mocap_stop_after is not None and not args.mocap_stop_after >= 0:
        raise ConfigError(f"--mocap-stop-after must be zero or positive (got {args.mocap_stop_after})")
    return {"host": host, "port": int(port), "rate": args.mocap_rate, "latency": args.mocap_latency,
            "noise": args.mocap_noise, "heading_noise": math.radians(args.mocap_heading_noise),
            "dropout": args.mocap_dropout, "seed": args.seed, "multicast": args.mocap_multicast,
            "version": args.natnet_version, "stop_after": args.mocap_stop_after,
            "on_stop": lambda t: report("mocap-stopped", t=t), "obstacles": _obstacles(args)}


def _obstacles(args):
    """The obstacle bodies of ``--obstacle`` (``o1``, ``o2``, ...) and ``--obstacle-path``."""
    from ..model.obstacles import parse_obstacle
    from ..parking.obstacle_path import parse_obstacle_path

    out = [parse_obstacle(spec, name=f"o{i + 1}") for i, spec in enumerate(args.obstacle)]
    out += [parse_obstacle_path(text) for text in args.obstacle_path]
    names = [o.name for o in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice or "MAMR" in names:
        raise ConfigError(f"obstacle name {', '.join(twice or ['MAMR'])} given twice (MAMR is the robot's)")
    return out


def plant_params(items):
    """PlantParams from ``--set NAME=VALUE`` items (virtual-robot and pil).

    Parameters
    ----------
    items : list of str
        ``NAME=VALUE`` strings, NAME a PlantParams field.

    Raises
    ------
    ConfigError
        For an unknown name, a value that is not a number or an invalid parameter set.
    """
    from dataclasses import fields

    from ..model import ParameterError, PlantParams

    known = {f.name: f.type for f in fields(PlantParams)}
    values = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in known:
            raise ConfigError(f"--set '{item}' must be NAME=VALUE, NAME one of {', '.join(sorted(known))}")
        if known[name] in (str, "str"):
            values[name] = value
            continue
        try:
            values[name] = float(value)
        except ValueError:
            raise ConfigError(f"--set '{item}': {value!r} is not a number") from None
    try:
        return PlantParams(**values)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def cmd_virtual_robot(args):
    import math

    from .virtual import Faults, PoseNoise, serve_pty

    params = plant_params(args.set)
    for name in ("stop_after", "reset_at", "delay_time"):
        v = getattr(args, name)
        if v is not None and not v >= 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be zero or positive (got {v})")
    try:
        faults = Faults(drop=args.drop, corrupt=args.corrupt, delay=args.delay, delay_time=args.delay_time,
                        direction=args.fault_dir, stop_after=args.stop_after, reset_at=args.reset_at,
                        seed=args.seed)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    noise = None
    if args.pose_noise or args.heading_noise:
        try:
            noise = PoseNoise(args.pose_noise, math.radians(args.heading_noise), args.seed)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    events = open(args.events, "w", buffering=1) if args.events else None

    def report(event, **data):
        if events is not None:
            events.write(json.dumps({"event": event, "wall": time.time(), **data}) + "\n")
        if event == "safe":
            why = (f"no valid command for {data['watchdog_ms']:g} ms" if data["reason"] == "watchdog"
                   else "commanded by the host")
            print(f"virtual-robot: t={data['t']:.3f} s: SAFE STATE entered ({why}): "
                  "motor off, both brakes on", file=sys.stderr, flush=True)
        elif event == "armed":
            print(f"virtual-robot: t={data['t']:.3f} s: armed (watchdog {data['watchdog_ms']:g} ms)",
                  file=sys.stderr, flush=True)
        elif event in ("silent", "reset"):
            what = "stopped answering" if event == "silent" else "device reset"
            print(f"virtual-robot: t={data['t']:.3f} s: fault injected: {what}", file=sys.stderr, flush=True)
        elif event == "mocap-stopped":
            print(f"virtual-robot: t={data['t']:.3f} s: fault injected: NatNet stream stopped",
                  file=sys.stderr, flush=True)
        elif event == "exit":
            print(f"virtual-robot: exit after {data['t']:.1f} s; device counters {data['counters']}; "
                  f"faults {data['faults']}", file=sys.stderr, flush=True)

    natnet = _natnet_options(args, report)
    try:
        serve_pty(params, faults, report, natnet=natnet, noise=noise)
    except OSError as exc:
        if natnet is None:
            raise
        raise ConfigError(f"--natnet {args.natnet}: cannot serve NatNet there: {exc.strerror}") from None
    finally:
        if events is not None:
            events.close()
    return 0


def add_mocap_parsers(sub):
    """``mocap-check`` and ``calibrate-pose``: what a user runs on the rig before a session."""
    mc = sub.add_parser("mocap-check", help="what Motive streams over NatNet: bodies, rate, latency, pose",
                        description="Connect to Motive (or virtual-robot --natnet), listen for --seconds and "
                                    "report the rigid bodies, the frame rate, the latency, lost frames and "
                                    "the named body's pose in the plane (see docs/rig.md).")
    mc.add_argument("url", help="natnet://HOST[:PORT][?body=NAME_OR_ID&up=y|z&multicast=GROUP&local=IP"
                                "&offset=DX,DY&heading=DEG]")
    mc.add_argument("--seconds", type=float, default=2.0, help="how long to listen (default %(default)s)")
    mc.add_argument("--json", action="store_true", help="print the report as one JSON object")
    mc.set_defaults(func=cmd_mocap_check)
    cp = sub.add_parser("calibrate-pose", help="rigid body pivot and heading offsets from a known robot pose",
                        description="Place the robot at a known pose (e.g. its centre of mass on a floor "
                                    "mark, facing +x), then run this: it averages the rigid body's pose for "
                                    "--seconds and prints the offset and heading that make the pose source "
                                    "report the known pose, as a ready --pose URL.")
    cp.add_argument("url", help="natnet://HOST[:PORT]?body=NAME_OR_ID[&up=y|z...]")
    cp.add_argument("--at", required=True, metavar="X,Y,DEG", help="the robot's known pose (metres, degrees)")
    cp.add_argument("--seconds", type=float, default=1.0, help="how long to average (default %(default)s)")
    cp.add_argument("--json", action="store_true", help="print the result as one JSON object")
    cp.set_defaults(func=cmd_calibrate_pose)


def _seconds(v):
    import math

    if not (math.isfinite(v) and 0 < v <= 3600):
        raise ConfigError(f"--seconds must be between 0 and 3600 (got {v})")
    return v


def cmd_mocap_check(args):
    from .mocap_check import mocap_check

    r = mocap_check(args.url, _seconds(args.seconds))
    if args.json:
        print(json.dumps(r))
    else:
        bodies = ", ".join(f"'{b['name']}' (ID {b['id']}{'' if b['seen'] else ', not in the frames'})"
                           for b in r["bodies"]) or "none"
        print(f"{r['server']}, NatNet {r['natnet_version']}: rigid bodies {bodies}")
        lat = (f"latency p50 {r['latency_p50_ms']} ms, p99 {r['latency_p99_ms']} ms"
               if r["latency_p50_ms"] is not None else "no latency stamps")
        rate = f"{r['rate_hz']:g} Hz" if r["rate_hz"] is not None else "no rate: fewer than 2 frames"
        print(f"{r['frames']} frame{'' if r['frames'] == 1 else 's'} in {r['seconds']:g} s ({rate}), {lat}, "
              f"{r['lost_frames']} lost, {r['rejected_packets']} rejected (other senders), "
              f"{r['bad_packets']} unreadable")
        if "body" in r:
            if r["x"] is None:
                print(f"'{r['body']}': NOT tracked")
            else:
                print(f"'{r['body']}': x {r['x']:.4f} m, y {r['y']:.4f} m, theta {r['theta_deg']:.2f} deg"
                      f"{'' if r['tracked'] else ' (last tracked pose; tracking lost now)'}")
    return 0 if r.get("tracked", True) else 1


def cmd_calibrate_pose(args):
    import math

    from .mocap_check import calibrate_pose

    try:
        x, y, deg = (float(v) for v in args.at.split(","))
    except ValueError:
        raise ConfigError(f"--at '{args.at}' must be X,Y,DEG") from None
    cal, n, url = calibrate_pose(args.url, (x, y, math.radians(deg)), _seconds(args.seconds))
    if args.json:
        print(json.dumps({"offset": [cal.dx, cal.dy], "heading_deg": math.degrees(cal.heading), "samples": n,
                          "url": url}))
    else:
        print(f"from {n} frames: offset {cal.dx:+.4f}, {cal.dy:+.4f} m (body frame), heading "
              f"{math.degrees(cal.heading):+.3f} deg\n--pose '{url}'")
    return 0
