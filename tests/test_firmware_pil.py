"""The firmware binary for the Uno, run in simavr in MCU time (processor in the loop).

The ELF that ``make -C firmware`` builds for the atmega328p runs on a simulated MCU at 16 MHz
(``firmware/pil/mamr_pil.c``, lock-step: simulated time advances only when a test asks); the
pins are read from the MCU's port and timer registers.  Skipped when the AVR toolchain or
libsimavr is missing (``.ci/run`` installs them).
"""

import re
import shutil
from pathlib import Path

import pytest

from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.adapter import LINK_PARAMETERS
from mamr_cosim.hil.pil import F_CPU, PWM_FULL, LockstepMcu, avr_size, build, firmware_dir, plant_inputs
from mamr_cosim.model import PlantParams

pytestmark = pytest.mark.skipif(
    shutil.which("avr-gcc") is None or not Path("/usr/include/simavr/sim_avr.h").exists(),
    reason="needs gcc-avr, avr-libc, arduino-core-avr and libsimavr-dev")

SKETCH = firmware_dir() / "mamr_hil" / "mamr_hil.ino"
PERIOD_US = 10_000
LEAD_US = 2_000
US = F_CPU // 1_000_000      # cycles per microsecond
RAM = 2048


def sketch_constant(name):
    m = re.search(rf"const\s+\w+\s+{name}\s*=\s*([0-9.]+)f?;", SKETCH.read_text())
    return float(m.group(1))


F_FULL = sketch_constant("F_FULL_PWM")


@pytest.fixture(scope="module")
def built():
    return build()


@pytest.fixture
def mcu(built):
    m = LockstepMcu(*built, trace_rx=True)
    m.run_us(1000)
    yield m
    m.close()


def exchange(mcu, msg, run_us=3000):
    """Send one frame; returns the cycle its delimiter reached the firmware and the frames that came back."""
    n, nrx = len(mcu.frames), len(mcu.rx_cycles)
    wire = P.encode(msg)
    mcu.send(wire)
    mcu.run_us(run_us + len(wire) * 50)
    # bytes come in pairs (the UART's two-byte buffer): the last rising RXC is the delimiter's pair
    return mcu.rx_cycles[-1] if len(mcu.rx_cycles) > nrx else None, [m for _, _, m in mcu.messages(n)]


def hello(seq=1, watchdog_us=0, period_us=PERIOD_US):
    return P.message(P.HELLO, seq, 0, version=P.PROTOCOL_VERSION, period_us=period_us,
                     watchdog_us=watchdog_us, lead_us=LEAD_US)


def command(seq, F_d, brakes):
    return P.message(P.COMMAND, seq, 0, F_d=F_d, brakes=brakes)


def counters(mcu):
    _, back = exchange(mcu, P.message(P.GET_COUNTERS, 99, 0))
    [c] = [m for m in back if m.type == P.COUNTERS]
    return c.fields


def expected_pwm(F):
    return min(PWM_FULL, int(abs(F) / F_FULL * 255.0 + 0.5))


def test_build_fits_the_uno_with_a_quarter_of_ram_for_the_stack(built, mcu):
    flash, ram = avr_size(built[0])
    assert 4000 < flash <= 32256
    assert 0 < ram <= 0.75 * RAM
    # the stack the firmware really used in a session (RAM above .bss that was ever written)
    exchange(mcu, hello())
    for k in range(5):
        exchange(mcu, command(2 + k, 4.0 * (k - 2), k % 4))
    exchange(mcu, P.message(P.GET_COUNTERS, 9, 0))
    stack = mcu.stack()
    assert 64 < stack < 1024
    assert ram + stack <= 0.75 * RAM


def test_boot_and_handshake(mcu):
    [(_, _, boot)] = mcu.messages()
    assert (boot.type, boot["version"], boot["capabilities"], boot.seq) == (P.BOOT, P.PROTOCOL_VERSION, 0, 0)
    _, back = exchange(mcu, hello())
    ack, tlm = back[:2]
    assert ack.type == P.HELLO_ACK and ack.fields == {
        "version": P.PROTOCOL_VERSION, "result": P.ACK_OK, "capabilities": 0,
        "watchdog_us": P.default_watchdog_us(PERIOD_US)}
    assert tlm.type == P.TELEMETRY
    assert tlm["status"] == P.ST_ARMED | P.ST_BRAKE_1 | P.ST_BRAKE_2
    assert [ack.seq, tlm.seq] == [1, 2]
    # a wrong version is refused and changes nothing
    _, back = exchange(mcu, P.message(P.HELLO, 3, 0, version=P.PROTOCOL_VERSION + 1, period_us=PERIOD_US,
                                      watchdog_us=0, lead_us=LEAD_US))
    assert back[0].type == P.HELLO_ACK and back[0]["result"] == P.ACK_BAD_VERSION
    p = mcu.pins[-1]
    assert (p.pwm, p.brake_1, p.brake_2) == (0, "1", "1")


def test_command_reaches_the_pins_within_one_period(mcu):
    exchange(mcu, hello())
    for seq, (F, brakes) in enumerate([(-7.5, P.BRAKE_2), (15.0, P.BRAKE_1), (4.2, 0), (-40.0, 3),
                                       (0.0, 0)], start=2):
        npins = len(mcu.pins)
        arrived, back = exchange(mcu, command(seq, F, brakes), run_us=PERIOD_US)
        p = mcu.pins[-1]
        assert p.pwm == expected_pwm(F), (F, p)
        assert p.dir == ("1" if F >= 0 else "0")
        assert (p.brake_1, p.brake_2) == ("1" if brakes & 1 else "0", "1" if brakes & 2 else "0")
        changed = mcu.pins[npins:]
        assert changed and all(0 < c.cycle - arrived < PERIOD_US * US for c in changed)
        tlm = back[0]
        assert tlm.type == P.TELEMETRY and tlm["last_seq"] == seq and tlm["status"] & P.ST_COMMANDED
        # the rig's reading of the pins: the commanded force to within one PWM step, the brakes as sent
        f, b1, b2 = plant_inputs(p, F_FULL)
        assert f == pytest.approx(max(-F_FULL, min(F_FULL, F)), abs=F_FULL / 255 / 2 + 1e-9)
        assert (b1, b2) == (bool(brakes & 1), bool(brakes & 2))
    # the motor never ran in a direction it was not commanded: PWM is off while DIR changes
    for before, after in zip(mcu.pins, mcu.pins[1:], strict=False):
        if before.dir != after.dir and before.dir in "01":
            assert before.pwm == 0 and after.pwm == 0


def test_rig_full_scale_is_the_plant_drive_saturation():
    assert F_FULL == PlantParams().F_max


def test_watchdog_fail_safe_in_mcu_time_latched_until_the_next_handshake(mcu):
    asked = round(LINK_PARAMETERS["watchdog"] * 1e6)        # what a run asks for by default (0: the device's)
    _, back = exchange(mcu, hello(watchdog_us=asked))
    watchdog_us = asked or P.default_watchdog_us(PERIOD_US)
    assert back[0]["watchdog_us"] == watchdog_us
    arrived, _ = exchange(mcu, command(2, 9.0, 0), run_us=1000)
    npins = len(mcu.pins)
    assert mcu.pins[-1].pwm == expected_pwm(9.0)
    mcu.run_us(watchdog_us + 2000)
    safe = [p for p in mcu.pins[npins:] if p.pwm == 0 and p.brake_1 == "1" and p.brake_2 == "1"]
    assert safe, mcu.pins[npins:]
    trip = safe[0].cycle
    # trips after the timeout (from the command's last byte), within one loop pass plus the
    # micros() granularity (4 us), and not before; motor off before the brakes go on
    assert watchdog_us * US < trip - arrived < (watchdog_us + 500) * US
    assert all(p.pwm == expected_pwm(9.0) for p in mcu.pins[npins:] if p.cycle < trip - 2000)
    tlm = [m for _, _, m in mcu.messages() if m.type == P.TELEMETRY][-1]
    assert tlm["status"] & (P.ST_SAFE | P.ST_WATCHDOG) == P.ST_SAFE | P.ST_WATCHDOG
    # latched: a command now is rejected and changes no pin
    npins = len(mcu.pins)
    _, back = exchange(mcu, command(3, 9.0, 0))
    assert mcu.pins[npins:] == [] and back[0]["status"] & P.ST_SAFE
    assert counters(mcu)["rejected_commands"] == 1
    assert counters(mcu)["watchdog_trips"] == 1
    # the next handshake re-arms; commands act again
    _, back = exchange(mcu, hello(seq=4, watchdog_us=asked))
    assert back[0]["result"] == P.ACK_OK and not back[1]["status"] & P.ST_SAFE
    exchange(mcu, command(5, -9.0, P.BRAKE_1), run_us=1000)
    p = mcu.pins[-1]
    assert (p.pwm, p.dir, p.brake_1, p.brake_2) == (expected_pwm(9.0), "0", "1", "0")


def test_corrupt_and_truncated_frames_are_counted_and_dropped(mcu):
    exchange(mcu, hello())
    exchange(mcu, command(2, 6.0, P.BRAKE_2))
    before = counters(mcu)
    good = P.encode(command(3, -12.0, 3))
    for k in range(1, len(good) - 1):      # the first byte flip that keeps the framing: a CRC error
        corrupt = bytearray(good)
        corrupt[k] ^= 0x10
        try:
            P.decode_frame(bytes(corrupt[:-1]))
        except P.CrcError:
            break
        except P.ProtocolError:
            continue
    stream = bytes(corrupt) + good[:6] + b"\x00" + bytes([0x02, 0x01, 0x00]) + b"\x55" * 80 + b"\x00"
    npins = len(mcu.pins)
    mcu.send(stream)
    mcu.run_us(len(stream) * 50 + 2000)
    assert mcu.pins[npins:] == []          # nothing acted on
    after = counters(mcu)
    ref = P.FrameDecoder()
    ref.feed(stream)
    for k in ("crc_errors", "framing_errors", "invalid", "overruns"):
        assert after[k] - before[k] == ref.counters[k], k
    assert [after[k] - before[k] for k in ("crc_errors", "invalid", "overruns")] == [1, 2, 1]
    assert after["rx_ok"] - before["rx_ok"] == 1        # the GET_COUNTERS itself
    # the stream resynchronises: the good frame after the garbage acts
    exchange(mcu, command(3, -12.0, 3))
    p = mcu.pins[-1]
    assert (p.pwm, p.dir, p.brake_1, p.brake_2) == (expected_pwm(12.0), "0", "1", "1")


def test_pins_during_reset_and_before_setup(mcu):
    """RESET puts every pin in its reset state, an input with no pull-up (high impedance), until
    setup() drives it; the brake pins then come up at their ON level without ever being driven
    off, and the motor PWM is driven low."""
    first = mcu.pins[0]
    assert (first.cycle, first.pwm, first.dir, first.brake_1, first.brake_2) == (0, "z", "z", "z", "z")
    exchange(mcu, hello())
    exchange(mcu, command(2, 10.0, 0))
    assert mcu.pins[-1].pwm == expected_pwm(10.0)
    n = len(mcu.pins)
    mcu.reset()
    at_reset = mcu.pins[n]
    assert (at_reset.pwm, at_reset.dir, at_reset.brake_1, at_reset.brake_2) == ("z", "z", "z", "z")
    mcu.run_us(2000)
    for seq in (mcu.pins[:n], mcu.pins[n:]):       # power-on and RESET alike
        driven = [p for p in seq if p.brake_1 in "01"]
        assert driven and driven[0].brake_1 == "1"          # first driven level: ON
        boot = [p for p in seq if p.cycle <= driven[0].cycle + 5000 * US]
        assert all(p.brake_1 != "0" and p.brake_2 != "0" for p in boot)
        assert all(p.pwm in ("z", 0) for p in boot)
        # setup() runs within a millisecond of reset (no bootloader in the simulation)
        assert driven[0].cycle - seq[0].cycle < 1000 * US
    # after the reset the firmware boots again: BOOT, unarmed, safe
    assert [m.type for _, c, m in mcu.messages() if c > at_reset.cycle] == [P.BOOT]


def test_shared_stream_vectors_on_the_firmware(built):
    """The decoder counters of the shared vectors' byte streams (firmware/test/vectors.txt), on the chip.

    The vectors' device sessions are not replayed here: they fix the device clock to the
    microsecond and the robot's pose (``VectorHardware``), where the firmware's clock is the
    Arduino's ``micros()`` (4 us steps, the UART's byte times in between) and it reports no pose;
    the host gcc build of the same C core runs them (tests/test_protocol.py), and the tests above
    check their rules on the chip in MCU time."""
    streams = [line.split() for line in (firmware_dir() / "test" / "vectors.txt").read_text().splitlines()
               if line.startswith("stream ")]
    assert len(streams) == 6
    names = ("rx_ok", "crc_errors", "framing_errors", "invalid", "overruns")
    with LockstepMcu(*built) as mcu:
        for _, hexbytes, *want in streams:
            data = bytes.fromhex(hexbytes)
            assert data.endswith(b"\x00")       # whole frames: the GET_COUNTERS after it stands alone
            mcu.reset()
            mcu.run_us(1000)
            # frame by frame: the firmware answers most frames with longer ones, so back to back they
            # would overflow the Arduino core's 64-byte receive buffer (docs/firmware.md); the decoder's
            # counts do not depend on the pacing
            for chunk in re.findall(rb"[^\x00]*\x00", data):
                mcu.send(chunk)
                mcu.run_us(len(chunk) * 50 + 4000)
            got = counters(mcu)
            expect = dict(zip(names, map(int, want[:5]), strict=True))
            for k in names:
                assert got[k] == expect[k] + (1 if k == "rx_ok" else 0), (k, hexbytes[:40])



def test_pins_drive_the_plant_model_as_the_rig_does(mcu):
    """Full PWM forward with both brakes off for 0.5 s of MCU time: the model, driven only by the pin
    timeline the firmware produced, moves x = F t^2 / (2 m) (no braked wheel, no friction)."""
    from mamr_cosim.hil.pil import PinDrivenPlant

    exchange(mcu, hello(watchdog_us=P.MAX_WATCHDOG_US))
    n = len(mcu.pins)
    exchange(mcu, command(2, 15.0, 0), run_us=500_000)
    on = [p for p in mcu.pins[n:] if p.pwm == PWM_FULL and p.brake_1 == p.brake_2 == "0"]
    assert on
    t_on = on[0].t
    exchange(mcu, command(3, 0.0, 3), run_us=1000)       # motor off, brakes on: the end of the push
    off = [p for p in mcu.pins if p.t > t_on and p.pwm == 0]
    t_off = off[0].t
    model = PinDrivenPlant(PlantParams(), (0.0, 0.0, 0.0))
    for p in mcu.pins[n:]:
        if p.t <= t_off:
            model.apply(p)
    model.advance(t_off)
    params = PlantParams()
    duration = t_off - t_on
    assert 0.5 < duration < 0.51
    # the plant's first-order step (velocity, then position, 1 ms substeps) adds substep / duration
    x_exact = params.F_max * duration ** 2 / (2 * params.m)
    assert model.plant.x == pytest.approx(x_exact * (1 + params.substep / duration), rel=2e-4)
    # not exactly straight: the firmware raises the PWM, then releases Brake 1, then Brake 2, a few
    # microseconds apart (the pin timeline), so the robot pivots for those microseconds
    assert 0 < abs(model.plant.y) < 1e-4 and abs(model.plant.theta) < 1e-3
