"""``--plant pil``: the unit-spec parser starts the firmware in simavr and its rig itself (one process)."""

import json
import shutil
from pathlib import Path

import pytest
from test_natnet_rig import run_cli
from test_pil_rig import PIL_SETS

pytestmark = pytest.mark.skipif(
    shutil.which("avr-gcc") is None or not Path("/usr/include/simavr/sim_avr.h").exists(),
    reason="needs gcc-avr, avr-libc, arduino-core-avr and libsimavr-dev")


@pytest.mark.slow  # real time (~10 s); the PIL pieces stay in test_firmware_pil and test_parking
def test_exp1_parks_with_the_pil_plant_spec(tmp_path):
    r = run_cli(["run", "exp1", "--plant", "pil", "--controller", "model", "--out", str(tmp_path),
                 "--json", *PIL_SETS])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.splitlines()[-1])
    assert s["parked"] and s["position_error"] < 0.05 and abs(s["heading_error_deg"]) < 5.0
    assert s["units"]["plant"]["kind"] == "PIL (firmware in simavr)"
    assert s["units"]["plant"]["pose_source"] == "PIL rig model"
    # the firmware, not a model of it, answered: no pose capability
    log = (tmp_path / "exp1" / "frames.log").read_text().splitlines()
    acks = [ln for ln in log if " HELLO_ACK " in ln]
    assert acks and all("capabilities=0 " in ln for ln in acks), acks
