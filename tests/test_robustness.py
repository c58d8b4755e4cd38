"""Issue 12: the controller parks outside the nominal robot, or stops safely, and its path
depends continuously on the parameters (in-process runs through mamr_cosim.envelope)."""

import json
import math

import pytest

from mamr_cosim.envelope import (
    CASES,
    SENSITIVITY,
    EnvelopeCase,
    Manoeuvre,
    paper_runs,
    parks,
    sensitivity,
    simulate,
)
from mamr_cosim.model import STOP_REASONS, ControllerParams, Phase, Plant, PlantParams, SmcController
from mamr_cosim.model.supervisor import give_up

# the default run keeps the two runs the bound was hardest for (exp1's re-approach, exp5's two
# legs); the other seven (1.5 s of CPU each) run in CI (-m "slow or not slow")
_SENSITIVE = ("exp1", "exp5")


@pytest.mark.parametrize("run", [r if r in _SENSITIVE else pytest.param(r, marks=pytest.mark.slow)
                                 for r in sorted(paper_runs())])
def test_a_tenth_of_a_percent_of_any_parameter_moves_a_paper_run_little(run):
    # issue 12's bound, every paper run, each of the 6 gains and m, I, mu_k, mu_s, alpha, b by
    # +-0.1 %: at most 20 mm between the two paths at equal times, 0.5 s in time to park.
    # Before: Kp = 16.001 moved exp1 by 400 mm (a re-approach decided on a hair), a re-pivot
    # at B moved exp5's second leg by 400 mm, then the creep back to B at v_coast after the
    # final pivot moved it 23.3 mm (Kd -0.1 %); now exp5's worst is 15.6 mm, the others 8.4 mm
    rows = sensitivity(paper_runs()[run])
    assert len(rows) == 2 * len(SENSITIVITY)
    worst = max(rows, key=lambda r: r[3])
    assert worst[3] <= 0.020, worst
    assert max(r[4] for r in rows) <= 0.5


def test_low_friction_parks_without_running_away():
    # before: 91.6 m/s and 2 km away, pivot wheel sliding under F_d = 8 N in REACH_S1
    out = simulate(CASES["low_friction_exp1"])
    assert parks(out), out
    assert out["max_speed"] < 1.0
    assert out["max_line_distance"] < 0.5


def test_heavy_robot_parks_promptly():
    # before: m = 6 kg parked after 52.6 s with 3579 brake switches
    out = simulate(CASES["heavy_m6"])
    assert parks(out), out
    assert out["time_to_park"] < 20.0
    assert out["brake_switches"] < 1500


def test_heavy_high_friction_robot_rolls_free_and_parks():
    # m g mu_k / 3 = 19.6 N > F_max = 15 N: one brake's kinetic friction beats the drive
    out = simulate(CASES["high_friction_heavy"])
    assert parks(out), out
    assert out["max_speed"] < ControllerParams().v_max + ControllerParams().v_guard


def test_target_ten_metres_ahead_does_not_overshoot():
    # before: overshot to 10.5 m and parked after 31.5 s
    out = simulate(CASES["target_10m_ahead"], record=True)
    assert parks(out), out
    assert max(x for _, x, _, _ in out["path"]) <= 10.02
    assert out["time_to_park"] < 35.0
    assert out["max_speed"] <= ControllerParams().v_max + ControllerParams().v_guard


def test_turn_in_place_parks():
    out = simulate(CASES["turn_180_in_place"])
    assert parks(out), out
    # before: a 180 deg pivot about one wheel swung the CoM 0.31 m, then the approach point on
    # the final line approach_distance away: 0.52 m.  Now a slide puts the axle midpoint on the
    # target and pivots on alternating wheels turn about it: 0.117 m (a one-way turn cannot
    # stay below -alpha - lateral_tol / pi = 0.094 m, docs/controller.md)
    assert out["max_line_distance"] <= 0.125
    assert out["max_speed"] < 0.2
    assert out["time_to_park"] < 20.0


#: turns in place (start, target) with a few centimetres of offset, and their measured
#: largest distance from the start-target segment (in-process, 10 ms, 2026-12-16)
TURNS_IN_PLACE = [((0.0, 0.0, 0.0), (0.0, 0.0, 90.0), 0.117),
                  ((0.0, 0.0, 0.0), (0.0, 0.0, 135.0), 0.117),
                  ((0.0, 0.0, 0.0), (0.0, 0.0, -170.0), 0.117),
                  ((0.03, -0.02, 10.0), (0.0, 0.0, 100.0), 0.101),
                  ((-0.02, 0.03, -30.0), (0.0, 0.0, 105.0), 0.118),
                  ((0.02, 0.02, 0.0), (0.0, 0.0, -170.0), 0.119),
                  ((0.0, 0.0, 45.0), (0.03, 0.0, -135.0), 0.124)]


@pytest.mark.parametrize("start,target,line", TURNS_IN_PLACE)
def test_large_heading_changes_in_place_stay_near_the_start(start, target, line):
    out = simulate(Manoeuvre(start=start, waypoints=(target + (0,),)))
    assert parks(out), out
    # measured: 4.3-13.0 mm, at most 0.41 deg, 9.8-18.4 s
    assert out["position_error"] <= 0.015 and abs(out["heading_error_deg"]) <= 1.0
    assert out["max_line_distance"] == pytest.approx(line, abs=0.005)
    assert out["time_to_park"] < 20.0


@pytest.mark.parametrize("start,target,line", TURNS_IN_PLACE[2:5])
def test_turns_in_place_on_the_rig_stay_near_the_start(start, target, line):
    # the rig's motor, brake delays, rolling resistance and 120 Hz mocap with latency and noise
    man = Manoeuvre(start=start, waypoints=(target + (0,),), plant=RIG_PLANT, latency=0.008,
                    noise_xy=0.0002, noise_theta=math.radians(0.11), frame_rate=120.0, seed=1)
    out = simulate(man)
    assert parks(out), out
    # measured: 2.2-14.4 mm, at most 0.57 deg, 0.105-0.123 m, 12.8-18.9 s
    assert out["position_error"] <= 0.018 and abs(out["heading_error_deg"]) <= 1.0
    assert out["max_line_distance"] <= 0.13
    assert out["time_to_park"] < 25.0


@pytest.mark.parametrize("rig", [False, True])
def test_turn_in_place_raises_no_fault_alarm(rig):
    # the fault monitor watches every command: pivots on alternating wheels and the slides
    # between them are no brake or drive fault
    from mamr_cosim.envelope import manoeuvre_system
    from mamr_cosim.runner import run_scenario

    man = Manoeuvre(start=(0.0, 0.0, 0.0), waypoints=((0.0, 0.0, 180.0, 0),),
                    plant=RIG_PLANT if rig else {})
    system, run = manoeuvre_system(man)
    summary, _ = run_scenario(run, system.replace(stop_when="controller.parked"))
    assert summary["parked"]
    assert summary["fault"] == "none"


@pytest.mark.xfail(strict=True, reason=(
    "issue 12: a turn in place about the axle midpoint strays 0.117 m (before: 0.52 m). No turn "
    "that only ever turns one way can stay within 5 cm: dl/dtheta = -alpha - a bounds it below by "
    "-alpha Theta / (Theta + 1) = 7.6 cm at 180 deg (9.4 cm parking within lateral_tol); 5 cm needs "
    "turning back and forth, >= 6 rad of pivots in all (docs/controller.md, 'Turning in place')"))
def test_turn_in_place_stays_within_a_few_centimetres():
    out = simulate(CASES["turn_180_in_place"])
    assert parks(out) and out["max_line_distance"] <= 0.05


@pytest.mark.parametrize("delay", [0.0, 0.03])
def test_brake_delays_and_coarse_step_still_park(delay):
    man = Manoeuvre(step=0.05, brake_delay_on=delay, brake_delay_off=delay)
    out = simulate(man)
    assert parks(out), out


def test_noisy_late_pose_still_parks():
    man = Manoeuvre(latency=0.02, noise_xy=0.001, noise_theta=math.radians(0.3), seed=3)
    out = simulate(man)
    assert parks(out), out


def test_supervisor_halts_a_robot_that_is_too_fast():
    # a robot already rolling at 1 m/s: both brakes until it stops, then the leg is planned again
    plant = Plant(PlantParams(), 0.0, 0.0, 0.0)
    plant.u = 1.0
    ctrl = SmcController(ControllerParams(), [(5.0, 0.0, 0.0, 0)])
    h = 0.01
    halt_from = stopped = None
    for k in range(300):
        F, left, right = ctrl.update(k * h, plant.x, plant.y, plant.theta, h)
        if halt_from is None and ctrl.phase == Phase.RECOVER:
            halt_from = k
            assert plant.u > ControllerParams().v_max + 0.5 * ControllerParams().v_guard
        if halt_from is not None and stopped is None:
            if plant.u <= 0.0:
                stopped = k
            else:
                assert (F, left, right) == (0.0, True, True)     # both brakes until it stops
        plant.step(F, left, right, h)
    assert halt_from is not None and halt_from <= 10
    assert ctrl.mode.replans == 1
    assert ctrl.stop_reason == 0


def test_a_stop_reason_is_reported_only_once_the_robot_is_at_rest():
    # giving up at 0.4 m/s: both brakes, no force at once; stop_reason when it has stopped
    plant = Plant(PlantParams(), 0.0, 0.0, 0.0)
    plant.u = 0.4
    ctrl = SmcController(ControllerParams(), [(5.0, 0.0, 0.0, 0)])
    h = 0.01
    for k in range(3):          # the controller sees it move
        plant.step(*ctrl.update(k * h, plant.x, plant.y, plant.theta, h), h)
        plant.u = 0.4
    give_up(ctrl, 3)
    reported = None
    for k in range(3, 100):
        F, left, right = ctrl.update(k * h, plant.x, plant.y, plant.theta, h)
        assert (F, left, right) == (0.0, True, True)
        if ctrl.stop_reason and reported is None:
            reported = k
            assert abs(plant.u) < ControllerParams().v_stop
        if reported is None:
            assert ctrl.stop_reason == 0
        plant.step(F, left, right, h)
    # 0.4 m/s on both brakes (2 mu_k g / 3 = 4.58 m/s^2) stops in 0.087 s; then the rate window
    assert reported is not None and 9 <= reported <= 25 and ctrl.stop_reason == 3


def test_a_pivot_that_cannot_hold_stops_with_a_reason():
    # no static friction to speak of: the pivot wheel slides under any force the drive gives
    man = Manoeuvre(plant={"mu_k": 0.02, "mu_s": 0.02}, stop_time=120.0)
    out = simulate(man)
    assert not out["parked"]
    assert out["stopped_by"] in STOP_REASONS.values() and out["stopped_by"], out
    assert out["max_speed"] < 1.0


def test_state_round_trip_keeps_the_adaptation():
    plant = Plant(PlantParams(), 0.0, 1.0, math.radians(30.0))
    ctrl = SmcController(ControllerParams(), [(2.0, 0.0, 0.0, 0)])
    for k in range(400):
        F, left, right = ctrl.update(k * 0.01, plant.x, plant.y, plant.theta, 0.01)
        plant.step(F, left, right, 0.01)
    saved = ctrl.get_state()
    other = SmcController(ControllerParams(), [(2.0, 0.0, 0.0, 0)])
    other.set_state(saved)
    # (as JSON text: a fault time of nan is not equal to itself once it is a new float, as it
    # is when the compiled build keeps it as a C double)
    assert json.dumps(other.get_state()) == json.dumps(saved)
    ctrl.update(4.0, plant.x, plant.y, plant.theta, 0.01)
    assert json.dumps(other.get_state()) == json.dumps(saved)          # the saved state is a copy
    assert other.phase == Phase(saved["mode"]["phase"])


def test_envelope_runs_through_the_one_run_function():
    # issue 9: no second run loop; simulate's path is the record of run_scenario on the same
    # system, and its outcome is the point where the controller declared parked (the row
    # after, in the record, has the plant stepped once more)
    from mamr_cosim.envelope import manoeuvre_system
    from mamr_cosim.runner import run_scenario

    man = Manoeuvre(latency=0.01, noise_xy=0.0005, seed=5)
    out = simulate(man, record=True)
    system, run = manoeuvre_system(man)
    assert system.order == ("sensor", "controller", "plant")
    assert system.units == {"plant": "model", "controller": "model", "sensor": "model"}
    summary, result = run_scenario(run, system.replace(stop_when="controller.parked"))
    xs, ys = result.column("plant.x"), result.column("plant.y")
    assert len(out["path"]) == len(xs) - 1
    assert [(p[1], p[2]) for p in out["path"]] == list(zip(xs[:-1], ys[:-1], strict=True))
    assert summary["time_to_park"] == pytest.approx(out["time_to_park"] + man.step, abs=1e-9)
    # the summary also counts the change from the controller's start values (brakes off)
    # to its first command (one brake on)
    assert summary["brake_switches"] == out["brake_switches"] + 1


def test_sweep_report_counts_parked_within_tolerance_and_safe_stops():
    from mamr_cosim.envelope import sweep_report

    def row(parked, err, deg, ttp, stopped_by, error=""):
        return {"parked": parked, "position_error": err, "heading_error_deg": deg, "time_to_park": ttp,
                "stopped_by": stopped_by, "error": error}

    rows = [row(True, 0.001, 0.5, 10.0, "condition"), row(True, 0.004, -1.5, 20.0, "condition"),
            row(True, 0.010, 0.1, 30.0, "condition"), row(True, 0.030, 0.1, 12.0, "condition"),
            row(False, 0.5, 3.0, None, "controller: pivot slipping"),
            row(False, 2.0, 40.0, None, "time limit"), row(None, None, None, None, "", "CosimError: x")]
    rep = sweep_report(rows)
    assert rep["n"] == 7
    assert rep["parked_fraction"] == pytest.approx(3 / 7)
    assert (rep["stopped_safely"], rep["failed"], rep["errors"]) == (1, 2, 1)
    assert rep["stopped_by"] == {"condition": 1, "controller: pivot slipping": 1, "time limit": 1, "error": 1}
    assert rep["position_error_mm"][50] == pytest.approx(4.0)
    assert rep["position_error_mm"][100] == pytest.approx(10.0)
    assert rep["heading_error_deg"][90] == pytest.approx(1.5)
    assert rep["time_to_park_s"][50] == 20.0
    assert rep["max_position_error_mm"] == pytest.approx(2000.0)


#: the rig (params/rig.toml) without its friction, which these tests set per wheel
RIG_PLANT = {"F_deadzone": 1.5, "v_noload": 1.5, "tau_motor": 0.01, "brake_delay_on": 0.025,
             "brake_delay_off": 0.015, "c_roll": 0.015}


def test_unequal_wheels_with_the_rig_sensor_park():
    # before: sgn(S) on a worn Brake 2 wheel (mu_k 0.31 against 0.74) with the mocap's noise
    # and the brake delays limit-cycled 5-9 deg off theta_d all along S1, ended 4-7 cm beside
    # the final line and re-approached until the time limit (sweep manoeuvre 5 of
    # examples/robustness.toml with params/rig.toml)
    man = Manoeuvre(start=(-6.5, 0.4, 73.0), waypoints=((0.0, 0.0, 19.5, 0),),
                    plant={**RIG_PLANT, "m": 5.4, "mu_k_1": 0.74, "mu_s_1": 0.95, "mu_k_2": 0.31,
                           "mu_s_2": 0.89},
                    latency=0.008, noise_xy=0.0002, noise_theta=math.radians(0.11), frame_rate=120.0, seed=1)
    out = simulate(man)
    assert parks(out), out
    assert out["time_to_park"] < 30.0
    assert out["max_line_distance"] < 0.2


def test_endless_re_approaches_end_in_a_reasoned_stop():
    # a parking tolerance no halt can meet (the pivots end within heading_tol = 0.5 deg): every
    # halt on S2 is a correction, and after max_attempts of them the controller stops with the
    # robot at rest (before max_attempts, sweep robots whose halts kept missing the final line
    # re-approached until the time limit)
    man = Manoeuvre(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                    controller={"park_heading_tol": 1e-5, "max_attempts": 4.0}, stop_time=120.0)
    out = simulate(man)
    assert not out["parked"]
    assert out["stopped_by"] == STOP_REASONS[3]
    # exp1 parks at 9.9 s; the corrections start from there and are quick (nothing to slide)
    assert 9.8 < out["sim_time"] < 15.0
    assert out["position_error"] < 0.01
    assert out["max_speed"] < ControllerParams().v_max + ControllerParams().v_guard


@pytest.mark.parametrize("deg", [120.0, -150.0, 30.0, 179.0])
def test_a_start_on_the_final_line_parks_whatever_the_final_heading(deg):
    """Started on the target's line, aligned, 0.5 m short: the S2 slide at once. The supervisor's
    heading check read the reset theta_d (0) on that first step, so a final heading over 1 rad
    stopped with 'no progress' after 0.07 s (issue 21's planner replay found it)."""
    t = math.radians(deg)
    target = (0.5 * math.cos(t), 0.5 * math.sin(t), deg, 0)
    out = simulate(EnvelopeCase(start=(0.0, 0.0, deg), waypoints=(target,)))
    assert out["parked"] and out["stopped_by"] == "parked"
    assert out["position_error"] < 0.01 and out["time_to_park"] < 4.0
