"""Processor in the loop: the firmware binary on a simulated ATmega328P (simavr), with a rig emulator.

``firmware/pil/mamr_pil.c`` (a small C program on libsimavr, built by ``make -C firmware pil``)
runs the ELF that would be flashed on the Uno and reports what the MCU drives on the motor and
brake pins, stamped with the simulated MCU cycle.  This module

- builds the firmware and the harness (:func:`build`) from the shipped sources
  (:func:`firmware_dir`) into the per-user cache (:func:`build_dir`),
- drives the harness in lock step, in MCU time, for the firmware tests (:class:`LockstepMcu`),
- turns pin states into plant inputs (:func:`plant_inputs`: duty and direction to a force through
  the drive model, brake pins to brakes) and steps :class:`~mamr_cosim.model.Plant` along the MCU's
  time (:class:`RigEmulator`), with the UART on a pseudo-terminal the master opens as the robot's
  serial port.

The harness's output lines are documented in docs/firmware.md.
"""

import hashlib
import math
import shutil
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

from ..cache import cache_dir
from ..errors import ConfigError, CosimError
from ..model import Plant, PlantParams
from ..shipped import firmware_source
from . import protocol as P

#: the Uno's clock [Hz]
F_CPU = 16_000_000
#: full-scale value of the PWM duty (analogWrite, 8-bit Timer1)
PWM_FULL = 255
#: the pin level that puts a brake on (the sketch's BRAKE_ON = HIGH: energise-to-brake solenoids; an
#: undriven pin, "z" or "u", leaves the MOSFET gate to its pull-down: brake off)
BRAKE_ON_LEVEL = "1"


def firmware_dir():
    """The firmware's source folder: a checkout's ``firmware/``, or the installed wheel's copy.

    Raises
    ------
    ConfigError
        Neither holds it (:func:`mamr_cosim.shipped.firmware_source`).
    """
    return firmware_source()


def sources_hash(firmware=None):
    """Short SHA-256 of the firmware's sources (every file but ``build/``): names a build of them."""
    fw = Path(firmware) if firmware else firmware_dir()
    h = hashlib.sha256()
    for f in sorted(p for p in fw.rglob("*") if p.is_file() and "build" not in p.relative_to(fw).parts):
        h.update(f.relative_to(fw).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def build_dir(firmware=None):
    """Where :func:`build` puts the firmware built from ``firmware``: ``<cache>/firmware/<sources hash>``.

    The per-user cache (:func:`mamr_cosim.cache.cache_dir`), never the source folder (read-only in
    site-packages) or the current folder.
    """
    return cache_dir() / "firmware" / sources_hash(firmware)


def build(firmware=None):
    """Build the firmware ELF and the harness (``make -C FIRMWARE BUILD=DIR all pil``) if they are stale.

    Parameters
    ----------
    firmware : path, optional
        The firmware source folder (default :func:`firmware_dir`).

    Returns
    -------
    (Path, Path)
        ``mamr_hil.elf`` and ``mamr_pil`` in :func:`build_dir`.

    Raises
    ------
    ConfigError
        When ``make`` or the AVR toolchain is missing or the build fails (with make's last lines).
    """
    fw = Path(firmware) if firmware else firmware_dir()
    if shutil.which("make") is None or shutil.which("avr-gcc") is None:
        raise ConfigError("building the firmware needs make and avr-gcc: apt-get install -y gcc-avr avr-libc "
                          "arduino-core-avr simavr libsimavr-dev libsimavrparts1")
    out = build_dir(fw)
    out.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["make", "-C", str(fw), f"BUILD={out}", "all", "pil"], capture_output=True, text=True)
    if r.returncode != 0:
        tail = " | ".join((r.stdout + r.stderr).strip().splitlines()[-3:])
        raise ConfigError(f"firmware build failed: {tail}")
    return out / "mamr_hil.elf", out / "mamr_pil"


def avr_size(elf):
    """(flash, ram) bytes of an AVR ELF: .text + .data, and .data + .bss (``avr-size -A``)."""
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    sec = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    return sec.get(".text", 0) + sec.get(".data", 0), sec.get(".data", 0) + sec.get(".bss", 0)


@dataclass(frozen=True)
class Pins:
    """What the MCU drives, as the harness reports it (docs/firmware.md).

    ``pwm`` is the duty on D10 in 1/255 (an int) or ``"z"``/``"u"`` for an input pin; ``dir``,
    ``brake_1`` and ``brake_2`` are ``"0"``/``"1"`` when driven, ``"z"``/``"u"`` when inputs.
    """

    cycle: int
    pwm: object
    dir: str
    brake_1: str
    brake_2: str

    @classmethod
    def parse(cls, fields):
        c, pwm, d, b1, b2 = fields
        return cls(int(c), int(pwm) if pwm.isdigit() else pwm, d, b1, b2)

    @property
    def t(self):
        """MCU time [s]."""
        return self.cycle / F_CPU

    @property
    def duty(self):
        """Signed duty in [-1, 1] (DIR high = forward); 0 while the PWM pin is not driven."""
        if not isinstance(self.pwm, int):
            return 0.0
        return (self.pwm / PWM_FULL) * (1.0 if self.dir == "1" else -1.0)

    @property
    def brakes(self):
        """(brake_1, brake_2) on, with the paper's wiring (:data:`BRAKE_ON_LEVEL`)."""
        return self.brake_1 == BRAKE_ON_LEVEL, self.brake_2 == BRAKE_ON_LEVEL


def plant_inputs(pins, F_max):
    """The plant's inputs for a pin state: (force command [N], brake_1, brake_2).

    The force is ``duty * F_max`` with the sign of DIR; :meth:`Plant.step` applies the drive
    model (``motor_force``: dead zone, then saturation at ``F_max``).
    """
    b1, b2 = pins.brakes
    return pins.duty * F_max, b1, b2


class PinDrivenPlant:
    """The plant model driven by the MCU's pins along the MCU's time.

    Between pin changes the inputs are constant (:func:`plant_inputs` of the last pin state), as the
    motor driver and the brakes see them; :meth:`advance` integrates up to an MCU time.
    """

    def __init__(self, params=None, pose=(0.0, 0.0, 0.0)):
        self.params = params or PlantParams()
        self.plant = Plant(self.params, *pose)
        self.t = 0.0
        self.inputs = (0.0, False, False)

    def advance(self, t):
        """Step the model to MCU time ``t`` [s] with the current inputs."""
        dt = t - self.t
        if dt > 0.0:
            self.plant.step(*self.inputs, dt)
            self.t = t

    def apply(self, pins):
        """A pin change at ``pins.cycle``: advance to it, then take its inputs."""
        self.advance(pins.t)
        self.inputs = plant_inputs(pins, self.params.F_max)

    def place(self, t, x, y, theta):
        """Put the robot at rest at a pose at MCU time ``t``."""
        self.advance(t)
        self.plant.reset(x, y, theta)


@dataclass(frozen=True)
class UartFrame:
    """Bytes the MCU sent up to a frame delimiter, with the cycles of the first and last byte."""

    first: int
    last: int
    data: bytes

    def message(self):
        """The decoded message (raises :class:`~mamr_cosim.hil.protocol.ProtocolError`)."""
        return P.decode_frame(self.data[:-1] if self.data.endswith(b"\x00") else self.data)


class LockstepMcu:
    """The firmware in simavr, advanced only when asked: MCU-time tests with no wall clock in them.

    Parameters
    ----------
    elf, harness : path
        Firmware ELF and ``mamr_pil``.
    trace_rx : bool
        Also record the cycle of every byte the UART hands the firmware (``rx_cycles``).
    """

    def __init__(self, elf, harness, trace_rx=False):
        cmd = [str(harness), str(elf)] + (["--trace-rx"] if trace_rx else [])
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, bufsize=1)
        self.cycle = 0
        self.pins = []          # every Pins, in order
        self.frames = []        # every UartFrame, in order
        self.rx_cycles = []
        self._read_until(lambda kind: kind == "pins")

    def _read_until(self, done):
        while True:
            line = self.proc.stdout.readline()
            if not line:
                raise CosimError("PIL harness ended")
            kind, *f = line.split()
            if kind == "pins":
                self.pins.append(Pins.parse(f))
            elif kind == "uart":
                self.frames.append(UartFrame(int(f[0]), int(f[1]), bytes.fromhex(f[2])))
            elif kind == "rxc":
                self.rx_cycles.append(int(f[0]))
            elif kind in ("at", "reset"):
                self.cycle = int(f[0])
            elif kind == "crashed":
                raise CosimError(f"the simulated MCU crashed at cycle {f[0]}")
            if done(kind):
                return f

    def _cmd(self, line, reply):
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self._read_until(lambda kind: kind == reply)

    def run(self, cycles):
        """Advance the MCU by ``cycles``."""
        self._cmd(f"run {int(cycles)}", "at")

    def run_us(self, us):
        """Advance the MCU by ``us`` microseconds."""
        self.run(round(us * F_CPU / 1e6))

    def send(self, data):
        """Put bytes on the MCU's RX line now (they arrive one UART byte time apart)."""
        self.proc.stdin.write(f"send {bytes(data).hex()}\n")
        self.proc.stdin.flush()

    def reset(self):
        """Pulse RESET (as the Uno's DTR does when the host opens the port)."""
        self._cmd("reset", "reset")
        self._read_until(lambda kind: kind == "pins")

    def stack(self):
        """Deepest stack use so far [bytes]."""
        return int(self._cmd("stack", "stack")[0])

    def messages(self, since=0):
        """(first cycle, last cycle, Message) of the frames from index ``since`` on."""
        return [(fr.first, fr.last, fr.message()) for fr in self.frames[since:]]

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class RigEmulator:
    """The firmware in simavr in real time, its pins driving the plant model, its UART on a pty.

    The harness runs the MCU throttled to the wall clock (``realtime``) and reports pin changes and a
    tick every millisecond of MCU time; a reader thread steps :class:`Plant` along the MCU's time with
    the inputs the pins gave (piecewise constant between pin changes, as the motor driver and the
    brakes see them).  :meth:`pose` is the newest pose; ``on_pose(t, x, y, theta)`` is called at every
    tick (a motion-capture stream subscribes there).  The firmware ignores SET_POSE (the paper's robot
    has no odometry); the rig watches the host's bytes for it and puts the model there, as the lab
    places the robot at the run's start pose (``place=False`` turns that off).

    Parameters
    ----------
    elf, harness : path
    params : PlantParams, optional
    pose : (x, y, theta)
        Start pose of the model [m, m, rad].
    realtime : bool
        Throttle the MCU to the wall clock (the master-in-the-loop mode).
    on_pose : callable, optional
    place : bool
        Put the model at the pose of every SET_POSE the host sends.
    """

    def __init__(self, elf, harness, params=None, pose=(0.0, 0.0, 0.0), realtime=True, on_pose=None,
                 place=True):
        self.model = PinDrivenPlant(params, pose)
        self.params, self.plant = self.model.params, self.model.plant
        self.on_pose = on_pose
        self.lock = threading.Lock()
        self.pins = None
        self.pin_changes = 0
        self.stats = None
        self.placed = []
        self._host = P.FrameDecoder() if place else None
        cmd = ([str(harness), str(elf), "--pty", "--ticks"] + (["--realtime"] if realtime else [])
               + (["--host-lines"] if place else []))
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        first = self.proc.stdout.readline().split()
        if len(first) != 2 or first[0] != "pty":
            why = " ".join(first) or self.proc.stderr.read()[-200:]
            self.close()
            raise CosimError(f"PIL harness did not start: {why}")
        self.port = first[1]
        self._thread = threading.Thread(target=self._read, name="pil-rig", daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            kind, *f = line.split()
            if kind == "tick":
                t = int(f[0]) / F_CPU
                with self.lock:
                    self.model.advance(t)
                    x, y, th = self.plant.x, self.plant.y, self.plant.theta
                if self.on_pose is not None:
                    self.on_pose(t, x, y, th)
            elif kind == "host" and self._host is not None:
                for m in self._host.feed(bytes.fromhex(f[1])):
                    if m.type == P.SET_POSE and all(map(math.isfinite, m.fields.values())):
                        with self.lock:
                            self.model.place(int(f[0]) / F_CPU, m["x"], m["y"], m["theta"])
                            self.placed.append((m["x"], m["y"], m["theta"]))
            elif kind == "pins":
                pins = Pins.parse(f)
                with self.lock:
                    self.model.apply(pins)
                    self.pins = pins
                    self.pin_changes += 1

    def pose(self):
        """(t_mcu, x, y, theta) now."""
        with self.lock:
            return self.model.t, self.plant.x, self.plant.y, self.plant.theta

    def close(self):
        """Stop the harness (closing its stdin ends it) and collect its stats line."""
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.terminate()
                self.proc.wait()
        try:
            err = self.proc.stderr.read()
        except (OSError, ValueError):
            err = ""
        for line in err.splitlines():
            if line.startswith("stats "):
                self.stats = dict(kv.split("=") for kv in line.split()[1:])
        if getattr(self, "_thread", None) is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
        return self.stats

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

