"""The parking layer: the one unit-spec parser, one manoeuvre, one outcome and its views."""

import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.parking.manoeuvre import Manoeuvre
from mamr_cosim.parking.model_units import ModelControllerUnit, ModelPlantUnit, ModelSensorUnit
from mamr_cosim.parking.outcome import ROW_COLUMNS
from mamr_cosim.parking.run import execute
from mamr_cosim.parking.system import SystemDescription
from mamr_cosim.parking.unit_spec import is_robot, make_unit, unit_kind


@pytest.mark.parametrize("spec, kind", [
    ("model", "model"), ("build/fmus/MamrPlant.fmu", "fmu"), ("replay:runs/x/frames.log", "replay"),
    ("pil", "pil"), ("/dev/ttyUSB0", "serial"), ("socket://localhost:7000", "serial"),
    ("ModelPlantUnit", "model"), ("FmuUnit", "fmu"), ("SerialPlantUnit", "serial"),
])
def test_a_unit_spec_names_its_kind(spec, kind):
    assert unit_kind(spec) == kind
    assert is_robot(spec) == (kind in ("serial", "pil"))


def test_the_parser_builds_the_model_units_and_refuses_what_a_role_cannot_be():
    assert type(make_unit("plant", "model")) is ModelPlantUnit
    assert type(make_unit("controller", "model")) is ModelControllerUnit
    assert type(make_unit("sensor", "model")) is ModelSensorUnit
    unit = ModelPlantUnit()
    assert make_unit("plant", unit) is unit and unit_kind(unit) == "unit"
    with pytest.raises(ConfigError, match="no in-process model for a unit named 'obstacle'"):
        make_unit("obstacle", "model")
    with pytest.raises(ConfigError, match="controller: '/dev/ttyUSB0' is neither an .fmu file nor 'model'"):
        make_unit("controller", "/dev/ttyUSB0")
    with pytest.raises(ConfigError, match="sensor: 'pil' is neither an .fmu file nor 'model'"):
        make_unit("sensor", "pil")
    pil = make_unit("plant", "pil")          # nothing starts before the run does
    assert type(pil).__name__ == "PilPlantUnit" and pil.rig is None and unit_kind(type(pil).__name__) == "pil"


def test_one_manoeuvre_checks_and_converts():
    m = Manoeuvre.of((0, 1, 30), (2, 0, 0, 1), (0, 0, 0), name="three")
    assert m == Manoeuvre("three", (0.0, 1.0, 30.0), ((2.0, 0.0, 0.0, 1), (0.0, 0.0, 0.0, 0)))
    assert m.target == (0.0, 0.0, 0.0)
    assert m.waypoint_string() == "2,0,0,fwd;0,0,0"
    for bad in (((0, 1), (2, 0, 0)), ((0, 1, 30),), ((0, 1, 30), (2, 0, 0, 2))):
        with pytest.raises(ConfigError):
            Manoeuvre.of(*bad)


def test_the_outcome_gives_the_summary_and_the_sweep_row():
    system = SystemDescription(plant="model", controller="model")
    outcome, result = execute(Manoeuvre.of((0, 1, 30), (2, 0, 0), name="exp1"), system)
    summary = outcome.as_summary()
    keys = ("run start target final_pose position_error heading_error_deg parked time_to_park sim_time "
            "wall_time phases brake_switches stopped_by fault fault_time csv units model_hash "
            "min_clearance collision system").split()
    assert list(summary) == keys
    assert summary["min_clearance"] is None and summary["collision"] is False     # no obstacles
    assert summary["system"]["step"] == 0.01 and outcome.stopped_by == "condition"
    last = dict(zip(result.columns, result.rows[-1], strict=True))
    assert outcome.parked and outcome.time_to_park == last["time"] == outcome.sim_time
    assert outcome.final_pose[:2] == [last["plant.x"], last["plant.y"]]
    assert outcome.position_error < 0.02 and outcome.fault == "none" and outcome.fault_time is None
    row = outcome.as_row()
    assert tuple(row) == ROW_COLUMNS
    assert row["phases"] == ">".join(outcome.phases) and row["phases"].endswith("PARKED")
    assert (row["final_x"], row["time_to_park"], row["fault_time"]) == (outcome.final_pose[0],
                                                                        outcome.time_to_park, "")
