"""``mamr-cosim pil``: the firmware binary in simavr, a rig emulator around it, the pose over NatNet."""

import math
import signal
import sys
import threading
from pathlib import Path

from ..errors import ConfigError


def add_pil_parser(sub):
    pil = sub.add_parser(
        "pil", help="run the firmware in simavr with a rig emulator (prints the port path first)",
        description="Processor in the loop: the firmware ELF for the Uno runs on a simulated ATmega328P "
                    "(simavr) in real time, its UART on a new pseudo-terminal. A rig emulator turns its "
                    "motor and brake pins into the plant model's inputs and streams the model's pose over "
                    "NatNet as Motive would. The first line on stdout is the port path; give it to "
                    "'mamr-cosim run --plant PATH --pose natnet://HOST:PORT?body=MAMR'. Stop with Ctrl-C.")
    pil.add_argument("--natnet", metavar="HOST:PORT",
                     help="act as Motive: answer NatNet on this command port and stream rigid body 'MAMR' "
                          "(ID 1); e.g. 127.0.0.1:1510. Without it only the pins drive the model")
    pil.add_argument("--elf", metavar="PATH",
                     help="firmware ELF (default: the shipped firmware, built with make into the per-user "
                          "cache when stale)")
    pil.add_argument("--fast", action="store_true",
                     help="run the MCU as fast as the host allows instead of in real time")
    pil.add_argument("--mocap-rate", type=float, default=120.0, metavar="HZ",
                     help="NatNet frames per second (default %(default)s)")
    pil.add_argument("--mocap-latency", type=float, default=0.004, metavar="S",
                     help="mid-exposure to transmit time of every frame [s] (default %(default)s)")
    pil.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="a plant model parameter of the emulated rig, e.g. mu_k=0.5 (repeatable)")
    pil.set_defaults(func=cmd_pil)
    return pil


def _natnet_address(text):
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--natnet '{text}' must be HOST:PORT, e.g. 127.0.0.1:1510")
    return host, int(port)


def cmd_pil(args):
    from .cli import plant_params
    from .pil import RigEmulator, build

    params = plant_params(args.set)
    natnet = _natnet_address(args.natnet) if args.natnet else None
    if not (math.isfinite(args.mocap_rate) and args.mocap_rate > 0):
        raise ConfigError(f"--mocap-rate must be positive (got {args.mocap_rate})")
    if not (math.isfinite(args.mocap_latency) and args.mocap_latency >= 0):
        raise ConfigError(f"--mocap-latency must be zero or positive (got {args.mocap_latency})")
    elf, harness = build()
    if args.elf:
        elf = Path(args.elf)
        if not elf.is_file():
            raise ConfigError(f"--elf {args.elf}: no such file")
    done = threading.Event()
    rig = RigEmulator(elf, harness, params, realtime=not args.fast)
    server = None
    try:
        if natnet is not None:
            from .natnet_server import NatNetServer

            try:
                server = NatNetServer(host=natnet[0], port=natnet[1], rate=args.mocap_rate,
                                      latency=args.mocap_latency, source=lambda: rig.pose()[1:]).start()
            except OSError as exc:
                raise ConfigError(f"--natnet {args.natnet}: cannot serve NatNet there: "
                                  f"{exc.strerror}") from None
        print(rig.port, flush=True)
        pace = "as fast as possible" if args.fast else "real time"
        print(f"pil: {elf} on a simulated atmega328p at 16 MHz ({pace}), UART0 on {rig.port}"
              + (f", NatNet on {args.natnet}" if natnet else ""), file=sys.stderr, flush=True)
        old = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            while not done.wait(0.2):
                if rig.proc.poll() is not None:
                    break
        finally:
            for s, h in old.items():
                signal.signal(s, h)
    finally:
        if server is not None:
            server.stop()
        stats = rig.close() or {}
    t, x, y, th = rig.pose()
    print(f"pil: exit after {t:.1f} s of MCU time; {rig.pin_changes} pin changes; final pose "
          f"[{x:.3f}, {y:.3f}, {math.degrees(th):.1f} deg]; simavr speed {stats.get('speed', '?')} x real "
          f"time; host stalls slipped the MCU clock by {stats.get('slipped_ms', '?')} ms in all, "
          f"{stats.get('max_lag_ms', '?')} ms at most", file=sys.stderr,
          flush=True)
    return 0
