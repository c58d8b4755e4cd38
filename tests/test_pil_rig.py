"""The firmware binary in the loop: ``mamr-cosim pil --natnet`` + ``mamr-cosim run --plant PTY --pose natnet://``.

A real-time end-to-end run (generous bounds, the link settings of test_natnet_rig: this shared
machine stalls processes for 80-110 ms at times).  The MCU-time tests of the firmware are in
test_firmware_pil.py.
"""

import json
import select
import shutil
import subprocess
from pathlib import Path

import pytest
from test_hil import CLI
from test_natnet_rig import SETS, free_udp_port, run_cli

# resend an unacknowledged command after 5 ms, not the default 1 ms: the round trip of a command and
# its TELEMETRY is 2.65 ms at 250000 baud (3.1 ms p50 in simavr, whose UART bytes are 10 % longer), so
# with 1 ms every command goes out about 3.4 times and the firmware answers each copy; when the
# simulator falls behind on this loaded machine the copies queue up in the pty faster than the MCU's
# UART takes them, and the link chokes (docs/firmware.md)
PIL_SETS = [*SETS, "--set", "plant.resend_interval=0.005"]

pytestmark = pytest.mark.skipif(
    shutil.which("avr-gcc") is None or not Path("/usr/include/simavr/sim_avr.h").exists(),
    reason="needs gcc-avr, avr-libc, arduino-core-avr and libsimavr-dev")


@pytest.mark.slow
def test_exp1_parks_with_the_firmware_in_simavr_and_the_pose_over_natnet(tmp_path, fmus):
    port = free_udp_port()
    proc = subprocess.Popen([*CLI, "pil", "--natnet", f"127.0.0.1:{port}"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60)      # builds the firmware first if stale
        assert ready, "pil printed no port path"
        pty = proc.stdout.readline().strip()
        assert pty.startswith("/dev/")
        pose = f"natnet://127.0.0.1:{port}?body=MAMR&timeout=0.4"
        r = run_cli(["run", "exp1", "--plant", pty, "--pose", pose, "--controller", str(fmus["controller"]),
                     "--out", str(tmp_path / "run"), "--json", *PIL_SETS])
    finally:
        proc.send_signal(2)
        _, err = proc.communicate(timeout=20)
    harness = err.strip().splitlines()[-1] if err.strip() else "(no exit line)"
    assert r.returncode == 0, f"{r.stderr.strip()}; {harness}"
    s = json.loads(r.stdout.splitlines()[-1])
    print(f"\nPIL exp1: parked={s['parked']} error {1000 * s['position_error']:.1f} mm "
          f"{s['heading_error_deg']:+.2f} deg after {s['time_to_park']} s; "
          f"deadline misses {s['deadline_misses']}; harness: {harness}")
    assert s["parked"] and s["position_error"] < 0.05 and abs(s["heading_error_deg"]) < 5.0
    # the firmware, not a model of it, answered: no pose capability, no wheel speeds (the paper's robot)
    log = (tmp_path / "run" / "exp1" / "frames.log").read_text().splitlines()
    acks = [ln for ln in log if " HELLO_ACK " in ln]
    assert acks and all("capabilities=0 " in ln for ln in acks), acks
    assert "pin changes" in err and int(err.split(" pin changes")[0].split()[-1]) > 100


@pytest.mark.parametrize("args, message", [
    (["--natnet", "nowhere"], "--natnet 'nowhere' must be HOST:PORT"),
    (["--elf", "/no/such.elf"], "--elf /no/such.elf: no such file"),
    (["--mocap-rate", "-1"], "--mocap-rate must be positive"),
    (["--set", "mass=3"], "--set 'mass=3' must be NAME=VALUE"),
])
def test_pil_bad_options_are_one_line(args, message):
    r = run_cli(["pil", *args], timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and message in r.stderr, r.stderr
