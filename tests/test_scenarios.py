"""Every paper scenario, co-simulated through the two FMUs, parks precisely."""

import math

import pytest

from mamr_cosim.model import ControllerParams, Phase
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import SystemDescription

ALL_RUNS = [r for s in SCENARIOS.values() for r in s.runs]


@pytest.fixture(scope="module")
def fmu_system(fmus):
    return SystemDescription(plant=fmus["plant"], controller=fmus["controller"])


@pytest.mark.parametrize("run", ALL_RUNS, ids=[r.name for r in ALL_RUNS])
def test_paper_scenario_parks_through_the_fmus(run, fmu_system, tmp_path):
    summary, result = run_scenario(run, fmu_system, tmp_path)
    assert summary["parked"], summary
    assert summary["position_error"] <= 0.02
    assert abs(summary["heading_error_deg"]) <= 2.0
    assert summary["time_to_park"] <= 60.0
    assert summary["phases"][-1] == "PARKED"
    # the CSV on disk holds the whole run
    lines = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert len(lines) == len(result.rows) + 1
    assert summary["model_hash"] and len(summary["model_hash"]) == 12


def test_first_experiment_visits_the_paper_phases_with_the_paper_brakes(fmu_system):
    run = SCENARIOS["exp1"].runs[0]
    summary, result = run_scenario(run, fmu_system)
    assert summary["phases"] == ["REACH_S1", "SLIDE_S1", "REACH_S2", "STOP_S2", "PARKED"]
    d = result.as_arrays()
    phase = d["controller.phase"].astype(int)
    b1, b2 = d["controller.brake_1"], d["controller.brake_2"]

    def brakes(p):
        sel = phase == int(p)
        return set(zip(b1[sel].astype(int), b2[sel].astype(int), strict=True))

    # reaching S1: pivot on Brake 2 (right, closer to the target), Brake 1 off
    # (both together where the heading enters heading_tol: they stop the turn)
    assert (0, 1) in brakes(Phase.REACH_S1) and brakes(Phase.REACH_S1) <= {(0, 1), (1, 1)}
    # sliding on S1: the brakes switch between Brake 1 and Brake 2 (and close together to halt)
    assert {(1, 0), (0, 1)} <= brakes(Phase.SLIDE_S1)
    # reaching S2: pivot on Brake 1 (left)
    assert (1, 0) in brakes(Phase.REACH_S2) and brakes(Phase.REACH_S2) <= {(1, 0), (1, 1)}
    # slide and stop on S2, then parked with both brakes on and no drive
    assert {(1, 0), (0, 1)} <= brakes(Phase.STOP_S2)
    assert brakes(Phase.PARKED) == {(1, 1)}
    assert d["controller.F_d"][-1] == 0.0
    # the paper's effort plot: F_d bounded below by the dead zone while reaching and sliding
    # (0 only above the cruise speed, where the drive stops pushing: docs/controller.md)
    F = d["controller.F_d"]
    sliding = phase == int(Phase.SLIDE_S1)
    driving = sliding & ((b1 + b2) == 1)
    v_max = ControllerParams().v_max
    assert ((abs(F[driving]) >= 2.0 - 1e-12) | ((F[driving] == 0.0) & (d["plant.u"][driving] > v_max))).all()
    assert (F[driving] == 0.0).sum() < 0.1 * driving.sum()
    # heading converges to the S1 angle atan2(0 - y, 2 - x) before sliding starts
    first_slide = int(sliding.argmax())
    x, y, th = d["plant.x"][first_slide], d["plant.y"][first_slide], d["plant.theta"][first_slide]
    assert th == pytest.approx(math.atan2(-y, 2 - x), abs=math.radians(0.6))


def test_three_point_parking_drives_backward_on_the_second_leg(fmu_system):
    run = SCENARIOS["exp5"].runs[0]
    summary, result = run_scenario(run, fmu_system)
    d = result.as_arrays()
    leg2 = d["controller.waypoint"] == 1
    assert leg2.any()
    assert (d["plant.u"][leg2] <= 1e-9).all()          # backward (or at rest) only
    assert d["plant.u"][leg2].min() < -0.1
    assert summary["parked"] and summary["position_error"] <= 0.02


def test_in_process_run_is_bit_identical_to_the_fmu_run(fmu_system):
    run = SCENARIOS["exp3"].runs[0]
    _, fmu = run_scenario(run, fmu_system)
    _, model = run_scenario(run, SystemDescription(plant="model", controller="model"))
    assert fmu.columns == model.columns
    assert fmu.rows == model.rows
