"""One run per robot: a serial port (or PIL pty) in use is refused in one line before anything is sent.

The lock (:mod:`mamr_cosim.hil.port_lock`) on pseudo-terminals this test makes: refused in this
process and from another, naming the holder's pid and command; a crashed holder's lock taken
over; other programs' locks and opens refused; released at the end of a run on the normal, the
error and the Ctrl-C paths (simulated clock, the real lock).  End to end in real time: the issue's
repro, run B started while run A drives exp1 on the virtual robot (and on the firmware in simavr)
exits 2 within a second or so with one line naming the port and A, and A parks.
"""

import json
import os
import resource
import select
import shutil
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from test_hil import CLI, TOLERANT, virtual_robot
from test_natnet_rig import free_udp_port

from mamr_cosim.errors import ConfigError, CosimError
from mamr_cosim.hil import SerialPlantUnit
from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.clock import SimulatedClock
from mamr_cosim.hil.link import open_serial
from mamr_cosim.hil.port_lock import PortInUse, check_port, claim_port, holder, lock_path
from mamr_cosim.hil.sim import SimulatedDevice
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import SystemDescription

EXP1 = SCENARIOS["exp1"].runs[0]
TOLERANT_SETS = [a for k, v in TOLERANT.items() for a in ("--set", f"plant.{k}={v:g}")]
HAS_PIL = shutil.which("avr-gcc") is not None and Path("/usr/include/simavr/sim_avr.h").exists()

# what another process does with a port, until a line arrives on its stdin
HOLD = {
    # a run of this package (its lock, as the adapter takes it)
    "claim": "from mamr_cosim.hil.port_lock import claim_port\n"
             "c = claim_port(sys.argv[2], command='holder-under-test')",
    # another program: flock on the device (picocom, pyserial exclusive=True), or only open
    "flock": "fd = os.open(sys.argv[2], os.O_RDWR | os.O_NOCTTY); fcntl.flock(fd, fcntl.LOCK_EX)",
    "open": "fd = os.open(sys.argv[2], os.O_RDWR | os.O_NOCTTY)",
    # the device side of a pty, as the virtual robot and the PIL harness hold it
    "pty": "m, s = os.openpty(); print(os.ttyname(s), flush=True)",
}


@contextmanager
def held(mode, port=""):
    """A subprocess doing HOLD[mode] with ``port``; yields (process, its first stdout line)."""
    code = f"import fcntl, os, sys\n{HOLD[mode]}\nprint('ready', flush=True)\nsys.stdin.readline()"
    proc = subprocess.Popen([sys.executable, "-c", code, mode, port], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline().strip()
        if mode == "pty":
            assert proc.stdout.readline().strip() == "ready"
        assert first, proc.stderr.read()
        yield proc, first
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)


@pytest.fixture
def pty():
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_a_second_claim_in_this_process_is_refused_naming_the_holder(pty, tmp_path):
    with claim_port(pty, command="mamr-cosim run exp1 --out runs/a") as first:
        assert first.held and first.device == os.path.realpath(pty)
        info = holder(pty)
        assert info["pid"] == os.getpid() and info["command"] == "mamr-cosim run exp1 --out runs/a"
        with pytest.raises(PortInUse) as e:
            claim_port(pty)
        msg = str(e.value)
        assert "\n" not in msg and isinstance(e.value, ConfigError)          # the CLI's one line, exit 2
        assert msg.startswith(f"serial port '{pty}' is in use by pid {os.getpid()} "
                              f"(mamr-cosim run exp1 --out runs/a) since ")
        assert "refused before anything was sent to it" in msg
        # keyed by the device's real path: another name of the same device is the same port
        link = tmp_path / "robot"
        link.symlink_to(pty)
        with pytest.raises(PortInUse, match=f"serial port '{link}' is in use by pid {os.getpid()} "):
            claim_port(str(link))
        # and the adapter refuses it before it writes its frame log
        log = tmp_path / "frames.log"
        with pytest.raises(PortInUse):
            SerialPlantUnit(pty, log_path=log).start(0.0, {})
        assert not log.exists()
    assert holder(pty) is None and lock_path(first.device).read_text() == ""
    with claim_port(pty) as again:
        assert again.held
    # URLs name no local device: nothing to claim
    assert not claim_port("loop://").held and holder("loop://") is None


@pytest.mark.parametrize("command", [["run", "exp1"], ["identify"]])
def test_the_command_line_refuses_a_busy_port_before_it_loads_a_unit(pty, tmp_path, capsys, command):
    """The early look of ``run`` and ``identify``: one line, exit 2, no FMU built, no run folder."""
    from mamr_cosim.cli import main

    fmu_dir, out = tmp_path / "fmus", tmp_path / "runs"
    with claim_port(pty, command="mamr-cosim run exp1 --out runs/a"):
        code = main([*command, "--plant", pty, "--fmu-dir", str(fmu_dir), "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"mamr-cosim: error: serial port '{pty}' is in use by pid {os.getpid()} "
                          "(mamr-cosim run exp1 --out runs/a)")
    assert not fmu_dir.exists() and not out.exists()


def test_a_port_another_run_holds_is_refused_with_its_pid_and_command(pty):
    with held("claim", pty) as (proc, _):
        info = holder(pty)
        assert info["pid"] == proc.pid and info["command"] == "holder-under-test"
        for refused in (claim_port, check_port):      # check_port: the early, non-binding check
            with pytest.raises(PortInUse, match=rf"^serial port '{pty}' is in use by pid {proc.pid} "
                                                rf"\(holder-under-test\) since \d\d:\d\d:\d\d"):
                refused(pty)
    assert holder(pty) is None          # its exit freed the port
    check_port(pty)
    claim_port(pty).release()


def test_a_crashed_holders_stale_lock_is_taken_over(pty):
    with held("claim", pty) as (proc, _):
        path = lock_path(os.path.realpath(pty))
        proc.send_signal(signal.SIGKILL)            # no release: the file still names it
        proc.wait(timeout=10)
    assert json.loads(path.read_text())["pid"] == proc.pid
    assert holder(pty) is None                      # the kernel dropped its flock with the process
    with claim_port(pty, command="the next run"):
        assert holder(pty) == {"pid": os.getpid(), "command": "the next run",
                               "since": holder(pty)["since"], "device": os.path.realpath(pty)}


def test_another_programs_lock_or_open_is_refused_and_the_pty_maker_is_not(pty):
    with held("flock", pty) as (proc, _):
        with pytest.raises(PortInUse, match=rf"^serial port '{pty}' is locked by pid {proc.pid} \("):
            claim_port(pty)
        # pyserial's exclusive open alone (no package lock taken) refuses it the same way
        with pytest.raises(PortInUse, match=rf"^serial port '{pty}' is locked by pid {proc.pid} \("):
            open_serial(pty)
    with held("open", pty) as (proc, _):
        with pytest.raises(PortInUse, match=rf"^serial port '{pty}' is open in pid {proc.pid} \("):
            claim_port(pty)
    assert holder(pty) is None           # a refusal leaves no lock behind
    # the process that made the pty (its master side: the robot) is the device, not a second user
    with held("pty") as (proc, made), claim_port(made) as c:
        assert c.held and holder(made)["pid"] == os.getpid()


@pytest.mark.skipif(not os.access("/run/lock", os.W_OK), reason="/run/lock is not writable")
def test_a_uucp_lock_file_of_a_live_process_is_refused(pty):
    lck = Path("/run/lock", "LCK.." + pty[5:].replace("/", "_"))
    with held("open", "/dev/null") as (proc, _):
        lck.write_text(f"{proc.pid:10d}\n")
        try:
            with pytest.raises(PortInUse, match=rf"^serial port '{pty}' is locked \(UUCP lock file\) "
                                                rf"by pid {proc.pid} "):
                claim_port(pty)
            lck.write_text(f"{2 ** 22 + 1:10d}\n")        # above pid_max: a dead process's file
            claim_port(pty).release()
        finally:
            lck.unlink()


class Probe:
    """A ``to_device`` filter: at the first COMMAND after ``at`` [s] it notes who holds the port,
    then (``ctrl_c``) raises KeyboardInterrupt as Ctrl-C does in the host's loop."""

    def __init__(self, port, at=1.0, ctrl_c=False):
        self.port, self.at, self.ctrl_c = port, at, ctrl_c
        self.holder = None

    def __call__(self, data, t):
        if self.holder is None and t >= self.at and P.FrameDecoder().feed(data)[0].type == P.COMMAND:
            self.holder = holder(self.port)
            if self.ctrl_c:
                raise KeyboardInterrupt
        return data


def simulated_run(pty, probe, silent_from=None, **parameters):
    """exp1 on the simulated clock through a SerialPlantUnit that claims the real ``pty``."""
    clock = SimulatedClock()
    dev = SimulatedDevice(clock, to_device=probe)
    dev.silent_from = silent_from
    unit = SerialPlantUnit(pty, clock=clock, open_port=dev.open_port)
    system = SystemDescription(plant=unit, controller="model", plant_parameters=parameters)
    return run_scenario(EXP1, system)


@pytest.mark.parametrize("end", ["normal", "link lost", "no handshake", "ctrl-c"])
def test_the_port_is_released_at_the_end_of_a_run(pty, end):
    probe = Probe(pty, ctrl_c=end == "ctrl-c")
    if end == "normal":
        summary, _ = simulated_run(pty, probe)
        assert summary["parked"]
    elif end == "link lost":
        with pytest.raises(CosimError, match="link lost"):
            simulated_run(pty, probe, silent_from=2.0)
    elif end == "no handshake":
        with pytest.raises(CosimError, match="no answer to the handshake"):
            simulated_run(pty, probe, silent_from=0.0, connect_timeout=0.5)
    else:
        with pytest.raises(KeyboardInterrupt):
            simulated_run(pty, probe)
    if end != "no handshake":
        assert probe.holder["pid"] == os.getpid()       # held while the run drove the robot
    # released by the run (the file emptied), not only by the kernel at the process's exit
    assert holder(pty) is None and lock_path(os.path.realpath(pty)).read_text() == ""


def _second_run(cmd):
    """Run B: (CompletedProcess, wall time [s], CPU time [s], load average during it)."""
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    b = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    dt, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    return b, dt, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, os.getloadavg()[0]


def _wait_holder(pty, pid, timeout=60):
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        info = holder(pty)
        if info is not None and info["pid"] == pid:
            return
        time.sleep(0.05)
    raise AssertionError(f"run A did not claim {pty} within {timeout} s")


def _check_refusal(b, dt, cpu, load, pty, a, tmp_path):
    err = b.stderr.strip()
    assert b.returncode == 2 and b.stdout == "" and "\n" not in err, err
    assert err.startswith(f"mamr-cosim: error: serial port '{pty}' is in use by pid {a.pid} "
                          f"(mamr-cosim run exp1 --plant {pty} "), err
    assert not (tmp_path / "b" / "exp1" / "frames.log").exists()
    # the whole of B, interpreter start, imports and the controller FMU's start included, waits for
    # nothing: 0.4-0.6 s of CPU.  Its wall time is that on a machine with a core for it (0.5-0.85 s
    # beside A and the robot at load 2-4 on this 2-core box); at load 20 it was 6-12 s
    assert cpu < 1.0, cpu
    if load < os.cpu_count():
        assert dt < 1.0, dt


def _check_a_undisturbed(a, pty):
    """A ran to its end undisturbed (no link fault, the robot confirmed safe) and parked."""
    out, err = a.communicate(timeout=120)
    assert a.returncode in (0, 1) and out, err[-500:]          # 1: did not park
    s = json.loads(out.splitlines()[-1])
    link = s["link"]
    assert not s["stopped_by"].startswith("error"), s["stopped_by"]      # a stop reason is no fault
    assert link["bad_frames"] == 0 and link["safe_confirmed"] is True, link
    # parking needs a host that keeps its deadlines (as in test_hil.py): judged whenever it did; at
    # load 6-25 on this box A missed half of them and ended "not parked" (time limit, "controller:
    # no progress", "drive too weak for the friction"), its link clean and its robot safe
    steps = link["steps"]
    if (s["deadline_misses"] <= 0.05 * steps and link["stale_samples"] <= 0.4 * steps) or s["parked"]:
        assert s["parked"] and s["position_error"] < 0.05 and abs(s["heading_error_deg"]) < 5.0, s
        assert a.returncode == 0
    assert holder(pty) is None
    return s


def _a_line(s):
    return (f"run A: parked {s['parked']} after {s['time_to_park']} s, {s['deadline_misses']} deadline "
            f"misses in {s['link']['steps']} steps")


@pytest.mark.slow  # real time (~10 s); the lock's refusals stay in this file's other tests
def test_a_second_run_on_the_virtual_robots_port_is_refused_and_the_first_parks(tmp_path, fmus):
    with virtual_robot(tmp_path) as vr:
        pty = vr["port"]
        run = [*CLI, "run", "exp1", "--plant", pty, "--controller", str(fmus["controller"]), *TOLERANT_SETS]
        a = subprocess.Popen([*run, "--out", str(tmp_path / "a"), "--json"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        _wait_holder(pty, a.pid)
        time.sleep(2.0)                                    # A is in its manoeuvre
        b, dt, cpu, load = _second_run([*run, "--out", str(tmp_path / "b")])
        s = _check_a_undisturbed(a, pty)
    print(f"\nrun B refused in {dt:.3f} s ({cpu:.3f} s CPU, load {load:.1f}): {b.stderr.strip()}\n"
          f"{_a_line(s)}")
    _check_refusal(b, dt, cpu, load, pty, a, tmp_path)
    # B sent nothing: the robot was armed once (A's handshake), and went safe once (A's end)
    events = [json.loads(line) for line in open(vr["events"])]
    assert [e["event"] for e in events].count("armed") == 1, events


# a real-time exp1 (~12 s): the default run has the same refusal on the virtual robot's port above
# and a PIL exp1 that parks in test_pil_unit.py; CI runs this one too
@pytest.mark.slow
@pytest.mark.skipif(not HAS_PIL, reason="needs gcc-avr, avr-libc, arduino-core-avr and libsimavr-dev")
def test_a_second_run_on_the_pil_pty_is_refused_and_the_first_parks(tmp_path, fmus):
    port = free_udp_port()
    pil = subprocess.Popen([*CLI, "pil", "--natnet", f"127.0.0.1:{port}"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([pil.stdout], [], [], 60)      # builds the firmware first if stale
        assert ready, "pil printed no port path"
        pty = pil.stdout.readline().strip()
        pose = f"natnet://127.0.0.1:{port}?body=MAMR&timeout=0.4"
        run = [*CLI, "run", "exp1", "--plant", pty, "--pose", pose, "--controller", str(fmus["controller"]),
               *TOLERANT_SETS, "--set", "plant.resend_interval=0.005"]        # as test_pil_rig.py
        a = subprocess.Popen([*run, "--out", str(tmp_path / "a"), "--json"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        _wait_holder(pty, a.pid)
        time.sleep(2.0)
        b, dt, cpu, load = _second_run([*run, "--out", str(tmp_path / "b")])
        s = _check_a_undisturbed(a, pty)
    finally:
        pil.send_signal(signal.SIGINT)
        pil.communicate(timeout=20)
    print(f"\nPIL: run B refused in {dt:.3f} s ({cpu:.3f} s CPU, load {load:.1f}): {b.stderr.strip()}\n"
          f"{_a_line(s)}")
    _check_refusal(b, dt, cpu, load, pty, a, tmp_path)
