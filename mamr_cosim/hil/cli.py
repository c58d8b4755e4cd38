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
    vr.set_defaults(func=cmd_virtual_robot)
    return vr


def _params(items):
    from dataclasses import fields

    from ..model import ParameterError, PlantParams

    known = {f.name for f in fields(PlantParams)}
    values = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in known:
            raise ConfigError(f"--set '{item}' must be NAME=VALUE, NAME one of {', '.join(sorted(known))}")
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

    params = _params(args.set)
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
        elif event == "exit":
            print(f"virtual-robot: exit after {data['t']:.1f} s; device counters {data['counters']}; "
                  f"faults {data['faults']}", file=sys.stderr, flush=True)

    try:
        serve_pty(params, faults, report, noise=noise)
    finally:
        if events is not None:
            events.close()
    return 0
