"""Serial HIL adapter: the real (or virtual) robot as the master's plant unit.

:class:`SerialPlantUnit` has the variables of MamrPlant.fmu.  It is the real-time
element of the loop: ``do_step(t, h)`` sends the command for ``[t, t + h)`` at the
release time ``T0 + k h`` of the wall clock, resends it (same sequence number,
absolute state) until the device acknowledges it, and returns at ``T0 + (k+1) h``
with the newest telemetry, which the device samples ``lead`` seconds before that
point.  See docs/protocol.md.
"""

import math
from abc import ABC, abstractmethod
from pathlib import Path

from ..cosim.units import Unit, Variable, input_positions
from ..errors import ConfigError, CosimError
from ..model.interface import PLANT_INPUTS, PLANT_OUTPUT_NAMES, PLANT_OUTPUTS, PLANT_PARAMETERS
from ..model.params import PLANT, POSE
from ..parking.model_units import unit_variables
from . import protocol as P
from .clock import WALL_CLOCK
from .link import FrameLog, Link, open_serial
from .port_lock import claim_port

#: a step whose command leaves more than this fraction of a period late is a deadline miss
DEADLINE_SLACK = 0.5
#: how long each HELLO waits for its HELLO_ACK [s]
HELLO_WAIT = 0.25
#: how long a SAFE message waits for the device to confirm the safe state [s]
SAFE_WAIT = 0.05

LINK_PARAMETERS = {
    "link_timeout": 0.2,        # no valid frame for this long: link lost [s]
    "connect_timeout": 3.0,     # handshake retries for this long (an Arduino boots in ~2 s) [s]
    # resend an unacknowledged command after this long [s]: longer than a command's round trip
    # to the firmware and back at 250000 baud (2.65 ms, docs/firmware.md), so only a lost frame
    # is resent; short enough for two resends in a 10 ms period
    "resend_interval": 0.004,
    "telemetry_lead": 0.002,    # device samples telemetry this long before each communication point [s]
    "watchdog": 0.0,            # device fail-safe timeout [s]; 0: the protocol's default (docs/protocol.md)
    "baudrate": 250000.0,
    "period": 0.01,             # communication period announced at connect (re-armed if do_step differs) [s]
}



class PoseSource(ABC):
    """Where the pose outputs come from; the default is the device's telemetry.

    A motion-capture stream subclasses this: :meth:`start` connects, :meth:`pose`
    returns the newest (x, y, theta) at a communication point, :meth:`stop` releases.
    """

    name = "pose source"

    def start(self, unit):  # noqa: B027 - optional hook
        """Called once the link is up (``unit.capabilities`` is known)."""

    @abstractmethod
    def pose(self, telemetry):
        """(x, y, theta) [m, m, rad] at a communication point; ``telemetry`` is the newest TELEMETRY."""

    def stop(self):  # noqa: B027 - optional hook
        """Release the source; safe to call twice."""


class TelemetryPose(PoseSource):
    """Pose as reported by the robot (odometry on the robot, or the virtual robot's model)."""

    name = "device telemetry"

    def start(self, unit):  # noqa: B027 - optional hook
        if not unit.capabilities & P.CAP_POSE:
            raise ConfigError(f"the device on '{unit.url}' reports no pose; give the adapter a pose source "
                              "(e.g. motion capture)")

    def pose(self, telemetry):
        f = telemetry.fields
        return f["x"], f["y"], f["theta"]


def percentile(values, q):
    """The ``q``-th percentile (nearest rank) of ``values``; None when empty."""
    if not values:
        return None
    s = sorted(values)
    i = min(len(s) - 1, max(0, math.ceil(q / 100 * len(s)) - 1))
    return s[i]


def timing_stats(periods, h, latencies, misses):
    """Jitter (|period - h|) and command-to-telemetry latency figures in milliseconds."""
    jit = [abs(p - h) * 1e3 for p in periods]
    lat = [v * 1e3 for v in latencies]
    out = {"steps": len(periods) + (1 if periods else 0), "deadline_misses": misses}
    for name, vals in (("jitter", jit), ("latency", lat)):
        for q in (50, 99):
            v = percentile(vals, q)
            out[f"{name}_p{q}_ms"] = None if v is None else round(v, 4)
        out[f"{name}_max_ms"] = round(max(vals), 4) if vals else None
    return out


class SerialPlantUnit(Unit):
    """The robot behind a serial port (device path or pyserial URL) as the plant unit.

    Parameters
    ----------
    url : str
        Device path or URL for ``serial.serial_for_url``.
    name : str
        Unit name.
    pose_source : PoseSource, optional
        Default :class:`TelemetryPose`.
    log_path : path, optional
        Frame log file (``attach_run_dir`` sets ``RUN_DIR/frames.log``).
    clock : optional
        Time and waits (:mod:`mamr_cosim.hil.clock`); default the wall clock.  Tests give
        a :class:`~mamr_cosim.hil.clock.SimulatedClock`.
    open_port : callable, optional
        ``open_port(url, baudrate)`` -> a port with pyserial's ``read``, ``write``,
        ``in_waiting`` and ``close``; default :func:`~mamr_cosim.hil.link.open_serial`.
    """

    # MamrPlant.fmu's variables, plus the link settings as parameters
    VARIABLES = unit_variables(PLANT_PARAMETERS, PLANT_INPUTS, PLANT_OUTPUTS) | {
        n: Variable(n, "Real", "parameter", "", "serial link setting") for n in LINK_PARAMETERS}
    uses_run_dir = True
    has_link_stats = True

    def __init__(self, url, name="plant", pose_source=None, log_path=None, clock=WALL_CLOCK,
                 open_port=open_serial):
        self.url = str(url)
        self.clock = clock
        self.open_port = open_port
        self.name = name
        self.pose_source = pose_source or TelemetryPose()
        self.log_path = log_path
        self.link = None
        self._last_link = None
        self._claim = None
        self.log = None
        self.capabilities = 0
        self._reset_stats()

    def _reset_stats(self):
        self._inputs = (0.0, 0, 0)
        self._seq = 0
        self._cmd_seq = None
        self._sent = {}
        self.latencies = []
        self.periods = []
        self.misses = 0
        self.stale_samples = 0
        self.resends = 0
        self.device_counters = {}
        self.safe_confirmed = None
        self._telemetry = None
        self._telemetry_rx = 0.0
        self._armed_at = math.inf
        self._T0 = None
        self._last_send = None
        self._k_sample = 0
        self._failed = None
        self._safe_commanded = False

    def attach_run_dir(self, run_dir):
        """Write the frame log into the run folder."""
        self.log_path = Path(run_dir) / "frames.log"

    def variables(self):
        return dict(self.VARIABLES)

    # -- lifecycle -----------------------------------------------------------------
    def start(self, start_time, parameters):
        known = self.variables()
        opts = dict(LINK_PARAMETERS)
        pose = [0.0, 0.0, 0.0]
        self.ignored_parameters = {}
        for k, v in parameters.items():
            if k not in known or known[k].causality != "parameter":
                raise ConfigError(f"unit '{self.name}' has no parameter named '{k}'")
            if k in opts:
                opts[k] = float(v)
            elif k in POSE:
                pose[POSE.names.index(k)] = float(v)
            else:
                self.ignored_parameters[k] = v     # physics of the real robot is not ours to set
        for k in ("link_timeout", "connect_timeout", "period", "baudrate", "resend_interval"):
            if not (math.isfinite(opts[k]) and opts[k] > 0):
                raise ConfigError(f"{self.name}.{k} must be a positive number (got {opts[k]})")
        for k in ("telemetry_lead", "watchdog"):
            if not (math.isfinite(opts[k]) and opts[k] >= 0):
                raise ConfigError(f"{self.name}.{k} must be a number >= 0 (got {opts[k]})")
        self.opts = opts
        self._hello_fields(opts["period"])          # out-of-range link settings fail before the port opens
        self._b = float(parameters.get(PLANT.b.name, PLANT.b.default))
        self._reset_stats()
        # a port another run or program holds is refused here: nothing opened, nothing written
        # (not even the frame log, which may be that run's)
        self._claim = claim_port(self.url)
        try:
            if self.log_path is not None:
                self.log = FrameLog(self.log_path, [f"url {self.url}", f"parameters {dict(parameters)}"],
                                    self.clock)
            self.link = Link(self.url, opts["baudrate"], self.log, self.clock, self.open_port)
        except BaseException:
            self._discard_log()        # the port did not open: no frame crossed it, leave no empty log
            self._release_port()
            raise
        self._period = opts["period"]
        self._handshake(self._period)
        self.pose_source.start(self)
        self._set_pose(*pose)
        with self.link.cond:            # the newest telemetry logged before sample 0 is the one it uses
            for tr, m in self.link.take():
                self._note(tr, m)
            self._sample()

    def _next_seq(self):
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def _now_us(self):
        return int(self.clock.now() * 1e6) & 0xFFFFFFFF

    def _hello_fields(self, period):
        """HELLO's (period_us, watchdog_us, lead_us) for ``period`` [s].

        Raises ConfigError for values the device would refuse (docs/protocol.md, Session).
        """
        o = self.opts
        period_us = round(period * 1e6)
        watchdog_us = round(o["watchdog"] * 1e6)          # 0: the device picks the protocol's default
        if not 0 < period_us <= P.MAX_PERIOD_US:
            raise ConfigError(f"{self.name}: communication period {period:g} s is outside what the protocol "
                              f"carries (1 us to {P.MAX_PERIOD_US / 1e6:g} s)")
        if watchdog_us and not period_us < watchdog_us <= P.MAX_WATCHDOG_US:
            raise ConfigError(f"{self.name}: device watchdog of {o['watchdog']:g} s is outside what works "
                              f"(longer than the communication period {period:g} s, at most "
                              f"{P.MAX_WATCHDOG_US / 1e6:g} s; 0 for the default)")
        lead_us = min(round(o["telemetry_lead"] * 1e6), period_us // 2)
        return period_us, watchdog_us, lead_us

    def _handshake(self, period):
        o = self.opts
        period_us, watchdog_us, lead_us = self._hello_fields(period)
        hello = P.message(P.HELLO, self._next_seq(), self._now_us(), version=P.PROTOCOL_VERSION,
                          period_us=period_us, watchdog_us=watchdog_us, lead_us=lead_us)
        give_up = self.clock.now() + o["connect_timeout"]
        link = self.link
        while True:
            link.send(hello)
            until = min(give_up, self.clock.now() + HELLO_WAIT)
            with link.cond:
                while self.clock.now() < until:
                    for _, m in link.take():
                        if m.type == P.HELLO_ACK:
                            return self._accept(m)
                    if link.error:
                        raise CosimError(link.error)
                    link.wait(until)
            if self.clock.now() >= give_up:
                raise CosimError(f"no answer to the handshake from '{self.url}' within "
                                 f"{o['connect_timeout']:g} s; is the robot (or virtual-robot) running?")

    def _accept(self, ack):
        f = ack.fields
        if f["result"] == P.ACK_BAD_VERSION or f["version"] != P.PROTOCOL_VERSION:
            raise CosimError(f"device on '{self.url}' speaks protocol version {f['version']}, "
                             f"this host {P.PROTOCOL_VERSION}; update the firmware")
        if f["result"] != P.ACK_OK:
            why = {P.ACK_BAD_PERIOD: "communication period or telemetry lead",
                   P.ACK_BAD_WATCHDOG: "watchdog timeout"}.get(f["result"], "link settings")
            raise CosimError(f"device on '{self.url}' refused the {why} (HELLO_ACK result {f['result']})")
        self.capabilities = f["capabilities"]
        self.watchdog_ms = f["watchdog_us"] / 1000
        self._armed_at = self.clock.now()

    def _wait_telemetry(self, after, timeout, what):
        """Newest TELEMETRY received after clock time ``after``; CosimError after ``timeout``."""
        link = self.link
        until = self.clock.now() + timeout
        got = None
        with link.cond:
            while True:
                for t, m in link.take():
                    self._note(t, m)
                    if m.type == P.TELEMETRY and t >= after:
                        got = m
                if got is not None:
                    return got
                if link.error:
                    raise CosimError(link.error)
                if self.clock.now() >= until:
                    raise CosimError(f"no telemetry from '{self.url}' within {timeout:g} s {what}")
                link.wait(until)

    def _set_pose(self, x, y, theta):
        for _ in range(3):
            msg = P.message(P.SET_POSE, self._next_seq(), self._now_us(), x=x, y=y, theta=theta)
            sent = self.link.send(msg)
            try:
                self._telemetry = self._wait_telemetry(sent, 0.1, "after setting the start pose")
            except CosimError:
                if self.link.error:
                    raise
                continue
            f = self._telemetry.fields
            if not self.capabilities & P.CAP_POSE or (
                    abs(f["x"] - x) < 1e-4 and abs(f["y"] - y) < 1e-4 and abs(f["theta"] - theta) < 1e-4):
                return
        raise CosimError(f"device on '{self.url}' did not take the start pose ({x:g}, {y:g}, {theta:g})")

    def bind(self, inputs, outputs):
        self.check_names(inputs, "input")
        self.check_names(outputs, "output")
        super().bind(inputs, outputs)
        self._slots = input_positions(inputs, ("F_d", "brake_1", "brake_2"))
        self._out_index = [PLANT_OUTPUT_NAMES.index(n) for n in outputs]

    def set_inputs(self, values):
        self._inputs = [values[i] if i is not None else 0 for i in self._slots]

    # -- the real-time step ---------------------------------------------------------
    def _note(self, t, m):
        """Bookkeeping for one received message (caller holds the link's cond)."""
        if m.type == P.TELEMETRY:
            self._telemetry_rx = t
            self._telemetry = m
            seq = m.fields["last_seq"]
            sent = self._sent.pop(seq, None)
            if sent is not None and m.fields["status"] & P.ST_COMMANDED:
                self.latencies.append(t - sent)
            st = m.fields["status"]
            if not self._safe_commanded and self._failed is None:
                if st & P.ST_SAFE and st & P.ST_WATCHDOG:
                    self._failed = (f"device entered its fail-safe state (no valid command within "
                                    f"{self.watchdog_ms:g} ms); motor off, brakes on")
                elif not st & P.ST_ARMED:
                    self._failed = "device is not armed (was it reset?); it holds its safe state"
                elif st & P.ST_SAFE:
                    self._failed = "device is in its safe state"
        elif m.type == P.BOOT and self._failed is None and t > self._armed_at:
            self._failed = "device reset mid-run (BOOT received); it holds its safe state"
        elif m.type == P.COUNTERS:
            self.device_counters = dict(m.fields)

    def do_step(self, t, h):
        if abs(h - self._period) > 1e-9:
            self._period = h
            self._handshake(h)
        now = self.clock.now()
        if self._T0 is None:
            self._T0, self._t0 = now, t
        k = round((t - self._t0) / h)
        release = self._T0 + k * h
        deadline = release + h
        if now - release > DEADLINE_SLACK * h:
            self.misses += 1
        F, b1, b2 = self._inputs
        brakes = (P.BRAKE_1 if b1 else 0) | (P.BRAKE_2 if b2 else 0)
        seq = self._next_seq()
        cmd = P.message(P.COMMAND, seq, self._now_us(), F_d=float(F), brakes=brakes)
        sent = self.link.send(cmd)
        if self._last_send is not None:
            self.periods.append(sent - self._last_send)
        self._last_send = sent
        self._sent = {seq: sent}
        self._cmd_seq = seq
        acked = False
        link = self.link
        opts = self.opts
        next_resend = sent + opts["resend_interval"]
        with link.cond:
            while True:
                for tr, m in link.take():
                    self._note(tr, m)
                    if m.type == P.TELEMETRY and m.fields["last_seq"] == seq:
                        acked = True
                if self._failed:
                    raise self._fail(t)
                if link.error:
                    raise self._fail(t, link.error)
                now = self.clock.now()
                last = link.last_rx if link.last_rx is not None else self._armed_at
                if now - last > opts["link_timeout"] and not link.pending():
                    bad = link.bad_since_valid
                    why = (f"corrupt stream: {bad} bad frames and no valid one" if bad
                           else "no frame")
                    raise self._fail(t, f"link lost: {why} from '{self.url}' for {now - last:.2f} s")
                if now >= deadline:
                    break
                if not acked and now >= next_resend:
                    link.cond.release()
                    try:
                        link.send(cmd)
                    finally:
                        link.cond.acquire()
                    self.resends += 1
                    next_resend = self.clock.now() + opts["resend_interval"]
                until = deadline if acked else min(deadline, next_resend)
                link.wait(until)
            if self._telemetry_rx < deadline - 0.5 * h:
                self.stale_samples += 1
            self._sample()      # in the hold of cond of the last take: no newer frame is logged before it

    def _sample(self):
        tm = self._telemetry
        x, y, th = self.pose_source.pose(tm)
        f = tm.fields
        if f["status"] & P.ST_WHEEL_SPEEDS:
            w1, w2 = f["wheel_speed_1"], f["wheel_speed_2"]
            u, om = 0.5 * (w1 + w2), (w2 - w1) / (2 * self._b)
        else:
            w1 = w2 = u = om = math.nan
        self._outputs = (x, y, th, u, om, w1, w2)
        if self.log is not None:
            with self.link.cond:
                self.log.write("sample", f"{self._k_sample} " + " ".join(f"{v!r}" for v in self._outputs))
        self._k_sample += 1

    def _fail(self, t, why=None):
        why = why or self._failed
        self._failed = why
        if self.log is not None:
            with self.link.cond:
                self.log.write("note", f"stopped at t={t:.3f} s: {why}")
        return CosimError(f"plant link '{self.url}' at t={t:.2f} s: {why}")

    def get_outputs(self):
        o = self._outputs
        return [o[i] for i in self._out_index]

    # -- stopping ---------------------------------------------------------------------
    def _discard_log(self):
        log, self.log = self.log, None
        if log is not None:
            log.close()
            try:
                Path(log.path).unlink()
            except OSError:
                pass

    def _release_port(self):
        claim, self._claim = self._claim, None
        if claim is not None:
            claim.release()

    def stop(self):
        """Command the safe state (if the device can still hear), read its counters, close, free the port."""
        link = self.link
        if link is None:
            if self.log is not None:        # started no link (or stopped already): only the log to close
                self.log.close()
                self.log = None
            self._release_port()
            return
        self.link = None
        self._last_link = link
        try:
            if link.error is None:
                self._command_safe(link)
        except CosimError:
            pass
        finally:
            link.close()
            self._release_port()
            self.pose_source.stop()
            if self.log is not None:
                self.log.write("note", f"closed; host counters {self.link_stats()}")
                self.log.close()
                self.log = None

    def _command_safe(self, link):
        self._safe_commanded = True
        alive = link.last_rx is not None and self.clock.now() - link.last_rx < self.opts["link_timeout"]
        tries = 3 if alive else 2
        self.safe_confirmed = False
        for _ in range(tries):
            sent = link.send(P.message(P.SAFE, self._next_seq(), self._now_us()))
            if not alive:
                continue
            until = sent + SAFE_WAIT
            with link.cond:
                while self.clock.now() < until and not self.safe_confirmed:
                    for tr, m in link.take():
                        self._note(tr, m)
                        if m.type == P.TELEMETRY and tr >= sent and m.fields["status"] & P.ST_SAFE:
                            self.safe_confirmed = True
                    link.wait(until)
            if self.safe_confirmed:
                break
        if alive:
            sent = link.send(P.message(P.GET_COUNTERS, self._next_seq(), self._now_us()))
            until = sent + SAFE_WAIT
            with link.cond:
                while self.clock.now() < until and not self.device_counters:
                    for tr, m in link.take():
                        self._note(tr, m)
                    link.wait(until)

    def link_stats(self):
        """Real-time and link figures of the run (also written into the summary)."""
        out = timing_stats(self.periods, getattr(self, "_period", 0.0), self.latencies, self.misses)
        lk = self.link or self._last_link
        if lk is not None:
            out.update({"frames_tx": lk.frames_tx, "frames_rx": lk.frames_rx, "write_stalls": lk.write_stalls,
                        "bad_frames": lk.bad_frames,
                        "device_seq_gaps": lk.device_seq_gaps, "decoder": dict(lk.decoder.counters)})
        out.update({"stale_samples": self.stale_samples, "resends": self.resends,
                    "safe_confirmed": self.safe_confirmed, "device_counters": self.device_counters})
        pose_stats = getattr(self.pose_source, "stats", None)
        if pose_stats is not None:          # motion capture: rate, latency, lost frames, rejected packets
            out["pose_source"] = pose_stats()
        return out

    def metadata(self):
        return {"kind": "serial HIL adapter", "url": self.url, "protocol_version": P.PROTOCOL_VERSION,
                "capabilities": self.capabilities, "pose_source": self.pose_source.name,
                "frame_log": str(self.log_path) if self.log_path else None,
                "ignored_parameters": sorted(getattr(self, "ignored_parameters", {}))}
