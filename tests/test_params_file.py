"""Parameter sets as TOML files, and the shipped realistic rig through the three FMUs."""

import re
from pathlib import Path

import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.model import PlantParams, SensorParams
from mamr_cosim.params_file import check_params, load_params, merge_params, parse_params

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "params" / "rig.toml"


def test_rig_file_loads_with_every_value_a_valid_parameter():
    params = load_params(RIG)
    assert set(params) == {"plant", "controller", "sensor"}
    plant = PlantParams(**params["plant"])
    assert plant.wheel_friction(1) == (0.7, 0.9) and plant.wheel_friction(2) == (0.63, 0.81)
    assert 0.015 <= plant.brake_delay_off <= plant.brake_delay_on <= 0.03
    assert plant.tau_motor > 0 and plant.v_noload > 0.5 and plant.c_roll > 0
    sensor = SensorParams(**params["sensor"])
    assert sensor.frame_rate == 120.0 and 0.005 <= sensor.latency <= 0.01
    assert 0 < sensor.noise_xy < 0.001 and isinstance(sensor.seed, int)


def test_every_rig_value_has_its_reasoning_in_the_docs():
    doc = (ROOT / "docs" / "rig-parameters.md").read_text()
    name = r"`([A-Za-z_0-9]+)`"
    rows = {m.group(1) for m in re.finditer(rf"^\| {name}", doc, re.M)}
    rows |= {n for m in re.finditer(rf"^\| {name}, {name}", doc, re.M) for n in m.groups()}
    for unit, values in load_params(RIG).items():
        for name in values:
            assert name in rows, f"[{unit}] {name} has no row in docs/rig-parameters.md"


def test_unknown_names_and_sections_are_one_line_errors_naming_file_and_section(tmp_path):
    f = tmp_path / "my.toml"
    f.write_text("[plant]\nmu_kk = 0.5\n")
    with pytest.raises(ConfigError, match=r"my.toml: \[plant\] has no parameter 'mu_kk' "
                                          r"\(did you mean 'mu_k'\?\)$") as err:
        load_params(f)
    assert "\n" not in str(err.value)
    cases = {
        "[plnt]\nm = 3\n": r"unknown section \[plnt\]; use \[plant\], \[controller\], \[sensor\]",
        "plant = 3\n": r"'plant' must be a table \[plant\]",
        "[sensor]\nlatency = 'fast'\n": r"\[sensor\] latency must be a number \(got 'fast'\)",
        "[controller]\nKp = true\n": r"\[controller\] Kp must be a number",
        "[plant\nm = 3\n": r"not valid TOML",
        "[controller]\nx_f = 2.0\n": r"\[controller\] has no parameter 'x_f'",   # a manoeuvre, not the rig
    }
    for text, fragment in cases.items():
        with pytest.raises(ConfigError, match=fragment):
            parse_params(text, "my.toml")
    with pytest.raises(ConfigError, match="cannot read parameter file"):
        load_params(tmp_path / "missing.toml")


def test_values_are_checked_naming_file_section_and_parameter(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[plant]\nmu_k = 0.95\n")                 # above the default mu_s = 0.9
    with pytest.raises(ConfigError, match=r"bad.toml: \[plant\] parameter mu_s must be >= mu_k"):
        load_params(f)
    f.write_text("[sensor]\ndrop_probability = 1.5\n")
    with pytest.raises(ConfigError, match=r"\[sensor\] parameter drop_probability must be in \[0, 1\)"):
        load_params(f)
    # valid once the override comes: load unchecked, merge, check
    f.write_text("[plant]\nmu_k = 0.95\n")
    merged = merge_params(load_params(f, check=False), {"plant": {"mu_s": 1.1}})
    check_params(merged, str(f))
    assert merged == {"plant": {"mu_k": 0.95, "mu_s": 1.1}}


def test_overrides_win_and_leave_the_inputs_alone():
    base = {"plant": {"mu_k": 0.7, "m": 3.0}, "sensor": {"latency": 0.008}}
    merged = merge_params(base, {"plant": {"mu_k": 0.2}, "controller": {"Kp": 20.0}})
    assert merged == {"plant": {"mu_k": 0.2, "m": 3.0}, "sensor": {"latency": 0.008},
                      "controller": {"Kp": 20.0}}
    assert base == {"plant": {"mu_k": 0.7, "m": 3.0}, "sensor": {"latency": 0.008}}


def test_other_units_can_name_their_own_parameters():
    params = parse_params("[fault]\nstart = 2.0\n", units={"fault": ["start", "stop"]})
    assert params == {"fault": {"start": 2.0}}
    check_params(params)                                    # not a standard unit: not checked


# ---------------------------------------------------------------- the rig in the loop


def _paper_runs():
    from mamr_cosim.scenarios import SCENARIOS

    return [run for scenario in SCENARIOS.values() for run in scenario.runs]


@pytest.mark.parametrize("run", _paper_runs(), ids=lambda r: r.name)
def test_every_paper_run_parks_with_the_rig_through_three_fmus(fmu_dir, run):
    from mamr_cosim.runner import run_scenario
    from mamr_cosim.system import SystemDescription, with_sensor

    rig = load_params(RIG)
    system = SystemDescription(plant=fmu_dir / "MamrPlant.fmu", controller=fmu_dir / "SmcController.fmu",
                               parameters={n: p for n, p in rig.items() if n != "sensor"})
    system = with_sensor(system, fmu_dir / "MocapSensor.fmu", rig["sensor"])
    summary, _ = run_scenario(run, system)
    assert list(summary["units"]) == ["sensor", "controller", "plant"]
    assert all(u["kind"] == "FMU" for u in summary["units"].values())
    assert summary["parked"]
    assert summary["position_error"] < 0.02 and abs(summary["heading_error_deg"]) < 2.0
