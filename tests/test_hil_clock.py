"""HIL logic on a simulated clock: fail-safe, timeouts, resend, deadlines, telemetry lead.

The serial adapter talks over an in-memory wire to the firmware's logic
(:class:`~mamr_cosim.hil.device.DeviceCore`) with the plant model, all stepped by one
:class:`~mamr_cosim.hil.clock.SimulatedClock` (:mod:`mamr_cosim.hil.sim`), so every
time below is exact: the wire delays each write by ``LAT`` = 0.2 ms, the device samples
telemetry ``telemetry_lead`` = 2 ms before each communication point, h = 10 ms.
"""

import random
import threading
import time

import numpy as np
import pytest

from mamr_cosim.errors import CosimError
from mamr_cosim.hil import PoseSource, SerialPlantUnit
from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.clock import WALL_CLOCK, SimulatedClock
from mamr_cosim.hil.link import Link
from mamr_cosim.hil.sim import LATENCY as LAT
from mamr_cosim.hil.sim import SimulatedDevice
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import SystemDescription

H = 0.01
LEAD = 0.002
URL = "sim://robot"
EXP1 = SCENARIOS["exp1"].runs[0]
US = 1e-6


def decode(data):
    return P.FrameDecoder().feed(data)


class Wire:
    """A ``to_device`` filter that records every host write and drops the ones ``drop(msg, t)`` names."""

    def __init__(self, drop=None):
        self.writes = []          # (t, bytes, Message)
        self.dropped = []
        self.drop = drop

    def __call__(self, data, t):
        msgs = decode(data)
        assert len(msgs) == 1            # the link writes one frame per write
        self.writes.append((t, data, msgs[0]))
        if self.drop is not None and self.drop(msgs[0], t):
            self.dropped.append((t, msgs[0]))
            return b""
        return data

    def sent(self, type_):
        return [(t, data, m) for t, data, m in self.writes if m.type == type_]


def session(params=None, start=True, **device):
    clock = SimulatedClock()
    dev = SimulatedDevice(clock, **device)
    unit = SerialPlantUnit(URL, clock=clock, open_port=dev.open_port)
    if start:
        unit.start(0.0, dict(params or {}))
        unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
    return clock, dev, unit


def steps(unit, k0, n, F=2.0, brakes=(0, 0)):
    for k in range(k0, k0 + n):
        unit.set_inputs([F, *brakes])
        unit.do_step(k * H, H)


def test_the_simulated_clock_moves_only_when_waited_on_and_stops_at_each_event():
    clock = SimulatedClock(5.0)

    class Agent:
        times = [5.5, 5.2]
        seen = []

        def next_event(self):
            return min(self.times) if self.times else None

        def run(self, now):
            self.seen.append(now)
            self.times.remove(min(self.times))

    agent = clock.add(Agent())
    cond = threading.Condition()
    t = []
    with cond:
        for until in (5.1, 6.0, 6.0, 6.0, 5.0):
            clock.wait(cond, until)
            t.append(clock.now())
    assert t == [5.1, 5.2, 5.5, 6.0, 6.0]           # until, each event, until; a past until returns at once
    assert agent.seen == [5.2, 5.5]
    clock.advance(0.25)                               # a busy host: time passes without a wait
    assert clock.now() == 6.25
    inbox = [b"x"]
    clock.add_reader(lambda: bool(inbox and inbox.pop()))
    with cond:
        clock.wait(cond, 7.0)                         # bytes already there: returns at once, as a notify
        assert clock.now() == 6.25
        clock.wait(cond, 7.0)
        assert clock.now() == 7.0
        with pytest.raises(RuntimeError, match="the code under test spins"):
            while True:                               # a wall-clock busy loop would end; here it is a hang
                clock.wait(cond, 6.5)
    # real runs: the wall clock, and the link reads its port from a thread
    unit = SerialPlantUnit("loop://")
    assert unit.clock is WALL_CLOCK and WALL_CLOCK.now is time.perf_counter and WALL_CLOCK.realtime
    link = Link("loop://")
    try:
        assert link._thread.is_alive()
        t0 = time.perf_counter()
        with link.cond:
            link.wait(t0 + 0.02)
        assert time.perf_counter() - t0 >= 0.02
    finally:
        link.close()


def test_exp1_over_the_simulated_device_is_the_model_run_to_float32_rounding():
    """With no wire delay and no lead, the device applies each command at T0 + k h and samples at
    T0 + (k+1) h, exactly the model's step: the HIL loop adds only the link's float32 rounding."""
    clock, dev, unit = session(start=False, latency=0.0)
    system = SystemDescription(plant=unit, controller="model", plant_parameters={"telemetry_lead": 0.0})
    summary, result = run_scenario(EXP1, system)
    ref_summary, ref = run_scenario(EXP1, SystemDescription(plant="model", controller="model"))
    a, b = result.as_arrays(), ref.as_arrays()
    assert summary["parked"] and ref_summary["parked"] and len(a["time"]) == len(b["time"]) > 500
    assert summary["time_to_park"] == pytest.approx(ref_summary["time_to_park"], abs=1e-9)
    assert np.max(np.hypot(a["plant.x"] - b["plant.x"], a["plant.y"] - b["plant.y"])) < 1e-5
    assert np.max(np.abs(a["plant.theta"] - b["plant.theta"])) < 1e-4
    assert np.array_equal(a["controller.phase"], b["controller.phase"])
    link = summary["link"]
    assert link["deadline_misses"] == 0 and link["jitter_max_ms"] == 0.0 and link["resends"] == 0
    assert link["latency_max_ms"] == 0.0 and link["stale_samples"] == 0 and link["safe_confirmed"] is True
    assert link["device_counters"]["rx_ok"] == link["frames_tx"] and link["bad_frames"] == 0
    # the session took the run's simulated seconds, and ended with the device in its safe state
    t_park = ref_summary["time_to_park"]
    assert t_park < clock.now() < t_park + 0.03 and dev.core.latched    # + handshake, start pose, SAFE
    assert dev.actuations[-1][1:] == (0.0, True, True)


def test_a_device_clock_that_wraps_mid_run_changes_nothing():
    rows = []
    for boot_us in (0, (1 << 32) - 50_000):       # the device's uint32 us clock wraps 50 ms into the run
        clock, dev, unit = session(start=False, boot_us=boot_us)
        system = SystemDescription(plant=unit, controller="model", stop_time=1.0)
        summary, result = run_scenario(EXP1, system)
        assert summary["link"]["device_counters"]["watchdog_trips"] == 0
        rows.append(result.rows)
    assert len(rows[0]) == 101 and rows[0] == rows[1]
    assert dev.core.last_cmd_us < 1_000_000          # it did wrap


def test_a_200_ms_host_stall_trips_the_fail_safe_after_exactly_the_watchdog_and_it_latches():
    clock, dev, unit = session()
    t_start = clock.now()
    steps(unit, 0, 5)                                    # F = 2 N, brakes released
    assert dev.actuations[-1][1:] == (2.0, False, False)
    t_cmd = dev.time_of(dev.core.last_cmd_us)
    assert t_cmd == pytest.approx(t_start + 4 * H + LAT, abs=US)     # step 4's command, one wire delay late
    wd_us = round(unit.watchdog_ms * 1000)
    n = len(dev.actuations)
    clock.advance(0.2)                                   # the host stalls for 200 ms
    trip = dev.actuations[n:]
    assert len(trip) == 1 and trip[0][1:] == (0.0, True, True)      # motor off, both brakes on ...
    assert trip[0][0] == pytest.approx(t_cmd + (wd_us + 1) * US, abs=1e-9)   # ... 1 us past the watchdog
    assert dev.core.counters["watchdog_trips"] == 1
    t_back = clock.now()
    with pytest.raises(CosimError, match=rf"at t=0\.05 s: device entered its fail-safe state \(no valid "
                                         rf"command within {unit.watchdog_ms:g} ms\)"):
        steps(unit, 5, 1)
    assert clock.now() == t_back                          # the trip's telemetry was already in: no wait
    assert unit.misses == 1
    unit.stop()
    # latched: the command the host sent on waking was rejected, nothing moved the motor again
    assert dev.core.counters["rejected_commands"] == 1
    assert dev.actuations[n] == trip[0] and all(a[1:] == (0.0, True, True) for a in dev.actuations[n:])
    assert dev.core.latched and dev.core.counters["watchdog_trips"] == 1
    # ... until the next handshake: a new session arms the device, commands act again
    unit.start(0.0, {})
    unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
    assert not dev.core.latched
    t_release = clock.now()
    steps(unit, 0, 1, F=1.5, brakes=(0, 1))
    assert dev.actuations[-1] == (pytest.approx(t_release + LAT, abs=1e-9), 1.5, False, True)
    unit.stop()


def test_deadline_misses_count_steps_more_than_half_a_period_late_and_short_stalls_are_no_fail_safe():
    clock, dev, unit = session()
    stalls = {3: 0.0049, 6: 0.0051, 9: 0.012}            # just below, just above half a period, beyond one
    returned_at_once = []
    for k in range(14):
        if k in stalls:
            clock.advance(stalls[k])
        t = clock.now()
        steps(unit, k, 1)
        returned_at_once.append(clock.now() == t)
    unit.stop()
    stats = unit.link_stats()
    assert stats["deadline_misses"] == 2                   # 5.1 ms and 12 ms late; 4.9 ms (and 2 ms) is not
    assert returned_at_once == [k == 9 for k in range(14)]  # 12 ms late is past its deadline: send and return
    # send-to-send periods: a late send is late against the grid T0 + k h, the next one is on it again
    jitter_ms = [round(abs(p - H) * 1e3, 6) for p in unit.periods]
    assert jitter_ms == [0, 0, 4.9, 4.9, 0, 5.1, 5.1, 0, 12, 10, 2, 0, 0]
    assert stats["jitter_max_ms"] == 12.0 and stats["jitter_p50_ms"] == 2.0     # 7th of 13 sorted
    # the device samples on its own grid through the stalls (the reader thread, here the clock, takes
    # the frames): even the step that returned at once hands on a sample taken 3.8 ms before
    assert stats["steps"] == 14 and stats["resends"] == 0 and stats["stale_samples"] == 0
    assert stats["device_counters"]["watchdog_trips"] == 0 and dev.core.counters["rx_ok"] == 2 + 14 + 2


def test_no_frame_for_link_timeout_is_link_lost_at_the_next_wake_up():
    clock, dev, unit = session({"resend_interval": 0.001})     # the numbers below count 1 ms wake-ups
    t_start = clock.now()
    steps(unit, 0, 3)
    last_rx = unit.link.last_rx
    assert last_rx == pytest.approx(t_start + 3 * H - LEAD + 2 * LAT, abs=1e-9)   # step 2's sample
    dev.silent_from = clock.now()                        # the device hears and says nothing from here on
    with pytest.raises(CosimError, match=rf"plant link '{URL}' at t=0\.22 s: link lost: no frame from "
                                         rf"'{URL}' for 0\.20 s"):
        steps(unit, 3, 100)
    # the host wakes every resend_interval (1 ms) while unacknowledged: the first wake-up more than
    # link_timeout (0.2 s) after the last frame is 0.199 s into the silence
    assert clock.now() == pytest.approx(t_start + 3 * H + 0.199, abs=1e-9)
    assert clock.now() - last_rx > 0.2
    assert unit.resends == 19 * 9 + 8                    # 9 resends per silent step, 8 in the last one
    # the device, hearing nothing, went to its fail-safe state on its own
    wd_us = round(unit.watchdog_ms * 1000)
    t_trip = dev.time_of(dev.core.last_cmd_us) + (wd_us + 1) * US
    assert dev.actuations[-1] == (pytest.approx(t_trip, abs=1e-9), 0.0, True, True)
    unit.stop()
    assert unit.safe_confirmed is False


def test_a_stream_of_only_bad_frames_is_link_lost_with_the_count():
    t_bad = []

    def flip(data, t):                       # after t_bad: the last byte of every frame changed
        if not t_bad or t < t_bad[0]:
            return data
        out = bytearray(data)
        for i in range(len(out) - 1):
            if out[i + 1] == 0 and out[i]:
                out[i] ^= 0x01 if out[i] != 0x01 else 0x02      # never a new delimiter
        return bytes(out)

    clock, dev, unit = session(to_host=flip)
    steps(unit, 0, 3)
    t_bad.append(clock.now())
    with pytest.raises(CosimError, match=r"link lost: corrupt stream: \d+ bad frames and no valid one") as e:
        steps(unit, 3, 100)
    t_err = clock.now()
    arrived = sum(data.count(0) for t, kind, data in dev.wire
                  if kind == "tx" and t_bad[0] <= t <= t_err - LAT)            # frames in, not in flight
    assert int(e.value.args[0].split("corrupt stream: ")[1].split()[0]) == arrived > 20
    assert dev.core.counters["watchdog_trips"] == 0 and not dev.core.latched    # the device still hears us
    unit.stop()                                          # it cannot confirm, but the SAFE gets through
    clock.advance(0.001)
    assert dev.core.latched and not dev.core.watchdog_tripped and unit.safe_confirmed is False


def test_a_dropped_command_is_resent_after_resend_interval_with_its_sequence_number_and_acknowledged():
    commands = []

    def fifth_command_once(msg, t):
        if msg.type == P.COMMAND:
            commands.append(msg.seq)
        return msg.type == P.COMMAND and len(commands) == 5 and commands.count(msg.seq) == 1

    wire = Wire(fifth_command_once)
    clock, dev, unit = session({"resend_interval": 0.001}, to_device=wire)
    steps(unit, 0, 8)
    unit.stop()
    stats = unit.link_stats()
    (t_drop, lost), = wire.dropped
    sent = [(t, data) for t, data, m in wire.sent(P.COMMAND) if m.seq == lost.seq]
    assert len(sent) == 2 and sent[0][0] == t_drop and sent[0][1] == sent[1][1]   # same frame, same seq
    assert sent[1][0] - sent[0][0] == pytest.approx(0.001, abs=1e-12)           # resend_interval later
    got = [t for t, kind, data in dev.wire if kind == "rx" and decode(data)[0].seq == lost.seq]
    assert got == [pytest.approx(sent[1][0] + LAT, abs=1e-12)]
    assert stats["resends"] == 1 and len(wire.sent(P.COMMAND)) == 9
    # the acknowledgement of that step came a resend interval later than the others
    assert stats["latency_max_ms"] == pytest.approx((0.001 + 2 * LAT) * 1e3, abs=1e-6)
    assert stats["latency_p50_ms"] == pytest.approx(2 * LAT * 1e3, abs=1e-6)
    assert stats["deadline_misses"] == 0 and stats["device_counters"]["stale_commands"] == 0


@pytest.mark.parametrize("timeout, hellos", [(1.0, 4), (3.0, 12)])
def test_no_device_fails_the_handshake_at_exactly_connect_timeout(timeout, hellos):
    wire = Wire()
    clock, dev, unit = session(start=False, to_device=wire)
    dev.silent_from = 0.0
    params = {"connect_timeout": timeout} if timeout != 3.0 else {}          # 3 s is the default
    with pytest.raises(CosimError, match=rf"no answer to the handshake from '{URL}' within {timeout:g} s"):
        unit.start(0.0, params)
    assert clock.now() == timeout
    hello_times = [t for t, _, _ in wire.sent(P.HELLO)]
    assert hello_times == pytest.approx([0.25 * i for i in range(hellos)], abs=1e-12)     # HELLO_WAIT apart
    unit.stop()


def test_loop_url_echo_is_not_a_robot_and_the_failed_handshake_keeps_its_frame_log(tmp_path):
    """pyserial's loop:// port (real) on the simulated clock: the host hears its own HELLOs."""
    clock = SimulatedClock()
    log = tmp_path / "frames.log"
    unit = SerialPlantUnit("loop://", clock=clock, log_path=log)
    with pytest.raises(CosimError, match="no answer to the handshake from 'loop://' within 0.6 s"):
        unit.start(0.0, {"connect_timeout": 0.6})
    assert clock.now() == 0.6
    stats = unit.link_stats()
    file = unit.log._file
    unit.stop()
    assert stats["frames_tx"] == stats["frames_rx"] == 3 and stats["steps"] == 0   # HELLOs at 0, 0.25, 0.5
    assert file.closed and unit.log is None
    lines = log.read_text().splitlines()
    assert [line.split()[0] for line in lines if " tx " in line][:3] == ["0.000000", "0.250000", "0.500000"]


def test_a_device_reset_mid_run_stops_the_run_when_its_boot_arrives():
    clock, dev, unit = session()
    t_start = clock.now()
    t_reset = dev.reset_at = t_start + 5 * H + 0.0025     # 2.5 ms into step 5
    with pytest.raises(CosimError, match=r"at t=0\.05 s: device reset mid-run \(BOOT received\)"):
        steps(unit, 0, 20)
    assert clock.now() == pytest.approx(t_reset + LAT, abs=1e-12)
    assert dev.actuations[-1] == (pytest.approx(t_reset, abs=1e-12), 0.0, True, True)
    assert not dev.core.armed
    unit.stop()


class Recorded(PoseSource):
    """The device's pose, noting the device time of each telemetry the adapter hands on."""

    name = "recorded telemetry"

    def __init__(self):
        self.timestamps = []

    def pose(self, telemetry):
        self.timestamps.append(telemetry.timestamp)
        return telemetry["x"], telemetry["y"], telemetry["theta"]


@pytest.mark.parametrize("lead, effective", [(LEAD, LEAD), (0.007, H / 2), (LAT / 2, LAT / 2)])
def test_telemetry_lead_puts_the_sample_before_each_communication_point(lead, effective):
    """A lead above half a period is cut to half a period (a sample older than that is stale)."""
    clock = SimulatedClock()
    dev = SimulatedDevice(clock)
    source = Recorded()
    unit = SerialPlantUnit(URL, pose_source=source, clock=clock, open_port=dev.open_port)
    unit.start(0.0, {"telemetry_lead": lead})
    unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
    t_start = clock.now()
    n = 20
    steps(unit, 0, n)
    stats = unit.link_stats()
    unit.stop()
    sampled = np.array([dev.time_of(ts) for ts in source.timestamps[1:]])     # [0] is the start pose
    k = np.arange(n)
    if lead > 2 * LAT:
        # the device samples `lead` before the next communication point (its grid is set by the
        # command's arrival, one wire delay after the release), so the sample is in before the deadline
        expected = t_start + (k + 1) * H - effective + LAT
        assert stats["stale_samples"] == 0
    else:
        # with a lead shorter than the round trip the sample arrives after the communication point:
        # the host hands on the acknowledgement of the step's own command, a period old
        expected = t_start + k * H + LAT
        assert stats["stale_samples"] == n
    assert np.max(np.abs(sampled - expected)) < 1.5 * US        # device clock: whole microseconds


def test_five_percent_corrupted_bytes_run_completes_and_only_sent_commands_act():
    rng = random.Random(7)
    counts = {"to_device": 0, "to_host": 0}

    def corrupt(direction):
        def f(data, t):
            out = bytearray(data)
            for i in range(len(out)):
                if rng.random() < 0.05:
                    out[i] ^= rng.randrange(1, 256)
                    counts[direction] += 1
            return bytes(out)
        return f

    wire = Wire()
    to_device = corrupt("to_device")
    clock = SimulatedClock()
    dev = SimulatedDevice(clock, to_device=lambda data, t: to_device(wire(data, t), t),
                          to_host=corrupt("to_host"))
    unit = SerialPlantUnit(URL, clock=clock, open_port=dev.open_port)
    summary, result = run_scenario(EXP1, SystemDescription(plant=unit, controller="model", stop_time=3.0))
    link = summary["link"]
    assert summary["stopped_by"] == "time limit" and len(result.rows) == 301
    dev_bad = sum(dev.core.counters[k] for k in ("crc_errors", "framing_errors", "invalid"))
    frames_from_device = sum(data.count(0) for _, kind, data in dev.wire if kind == "tx")
    # a frame of L bytes survives 5 % byte corruption with probability 0.95**L; most are TELEMETRY,
    # L = 35 with COBS and delimiter: 83 % bad
    assert 0.75 < link["bad_frames"] / frames_from_device < 0.9 and counts["to_host"] > 1000
    assert dev_bad > 50 and link["resends"] > 50
    # every actuation is a command the host sent, bit for bit: no bad frame was ever acted on
    sent = {(m["F_d"], bool(m["brakes"] & P.BRAKE_1), bool(m["brakes"] & P.BRAKE_2))
            for _, _, m in wire.sent(P.COMMAND)}
    acted = [a[1:] for a in dev.actuations if a[1:] != (0.0, True, True)]
    assert len(acted) > 150 and all(a in sent for a in acted)
    assert dev.core.counters["watchdog_trips"] == 0


def test_with_no_telemetry_lead_the_sampling_phase_stays_put():
    """Found on the simulated clock: with telemetry_lead = 0 the command arrives at the instant of the
    pending sample; the device handles the bytes first, takes the due grid point for the next one and
    moves it by SAMPLE_SLEW_US, every period: the phase walks through the whole period every 10 s."""
    clock = SimulatedClock()
    dev = SimulatedDevice(clock)
    source = Recorded()
    unit = SerialPlantUnit(URL, pose_source=source, clock=clock, open_port=dev.open_port)
    unit.start(0.0, {"telemetry_lead": 0.0})
    unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
    steps(unit, 0, 100)
    unit.stop()
    periodic = []
    after_rx = False
    for t, kind, data in dev.wire:
        if kind == "tx" and not after_rx:
            periodic += [t for m in decode(data) if m.type == P.TELEMETRY]
        after_rx = kind == "rx"
    gaps = np.diff(periodic)
    assert len(gaps) > 90 and np.max(np.abs(gaps - H)) < 1.5 * US     # today: h + 10 us each


def test_a_run_on_the_simulated_clock_replays_exactly_from_its_frame_log(tmp_path):
    clock, dev, unit = session(start=False)
    # no run folder: SystemDescription.to_json deep-copies unit objects (the device's model has a lock)
    log = unit.log_path = tmp_path / "frames.log"
    system = SystemDescription(plant=unit, controller="model", stop_time=2.0)
    summary, result = run_scenario(EXP1, system)
    lines = [line.split() for line in log.read_text().splitlines() if not line.startswith("#")]
    hello = next(p[0] for p in lines if p[1] == "tx" and p[3] == "HELLO")
    ack = next(p[0] for p in lines if p[1] == "msg" and p[2] == "HELLO_ACK")
    assert (hello, ack) == ("0.000000", "0.000400")          # simulated times: the answer a round trip later
    replay = SystemDescription(plant=f"replay:{log}", controller="model", stop_time=2.0)
    rsum, rres = run_scenario(EXP1, replay, tmp_path / "replay")
    assert rsum["link"]["replay_mismatches"] == 0 and rres.rows == result.rows and len(rres.rows) == 201
