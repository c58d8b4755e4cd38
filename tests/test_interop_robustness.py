"""Bad inputs and parameters never crash the host; FMUs of two model versions share a process."""

import math
import shutil
import sys

import numpy as np
import pytest

from mamr_cosim.cosim.fmi import FmiError, FmuUnit
from mamr_cosim.fmu.build import build_fmu, has_error_shim, model_dir, model_hash, shim_compiler


def _failed(fmu):
    """Status of a failed call: fmi2Error through the shim (Linux with gcc), else pythonfmu's."""
    return "error" if has_error_shim(fmu) else "discard"


@pytest.mark.skipif(not sys.platform.startswith("linux") or shim_compiler() is None,
                    reason="the shim is compiled with gcc on Linux x86-64")
def test_linux_binaries_are_the_fmi2_error_shim(fmus):
    import zipfile

    for name, path in (("MamrPlant", fmus["plant"]), ("SmcController", fmus["controller"])):
        assert has_error_shim(path)
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        assert {f"binaries/linux64/{name}.so", f"binaries/linux64/{name}_pythonfmu.so",
                f"binaries/win64/{name}.dll"} <= names


def _plant(fmus, params=None):
    u = FmuUnit(fmus["plant"], "plant")
    u.start(0.0, params or {})
    u.bind(["F_d", "brake_1", "brake_2"], ["x", "u"])
    return u


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_drive_force_is_refused_with_a_logged_error(fmus, bad):
    u = _plant(fmus)
    try:
        u.set_inputs([4.0, False, False])
        u.do_step(0.0, 0.01)
        u.set_inputs([bad, False, False])
        failed = _failed(fmus["plant"])
        with pytest.raises(FmiError, match=rf"fmi2DoStep\(t=0.01\) returned {failed}: t=0.01: F_d must be "
                                           rf"finite \(got {bad!r}\)$"):
            u.do_step(0.01, 0.01)
        assert ("error", f"t=0.01: F_d must be finite (got {bad!r})") in u.messages
        # no further step after an error, and the instance still answers
        u.set_inputs([4.0, False, False])
        with pytest.raises(FmiError, match=f"returned {failed}: .*not stepping after an earlier error"):
            u.do_step(0.02, 0.01)
        assert u.get_outputs()[0] > 0.0
        assert not any(status == "fatal" for status, _ in u.messages)
    finally:
        u.stop()


def test_non_finite_pose_into_the_controller(fmus):
    u = FmuUnit(fmus["controller"], "controller")
    u.start(0.0, {"waypoints": "2,0,0"})
    u.bind(["x", "y", "theta"], ["F_d"])
    try:
        u.set_inputs([0.0, math.nan, 0.0])
        with pytest.raises(FmiError, match=rf"fmi2DoStep\(t=0\) returned {_failed(fmus['controller'])}: "
                                           r".*y must be finite"):
            u.do_step(0.0, 0.01)
        assert not any(status == "fatal" for status, _ in u.messages)
    finally:
        u.stop()


@pytest.mark.parametrize("params, text", [
    ({"m": -1.0}, "m must be positive"),
    ({"mu_k": 0.9, "mu_s": 0.5}, "mu_s"),
    ({"x0": math.nan}, "x0 must be finite"),
])
def test_invalid_plant_parameters_are_an_error_not_a_crash(fmus, params, text):
    u = FmuUnit(fmus["plant"], "plant")
    # through the shim, fmi2ExitInitializationMode returns fmi2Error; pythonfmu alone returns
    # fmi2OK and FmuUnit finds the logged error
    said = "returned error" if has_error_shim(fmus["plant"]) else "logged an error"
    with pytest.raises(FmiError, match=f"fmi2ExitInitializationMode {said}: invalid parameters: .*{text}"):
        u.start(0.0, params)
    assert not any(status == "fatal" for status, _ in u.messages)
    u.stop()


def test_invalid_controller_waypoints(fmus):
    u = FmuUnit(fmus["controller"], "controller")
    said = "returned error" if has_error_shim(fmus["controller"]) else "logged an error"
    with pytest.raises(FmiError, match=f"fmi2ExitInitializationMode {said}: "
                                       f".*waypoint 1 '2,0' must be x,y,deg"):
        u.start(0.0, {"waypoints": "2,0"})
    u.stop()


def test_what_fmpy_simulate_fmu_sees(fmus):
    """Through the shim, fmpy's simulate_fmu gets fmi2Error from doStep at the first non-finite
    input and raises; the error reaches its logger with debug logging on or off (the shim keeps
    pythonfmu's logging on and always forwards errors).  pythonfmu alone returns fmi2Discard:
    simulate_fmu then ends the run at the last good time, and pythonfmu drops every message
    when the host instantiates with loggingOn=false."""
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    messages = []

    def logger(component, instance, status, category, message):
        messages.append((status, message.decode()))

    inp = np.array([(0.0, 4.0), (0.02, 4.0), (0.02, math.nan), (1.0, math.nan)],
                   dtype=[("time", float), ("F_d", float)])
    error = (3, "t=0.02: F_d must be finite (got nan)")  # logged with status fmi2Error
    for debug_logging in (True, False):
        messages.clear()
        kwargs = dict(input=inp, stop_time=0.1, step_size=0.01, logger=logger, debug_logging=debug_logging,
                      output=["x", "u"], validate=False)
        if has_error_shim(fmus["plant"]):
            with pytest.raises(FMICallException, match=r"fmi2DoStep failed with status 3 \(error\)"):
                simulate_fmu(str(fmus["plant"]), **kwargs)
            assert messages == [error]
        else:
            result = simulate_fmu(str(fmus["plant"]), **kwargs)
            assert result["time"][-1] == pytest.approx(0.02)  # stopped at the first non-finite input
            assert result["u"][-1] > 0.0 and np.all(np.isfinite(result["u"]))
            assert messages == ([error] if debug_logging else [])


# ---------------------------------------------------------------- two model versions
def test_two_model_versions_in_one_process_keep_their_own_code(fmus, tmp_path):
    variant = tmp_path / "model_variant"
    shutil.copytree(model_dir(), variant, ignore=shutil.ignore_patterns("__pycache__"))
    plant_py = variant / "plant.py"
    code = plant_py.read_text()
    old = "F = motor_force(force_command, p.F_max, p.F_deadzone)"
    assert code.count(old) == 1
    plant_py.write_text(code.replace(old, "F = 0.5 * motor_force(force_command, p.F_max, p.F_deadzone)"))
    assert model_hash(variant) != model_hash()
    other = build_fmu("MamrPlant", tmp_path / "fmus", model_root=variant)

    units = [FmuUnit(other, "variant"), FmuUnit(fmus["plant"], "current"), FmuUnit(other, "variant2")]
    try:
        for u in units:
            u.start(0.0, {})
            u.bind(["F_d", "brake_1", "brake_2"], ["x", "u"])
        for k in range(20):
            for u in units:
                u.set_inputs([6.0, False, False])
                u.do_step(k * 0.01, 0.01)
        speeds = [u.get_outputs()[1] for u in units]
        hashes = [u.metadata()["model_hash"] for u in units]
    finally:
        for u in units:
            u.stop()
    assert hashes == [model_hash(variant), model_hash(), model_hash(variant)]
    # free drive, no brakes: u = F t / m, so the half-force variant is exactly half as fast
    assert speeds[1] == pytest.approx(6.0 * 0.2 / 3.0, rel=1e-12)
    assert speeds[0] == pytest.approx(0.5 * speeds[1], rel=1e-12) and speeds[2] == speeds[0]
