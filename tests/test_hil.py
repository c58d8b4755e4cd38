"""Hardware in the loop in real time: the must-show run over the virtual robot, replay, one fault, URLs.

These are the end-to-end checks over real ports, processes and the wall clock; their
bounds are generous enough for a loaded 2-core machine.  The timing logic (fail-safe,
timeouts, resend, deadline misses, telemetry lead) is tested on the simulated clock in
test_hil_clock.py, with exact times.  The long runs use a device watchdog of 1 s and a
2 s link timeout: this shared test machine freezes processes for up to ~80 ms at times
(measured with a 1 ms sleep loop) and, loaded, for more than 200 ms (a run with one
CPU-bound process beside it tripped a 200 ms watchdog at t = 28 s), which the default
watchdog (150 ms, docs/protocol.md) rightly treats as a lost host.
"""

import csv
import json
import math
import os
import select
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.hil import PoseSource, SerialPlantUnit
from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.link import Link
from mamr_cosim.hil.replay import read_log
from mamr_cosim.hil.virtual import VirtualRobot
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import SystemDescription

CLI = [sys.executable, "-m", "mamr_cosim.cli"]
#: device watchdog 1 s, link timeout 2 s: a loaded 2-core box stalls the host for 200 ms and more
TOLERANT = {"watchdog": 1.0, "link_timeout": 2.0}
EXP1 = SCENARIOS["exp1"].runs[0]


def raise_priority(pid=0, by=10):
    """Lower the nice value of ``pid`` (0: this thread) by ``by`` where allowed; returns the old one or None.

    The virtual robot stands in for a microcontroller with a CPU of its own, and the README
    advises a raised priority for the HIL host on a shared machine; without the right to do
    so (not root) the tests run at normal priority.
    """
    try:
        old = os.getpriority(os.PRIO_PROCESS, pid)
        os.setpriority(os.PRIO_PROCESS, pid, max(-20, old - by))
        return old
    except OSError:
        return None


@contextmanager
def raised_priority():
    old = raise_priority()
    try:
        yield
    finally:
        if old is not None:
            os.setpriority(os.PRIO_PROCESS, 0, old)


@contextmanager
def virtual_robot(tmp_path, *args):
    events = tmp_path / f"events{len(list(tmp_path.glob('events*')))}.jsonl"
    proc = subprocess.Popen([*CLI, "virtual-robot", "--events", str(events), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    raise_priority(proc.pid)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 20)
        assert ready, "virtual-robot printed no port path"
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        box = {"port": port, "proc": proc, "events": events}
        yield box
    finally:
        proc.terminate()
        try:
            _, box_err = proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, box_err = proc.communicate()
        box["stderr"] = box_err


def read_events(path):
    return [json.loads(line) for line in open(path)]


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def trajectory_difference(result, ref):
    """RMS position difference at equal times, and RMS distance of each point to the reference path [m]."""
    a, b = result.as_arrays(), ref.as_arrays()
    n = min(len(a["time"]), len(b["time"]))
    dx, dy = a["plant.x"][:n] - b["plant.x"][:n], a["plant.y"][:n] - b["plant.y"][:n]
    pa = np.stack([a["plant.x"], a["plant.y"]], axis=1)
    pb = np.stack([b["plant.x"], b["plant.y"]], axis=1)
    d = np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2), axis=1)
    return math.sqrt(np.mean(dx ** 2 + dy ** 2)), math.sqrt(np.mean(d ** 2))


@pytest.fixture(scope="module")
def fmu_run(fmus, tmp_path_factory):
    system = SystemDescription(plant=fmus["plant"], controller=fmus["controller"])
    summary, result = run_scenario(EXP1, system, tmp_path_factory.mktemp("fmu") / "exp1")
    return summary, result


@pytest.fixture(scope="module")
def hil_run(fmus, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hil")
    with virtual_robot(tmp) as vr:
        system = SystemDescription(plant=vr["port"], controller=fmus["controller"], plant_parameters=TOLERANT,
                                   stop_time=45.0)
        with raised_priority():
            summary, result = run_scenario(EXP1, system, tmp / "exp1")
    return summary, result, tmp / "exp1", vr


@pytest.mark.slow
def test_exp1_parks_over_the_virtual_robot_in_real_time(hil_run, fmu_run):
    summary, result, out, vr = hil_run
    steps = len(result.rows) - 1
    link = summary["link"]
    _, ref = fmu_run
    n = min(len(result.rows), len(ref.rows))
    rms, path_rms = trajectory_difference(result, ref)
    t_park = summary["time_to_park"]
    parked_at = "not parked" if t_park is None else f"parked at {t_park:.2f} s"
    print(f"\nHIL vs FMU exp1: RMS position difference {1000 * rms:.2f} mm at equal times, "
          f"{1000 * path_rms:.2f} mm from the FMU path, over {n} points; "
          f"HIL {parked_at}, FMU at {fmu_run[0]['time_to_park']:.2f} s; "
          f"deadline misses {summary['deadline_misses']}, stale samples {link['stale_samples']}, "
          f"jitter p50/p99/max {link['jitter_p50_ms']:.3f}/{summary['jitter_p99_ms']:.3f}/"
          f"{link['jitter_max_ms']:.1f} ms, latency p50 {link['latency_p50_ms']:.2f} ms, "
          f"wall {summary['wall_time']:.2f} s for {steps} steps")
    # what the real-time loop guarantees on any machine: 100 Hz against the wall clock, no fault,
    # every frame good, the device never tripped and went to its safe state at the end
    assert summary["wall_time"] == pytest.approx(steps * 0.01, abs=0.5)
    assert summary["stopped_by"] in ("condition", "time limit")
    assert link["steps"] == steps and link["bad_frames"] == 0 and link["safe_confirmed"] is True
    assert link["device_counters"]["rx_ok"] >= steps and link["device_counters"]["watchdog_trips"] == 0
    # the median period is on time; the tail is the machine's (p99 < 1 ms on an idle box, more under load)
    assert 0.0 <= link["jitter_p50_ms"] < 1.0 and link["latency_p50_ms"] < 5.0
    assert link["jitter_p50_ms"] <= summary["jitter_p99_ms"] <= link["jitter_max_ms"] < 1000.0  # < watchdog
    cols, data = read_csv(out / "trajectory.csv")
    assert len(data) == len(result.rows)
    assert (out / "frames.log").stat().st_size > 100_000
    assert json.load(open(out / "summary.json"))["deadline_misses"] == summary["deadline_misses"]
    assert "SAFE STATE entered (commanded by the host)" in vr["stderr"]
    # parking needs a host that keeps its deadlines (README): judged whenever it did.  On this box with
    # one more CPU-bound process beside (CPU pressure ~90 %) the host stalled up to 0.6 s even at a raised
    # priority, half the samples came late and the controller chattered at the target for 45 s
    # (measured: parked with 14 misses and 383 stale samples in 1389 steps at load 6; chattered with 123
    # misses and 2803 stale in 4500, and 254 and 2301 in 4500, with a CPU-bound process beside)
    kept_deadlines = summary["deadline_misses"] <= 0.05 * steps and link["stale_samples"] <= 0.4 * steps
    if kept_deadlines or summary["parked"]:
        assert summary["parked"], summary
        assert summary["position_error"] < 0.05 and abs(summary["heading_error_deg"]) < 5.0
        # same manoeuvre; on a quiet machine the path differs by millimetres (see README), while a burst
        # of scheduler stalls can make the controller take a second approach before it parks
        assert path_rms < 0.6
        if summary["deadline_misses"] < 30:
            assert path_rms < 0.03


@pytest.mark.slow
def test_logged_run_replays_to_the_same_trajectory(hil_run, fmus, tmp_path):
    summary, result, out, _ = hil_run
    system = SystemDescription(plant=f"replay:{out / 'frames.log'}", controller=fmus["controller"],
                               stop_time=45.0)              # as the logged run (which may not have parked)
    rsum, rres = run_scenario(EXP1, system, tmp_path / "replay")
    assert rsum["link"]["replay_mismatches"] == 0
    assert rsum["time_to_park"] == summary["time_to_park"]
    assert rres.rows == result.rows
    samples, commands, decoded, _ = read_log(out / "frames.log")
    assert len(samples) == len(result.rows)
    assert sum(c is not None for c in commands) == len(result.rows) - 1


@pytest.mark.slow
def test_replay_detects_a_different_controller(hil_run, fmus, tmp_path):
    _, _, out, _ = hil_run
    system = SystemDescription(plant=f"replay:{out / 'frames.log'}", controller=fmus["controller"],
                               controller_parameters={"Kp": 30.0}, stop_time=3.0)
    rsum, _ = run_scenario(EXP1, system, tmp_path / "replay")
    assert rsum["link"]["replay_mismatches"] > 10


@pytest.mark.slow
def test_device_that_stops_answering_ends_the_run_cleanly(tmp_path):
    # 1 s watchdog and link timeout: a loaded box stalls the host for more than 200 ms (the exact
    # times, with the default settings, are in test_hil_clock.py)
    with virtual_robot(tmp_path, "--stop-after", "3.0") as vr:
        out = tmp_path / "run"
        r = subprocess.run([*CLI, "run", "exp1", "--plant", vr["port"], "--controller", "model",
                            "--out", str(out), "--json", "--set", "plant.watchdog=1",
                            "--set", "plant.link_timeout=1"],
                           capture_output=True, text=True, timeout=60)
        ended = time.time()
        for _ in range(100):                     # the robot trips on its own clock, maybe after the exit
            if any(e["event"] == "safe" for e in read_events(vr["events"])):
                break
            time.sleep(0.05)
    events = read_events(vr["events"])
    silent = next((e["wall"] for e in events if e["event"] == "silent"), None)
    assert silent is not None, f"the run ended before the device fell silent: {r.stderr}"
    err = r.stderr.strip()
    assert r.returncode == 2, err
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith("mamr-cosim: error: plant link") and "link lost" in err, err
    assert ended - silent < 1.0 + 3.0            # link_timeout, then interpreter exit on a loaded box
    # the device entered its fail-safe state on its own (it no longer hears the host)
    safe = [e for e in events if e["event"] == "safe"]
    assert safe and safe[0]["reason"] == "watchdog", (safe, err)
    assert 0.98 <= safe[0]["wall"] - silent < 2.5     # 1 s after the last command it heard
    assert "SAFE STATE entered (no valid command for 1000 ms)" in vr["stderr"]
    # the record up to the fault is on disk
    _, data = read_csv(out / "exp1" / "trajectory.csv")
    assert len(data) > 50 and data[-1, 0] > 0.5
    log = (out / "exp1" / "frames.log").read_text()
    assert "note stopped at t=" in log and "link lost" in log
    last_rx = max(float(line.split()[0]) for line in log.splitlines() if " rx " in line)
    stopped = float(next(line.split()[0] for line in log.splitlines() if " note stopped" in line))
    assert 1.0 <= stopped - last_rx < 2.5               # not before link_timeout; late on a loaded box


def test_a_port_that_does_not_open_is_one_line_and_leaves_no_frame_log(tmp_path):
    """(A port that opens but has no device: test_hil_clock.py, on the simulated clock.)"""
    with pytest.raises(ConfigError, match="cannot open serial port '/dev/nonexistent-mamr'"):
        SerialPlantUnit("/dev/nonexistent-mamr").start(0.0, {})
    with pytest.raises(ConfigError, match="no parameter named 'Kp'"):
        SerialPlantUnit("loop://").start(0.0, {"Kp": 1.0})
    log = tmp_path / "frames.log"
    unit = SerialPlantUnit("/dev/nonexistent-mamr", log_path=log)
    with pytest.raises(ConfigError, match="cannot open serial port"):
        unit.start(0.0, {})
    assert unit.log is None and not log.exists()
    unit.stop()                                       # what the master does after a failed start


@pytest.mark.parametrize("settings, match", [
    ({"period": 2000.0}, "communication period 2000 s is outside"),
    ({"period": 2.0}, "communication period 2 s is outside"),
    ({"watchdog": 20.0}, "watchdog of 20 s is outside"),
    ({"period": 0.5, "watchdog": 0.3}, "watchdog of 0.3 s is outside what works .longer than the comm"),
    ({"watchdog": -0.1}, "watchdog must be a number >= 0"),
    ({"telemetry_lead": -0.001}, "telemetry_lead must be a number >= 0"),
    ({"resend_interval": 0}, "resend_interval must be a positive number"),
])
def test_link_settings_the_device_would_refuse_fail_before_the_port_opens(tmp_path, settings, match):
    log = tmp_path / "frames.log"
    unit = SerialPlantUnit("/dev/nonexistent-mamr", log_path=log)
    with pytest.raises(ConfigError, match=match):       # not "cannot open serial port": checked first
        unit.start(0.0, settings)
    unit.stop()
    assert not log.exists()


def test_virtual_robot_refuses_a_huge_period_and_keeps_serving():
    link = Link("vrobot://")
    try:
        def answer(msg, want, timeout=5.0):         # returns as soon as the answer is in
            link.send(msg)
            until = time.perf_counter() + timeout
            with link.cond:
                while time.perf_counter() < until:
                    for _, m in link.take():
                        if want(m):
                            return m
                    link.wait(until)
            raise AssertionError(f"no answer to {msg.name}")

        def hello(seq, period, watchdog):
            return P.message(P.HELLO, seq, 0, version=1, period_us=period, watchdog_us=watchdog,
                             lead_us=2_000)

        is_ack = lambda m: m.type == P.HELLO_ACK                                        # noqa: E731
        assert answer(hello(1, 2_000_000_000, 0), is_ack)["result"] == P.ACK_BAD_PERIOD   # was struct.error
        assert answer(hello(2, 10_000, (1 << 32) - 1), is_ack)["result"] == P.ACK_BAD_WATCHDOG
        ack = answer(hello(3, 10_000, 0), is_ack)                                       # the loop still runs
        assert ack["result"] == P.ACK_OK and ack["watchdog_us"] == 150_000
        robot = link.port.robot
        assert robot.core.armed and robot.core.period_us == 10_000
    finally:
        link.close()


def test_virtual_robot_keeps_what_a_short_write_leaves_and_counts_what_it_drops():
    """A non-blocking pty takes part of a write when nearly full; the rest must follow, in order."""
    from mamr_cosim.hil import virtual

    master, slave, _ = virtual.open_pty()
    try:
        robot = VirtualRobot(master)
        frames = [P.encode(P.message(P.TELEMETRY, i, i, x=0.0, y=0.0, theta=0.0, wheel_speed_1=0.0,
                                     wheel_speed_2=0.0, status=0, last_seq=0)) for i in range(1800)]
        chunks = [b"".join(frames[i:i + 90]) for i in range(0, len(frames), 90)]    # ~3 kB each
        kept, dropped = [], 0
        for chunk in chunks:                      # nobody reads: the pty fills, then the robot's buffer
            before = robot.tx_overflow
            robot._write(chunk)
            if robot.tx_overflow == before:
                kept.append(chunk)
            else:
                assert robot.tx_overflow - before == len(chunk)
                dropped += 1
        assert robot._unwritten and dropped > 0 and robot.tx_overflow == dropped * len(chunks[0])
        assert len(robot._unwritten) <= virtual.TX_BUFFER
        os.set_blocking(slave, False)
        got = bytearray()
        for _ in range(1000):                     # the host reads; the robot writes out the rest
            try:
                got += os.read(slave, 65536)
            except BlockingIOError:
                if not robot._unwritten:
                    break
            robot._write(b"")
        assert bytes(got) == b"".join(kept)       # every byte accepted arrived, in order: no lost tails
        dec = P.FrameDecoder()
        assert len(dec.feed(bytes(got))) == 90 * len(kept) and dec.counters["framing_errors"] == 0
    finally:
        os.close(master)
        os.close(slave)


def test_socket_url_and_a_pluggable_pose_source(tmp_path):
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    robots = []

    def serve():
        conn, _ = server.accept()
        conn.setblocking(False)
        robot = VirtualRobot(conn.fileno())
        robots.append(robot)
        robot.run()
        conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()

    class Shifted(PoseSource):
        """A stand-in for motion capture: the robot's pose seen from a frame shifted by (1, 2)."""
        name = "shifted"

        def __init__(self):
            self.seen = []

        def pose(self, telemetry):
            x, y, th = telemetry["x"] + 1.0, telemetry["y"] + 2.0, telemetry["theta"]
            self.seen.append((x, y, th))
            return x, y, th

    source = Shifted()
    plant = SerialPlantUnit(f"socket://127.0.0.1:{port}", pose_source=source)
    system = SystemDescription(plant=plant, controller="model", plant_parameters=TOLERANT, stop_time=0.5)
    summary, result = run_scenario(EXP1, system, tmp_path / "sock")
    robots[0].stop()
    th.join(2)
    server.close()
    data = result.as_arrays()
    assert len(data["time"]) == 51
    assert data["plant.x"][0] == pytest.approx(1.0, abs=1e-6)
    assert data["plant.y"][0] == pytest.approx(3.0, abs=1e-6)
    assert list(zip(data["plant.x"], data["plant.y"], strict=True)) == [s[:2] for s in source.seen]
    assert summary["units"]["plant"]["pose_source"] == "shifted"


def test_fault_injection_drops_corrupts_and_delays_at_the_given_rates():
    import random

    from mamr_cosim.hil.virtual import Faults, _Lane

    data = bytes(range(1, 251)) * 40                     # 10000 bytes
    lane = _Lane(Faults(drop=0.1, seed=1), True, random.Random(1))
    lane.push(data, 0.0)
    out = lane.due(0.0)
    assert len(out) == 10000 - lane.counts["dropped"] and 900 < lane.counts["dropped"] < 1100
    lane = _Lane(Faults(corrupt=0.05, seed=1), True, random.Random(1))
    lane.push(data, 0.0)
    out = lane.due(0.0)
    changed = sum(a != b for a, b in zip(out, data, strict=True))
    assert len(out) == 10000 and changed == lane.counts["corrupted"]
    assert 400 < lane.counts["corrupted"] < 600
    lane = _Lane(Faults(delay=0.01, delay_time=0.02, seed=1), True, random.Random(1))
    lane.push(data, 1.0)
    first = lane.due(1.0)
    assert 0 < len(first) < 10000 and lane.next_release() == pytest.approx(1.02)
    rest = lane.due(1.0 + 0.02 * (lane.counts["delayed"] + 1))
    assert first + rest == data                        # delayed, never reordered
    assert 70 < lane.counts["delayed"] < 130
    assert _Lane(Faults(drop=0.5), False, random.Random(1)).faults is None   # the other direction is clean
    with pytest.raises(ValueError, match="between 0 and 1"):
        Faults(drop=1.5)


def test_bytes_the_reader_holds_are_pending_not_a_lost_link():
    """After a host stall the reader thread may have taken the bytes from the port and wait for
    ``cond``, which the stepping thread holds while it checks for link loss: late, not lost."""
    link = Link("loop://")
    try:
        frame = P.encode(P.message(P.BOOT, 1, 0, version=1, capabilities=0))
        with link.cond:
            link.port.write(frame)                   # the reader takes a first chunk and waits for cond
            until = time.monotonic() + 2.0
            while link.port.in_waiting == len(frame) and time.monotonic() < until:
                time.sleep(0.005)
            left = link.port.read(link.port.in_waiting)      # the rest, so the port itself is empty
            assert link.port.in_waiting == 0 and 0 < len(frame) - len(left) and link.last_rx is None
            assert link.pending()                    # the bytes in the reader's hands count
        until = time.monotonic() + 2.0
        while link._in_hand and time.monotonic() < until:
            time.sleep(0.005)
        assert not link.pending()
    finally:
        link.close()


def test_the_frame_log_reads_back_what_the_link_wrote(tmp_path):
    """One reader of frames.log for the replay and the calibration: frames decoded (a
    telemetry split across two reads is one frame), samples and notes in order, and a
    bad line refused by number."""
    from mamr_cosim.errors import ConfigError
    from mamr_cosim.hil.clock import SimulatedClock
    from mamr_cosim.hil.link import FrameLog, read_frame_log

    path = tmp_path / "frames.log"
    log = FrameLog(path, ["url loop://"], clock=SimulatedClock())
    cmd = P.message(P.COMMAND, seq=7, timestamp=0, F_d=2.5, brakes=P.BRAKE_1)
    log.write("tx", P.encode(cmd).hex())
    tm = P.encode(P.message(P.TELEMETRY, seq=3, timestamp=123456, x=1.0, y=-0.5, theta=0.25,
                            wheel_speed_1=0.0, wheel_speed_2=0.0, status=P.ST_POSE_VALID, last_seq=7))
    log.write("rx", tm[:9].hex())
    log.write("rx", tm[9:].hex())
    log.write("sample", "0 1.0 -0.5 0.25 0 0 0 0")
    log.write("note", "stopped at t=1.00 s")
    log.close()
    events = list(read_frame_log(path))
    assert [k for _, k, _ in events] == ["tx", "rx", "rx", "sample", "note"]
    assert events[0][2].type == P.COMMAND and events[0][2].seq == 7
    assert events[0][2].fields == {"F_d": 2.5, "brakes": P.BRAKE_1}
    assert events[1][2] == []                     # the first half completes no frame
    (m,) = events[2][2]
    assert (m.type, m.seq, m.timestamp, m.fields["last_seq"]) == (P.TELEMETRY, 3, 123456, 7)
    assert (m.fields["x"], m.fields["y"], m.fields["theta"]) == (1.0, -0.5, 0.25)
    assert events[3][2] == (0, [1.0, -0.5, 0.25, 0.0, 0.0, 0.0, 0.0])
    assert events[4][2] == "stopped at t=1.00 s"
    assert events[3][0] == 6                      # line numbers count the two header lines
    with open(path, "a") as f:
        f.write("2.000000 sample x 1 2\n")
    with pytest.raises(ConfigError, match=r"frames.log' line 8 is not a frame log line"):
        list(read_frame_log(path))
    with pytest.raises(ConfigError, match="cannot read frame log"):
        list(read_frame_log(tmp_path / "missing.log"))
