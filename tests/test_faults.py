"""Actuator faults in the plant (issue 14, part 1): what each fault does, from when, exactly."""

import pytest

from mamr_cosim.model import ParameterError, Plant, PlantParams
from mamr_cosim.model.params import FAULTS

G = 9.81


def _run(params, commands, h=0.01):
    p = Plant(params)
    out = []
    for F, b1, b2 in commands:
        p.step(F, b1, b2, h)
        out.append((p.x, p.y, p.theta, p.u, p.omega))
    return p, out


def test_no_fault_and_a_fault_that_never_begins_are_the_healthy_robot():
    cmds = [(8.0 if k < 60 else 2.0, k % 7 < 3, k % 5 == 0) for k in range(150)]
    _, healthy = _run(PlantParams(), cmds)
    for fault in FAULTS[1:]:
        _, late = _run(PlantParams(fault=fault, fault_time=100.0), cmds)
        assert late == healthy, fault


def test_drive_off_coasts_and_both_brakes_stop_it_in_closed_form():
    """From the fault on no force: with both brakes on the robot stops in u/(2 mu_k g/3)."""
    mu_k = 0.7
    p = Plant(PlantParams(fault="drive_off", fault_time=0.5, mu_k=mu_k))
    for _ in range(50):
        p.step(10.0, False, False, 0.01)          # 0.5 s at 10 N, free rolling
    u0 = 10.0 / 3.0 * 0.5
    assert p.u == pytest.approx(u0, rel=1e-12)
    x0 = p.x
    t = 0.0
    while p.u > 0.0:
        p.step(10.0, True, True, 0.001)           # the drive is dead: the command does nothing
        t += 0.001
    a = 2 * mu_k * G / 3
    assert t == pytest.approx(u0 / a, abs=0.0015)
    assert p.x - x0 == pytest.approx(u0 ** 2 / (2 * a), abs=u0 * 0.001)   # first order in the substep


def test_drive_stuck_holds_the_force_of_the_moment_it_failed():
    p = Plant(PlantParams(fault="drive_stuck", fault_time=0.3))
    for k in range(100):
        p.step(6.0 if k < 30 else (-12.0 if k % 2 else 0.0), False, False, 0.01)
    assert p.u == pytest.approx(6.0 / 3.0 * 1.0, rel=1e-12)    # 6 N for the whole second


def test_a_fault_inside_a_step_begins_at_its_time_not_at_the_step():
    """Onset at 0.505 s within a 10 ms step: the same as stepping 5 ms up to it and on."""
    a = Plant(PlantParams(fault="drive_off", fault_time=0.505))
    b = Plant(PlantParams(fault="drive_off", fault_time=0.505))
    for _ in range(60):
        a.step(9.0, False, False, 0.01)
    for _ in range(120):
        b.step(9.0, False, False, 0.005)
    assert a.u == pytest.approx(9.0 / 3.0 * 0.505, rel=1e-12) and a.u == pytest.approx(b.u, rel=1e-12)
    assert a.x == pytest.approx(b.x, rel=1e-9)


@pytest.mark.parametrize("fault,brakes,expect", [
    ("brake_1_off", (True, False), "straight"),      # the left brake does nothing: no pivot
    ("brake_2_off", (False, True), "straight"),
    ("brake_1_on", (False, False), "left"),          # stays engaged: pivots on the left wheel (turns left)
    ("brake_2_on", (False, False), "right"),
])
def test_a_brake_that_is_off_ignores_its_command_and_one_that_is_on_stays_engaged(fault, brakes, expect):
    _, path = _run(PlantParams(fault=fault, fault_time=0.0), [(6.0, *brakes)] * 100)
    theta = path[-1][2]
    if expect == "straight":
        # 6 N on 3 kg for 1 s, no brake: x = a t^2 / 2 to first order in the 1 ms substep
        assert theta == 0.0 and path[-1][0] == pytest.approx(0.5 * 2.0 * 1.0 ** 2, abs=2.0 * 0.001)
    else:
        assert (theta > 0.3) if expect == "left" else (theta < -0.3)


def test_fault_state_saves_and_restores():
    """Saved before the onset, restored into a fresh plant: the stuck force is taken alike."""
    cmds = [(7.0 if k < 25 else 2.0, False, k > 40) for k in range(80)]
    params = PlantParams(fault="drive_stuck", fault_time=0.2)
    p, _ = _run(params, cmds[:15])
    state = p.get_state()
    rest = list(_continue(p, cmds[15:]))
    q = Plant(params)
    q.set_state(state)
    assert list(_continue(q, cmds[15:])) == rest
    assert q._stuck_force == p._stuck_force == 7.0


def _continue(p, cmds):
    for F, b1, b2 in cmds:
        p.step(F, b1, b2, 0.01)
        yield (p.x, p.y, p.theta, p.u, p.omega)


def test_an_unknown_fault_is_refused():
    with pytest.raises(ParameterError, match="parameter fault must be one of none, brake_1_off"):
        PlantParams(fault="brake_3_off")
    with pytest.raises(ParameterError, match="fault_time must be zero or positive"):
        PlantParams(fault="drive_off", fault_time=-1.0)


def test_the_plant_fmu_takes_the_fault_as_a_string_parameter(fmus):
    from mamr_cosim.cosim.fmi import FmuUnit

    u = FmuUnit(fmus["plant"], "plant")
    assert u.variables()["fault"].type == "String" and u.variables()["fault_time"].unit == "s"
    u.start(0.0, {"fault": "drive_off", "fault_time": 0.25})
    u.bind(["F_d", "brake_1", "brake_2"], ["u"])
    try:
        for k in range(50):
            u.set_inputs([9.0, False, False])
            u.do_step(k * 0.01, 0.01)
        assert u.get_outputs()[0] == pytest.approx(9.0 / 3.0 * 0.25, rel=1e-12)
    finally:
        u.stop()


# ------------------------------------------------------------------ the controller's fault outputs
# (issue 14: the monitor inside the controller, its outputs in the one variable table)

def _exp1(units=None, **plant):
    from mamr_cosim.runner import run_scenario
    from mamr_cosim.scenarios import SCENARIOS
    from mamr_cosim.system import SystemDescription

    units = units or {"plant": "model", "controller": "model"}
    system = SystemDescription(plant=units["plant"], controller=units["controller"],
                               plant_parameters=plant, stop_time=60.0)   # the CLI default
    return run_scenario(SCENARIOS["exp1"].runs[0], system)


def test_a_fault_free_run_reports_no_fault_and_fault_time_minus_one_throughout():
    summary, result = _exp1()
    assert summary["parked"] and summary["fault"] == "none" and summary["fault_time"] is None
    i, j = result.columns.index("controller.fault"), result.columns.index("controller.fault_time")
    assert {r[i] for r in result.rows} == {0} and {r[j] for r in result.rows} == {-1.0}


def test_the_fmu_and_the_in_process_controller_report_the_same_fault_at_the_same_time(fmus):
    from fmpy import read_model_description

    md = {v.name: v for v in read_model_description(str(fmus["controller"])).modelVariables}
    assert md["fault"].type == "Integer" and md["fault"].causality == "output"
    assert "5=drive_off; 6=drive_stuck" in md["fault"].description
    assert md["fault_time"].type == "Real" and md["fault_time"].unit == "s"
    fmu, fmu_result = _exp1(fmus, fault="drive_off", fault_time=5.0)
    model, model_result = _exp1(None, fault="drive_off", fault_time=5.0)
    assert fmu["fault"] == model["fault"] == "drive_off"
    assert fmu["fault_time"] == model["fault_time"] and 5.0 < fmu["fault_time"] < 6.0
    assert fmu_result.rows == model_result.rows
    i, j = model_result.columns.index("controller.fault"), model_result.columns.index("controller.fault_time")
    before = [r for r in model_result.rows if r[0] < model["fault_time"] - 1e-9]
    assert before and {(r[i], r[j]) for r in before} == {(0, -1.0)}
    assert model_result.rows[-1][i] == 5 and model_result.rows[-1][j] == model["fault_time"]


def _closed_loop(ctrl, plant, t0, t1, h=0.01):
    """Controller and plant in a loop from t0 to t1: the commands, phase and fault of each step."""
    out = []
    for k in range(int(round(t0 / h)), int(round(t1 / h))):
        cmd = ctrl.update(k * h, plant.x, plant.y, plant.theta, h)
        out.append((cmd, int(ctrl.phase), ctrl.fault, ctrl.fault_time))
        plant.step(*cmd, h)
    return out


def _same_after_a_json_round_trip(ctrl, plant, params, t0, t1):
    """Save both states at t0 (the controller's through JSON), run on to t1, restore into new
    objects and run again: the same steps. Returns the first run's."""
    import json

    from mamr_cosim.model import SmcController

    saved = json.loads(json.dumps(ctrl.get_state())), plant.get_state()
    first = _closed_loop(ctrl, plant, t0, t1)
    again, plant2 = SmcController(), Plant(params)
    again.set_state(saved[0])
    plant2.set_state(saved[1])
    assert _closed_loop(again, plant2, t0, t1) == first
    return first


def test_the_controller_state_with_its_monitor_round_trips_through_json_mid_detection():
    import math

    from mamr_cosim.model import SmcController

    params = PlantParams(fault="drive_off", fault_time=5.0)
    plant, ctrl = Plant(params, 0.0, 1.0, math.radians(30.0)), SmcController()
    _closed_loop(ctrl, plant, 0.0, 5.2)       # the fault began, not yet concluded
    assert ctrl.fault == 0 and ctrl.monitor.estimate_ready
    first = _same_after_a_json_round_trip(ctrl, plant, params, 5.2, 7.0)
    assert first[-1][2] == 5


def test_a_dead_drive_mid_slide_brakes_the_robot_to_rest_within_a_second():
    """exp1, drive off at 5 s (sliding on S1 at 0.5 m/s): named, braked, at rest, run ended."""
    summary, result = _exp1(fault="drive_off", fault_time=5.0)
    assert summary["fault"] == "drive_off" and summary["stopped_by"] == "drive fault"
    assert 5.0 < summary["fault_time"] <= 5.5 and summary["sim_time"] <= 5.6 and not summary["parked"]
    last = dict(zip(result.columns, result.rows[-1], strict=True))
    assert abs(last["plant.u"]) < 1e-3 and abs(last["plant.omega"]) < 1e-2
    assert last["controller.brake_1"] and last["controller.brake_2"] and last["controller.F_d"] == 0.0
    i = result.columns.index("controller.F_d")
    before = [r for r in result.rows if r[0] < summary["fault_time"] - 1e-9]
    assert max(r[i] for r in before) == 15.0     # the drive law asked for all it had


@pytest.mark.parametrize("fault,onset,named_by", [
    ("brake_1_off", 0.0, 6.0), ("brake_1_off", 5.0, 7.0), ("brake_2_off", 5.0, 6.5),
    ("brake_2_off", 0.0, 1.5)])
def test_exp1_parks_with_one_brake_dead(fault, onset, named_by):
    """Every pivot on the remaining brake (forward one way, backward the other), free rolling
    where the sliding law would call on the dead one, halts braked by the drive."""
    summary, result = _exp1(fault=fault, fault_time=onset)
    assert summary["fault"] == fault and onset < summary["fault_time"] < named_by
    assert summary["parked"] and summary["stopped_by"] == "condition"
    assert summary["position_error"] < 0.02 and abs(summary["heading_error_deg"]) < 2.0
    # after the detection the dead brake is never commanded
    dead = result.columns.index("controller.brake_1" if fault == "brake_1_off" else "controller.brake_2")
    after = [r for r in result.rows if r[0] > summary["fault_time"] + 1e-9]
    assert after and not any(r[dead] for r in after)


def test_one_brake_halt_brakes_with_the_drive_and_holds_with_the_good_brake():
    from mamr_cosim.model import ControllerParams
    from mamr_cosim.model.degraded import one_brake_halt
    from mamr_cosim.model.params import Fault

    p = ControllerParams()
    # rolling straight at 0.4 m/s: both brakes off, the drive against the motion
    assert one_brake_halt(Fault.BRAKE_2_OFF, 0.4, 0.0, p) == (-p.K2 * 0.4, False, False)
    # a coasting pivot about the good (left) wheel: u = b omega; the good brake holds, drive against
    assert one_brake_halt(Fault.BRAKE_2_OFF, 0.087, 0.72, p) == (-p.K2 * 0.087, True, False)
    # rolling straight at 5 cm/s: still the drive alone; at 2 cm/s the good (right) brake holds
    assert one_brake_halt(Fault.BRAKE_1_OFF, -0.05, 0.0, p) == (p.K2 * 0.05, False, False)
    assert one_brake_halt(Fault.BRAKE_1_OFF, -0.02, 0.0, p) == (p.K2 * 0.02, False, True)
    assert one_brake_halt(Fault.BRAKE_1_OFF, 0.001, 0.0, p) == (0.0, False, True)


def test_a_stall_that_a_stuck_brake_or_a_dead_drive_explains_is_probed_with_both_brakes_off():
    """exp1's first pivot stalls with Brake 1 stuck on (both wheels hold) exactly as with a dead
    drive; the controller releases both brakes with a gentle force: the stuck brake pivots the
    robot about its wheel (brake_1_on), the dead drive leaves it at rest (drive_off)."""
    stuck, result = _exp1(fault="brake_1_on")
    assert stuck["fault"] == "brake_1_on" and 0.6 < stuck["fault_time"] < 3.0
    i = result.columns.index("controller.F_d")
    b1, b2 = result.columns.index("controller.brake_1"), result.columns.index("controller.brake_2")
    probe = [r for r in result.rows if not r[b1] and not r[b2] and r[0] < stuck["fault_time"]]
    assert probe and {abs(r[i]) for r in probe} == {2.5}
    dead, _ = _exp1(fault="drive_off")
    assert dead["fault"] == "drive_off" and dead["fault_time"] < 3.0 and dead["stopped_by"] == "drive fault"


def test_a_sweep_file_takes_the_plants_fault_as_text_and_the_results_read_back(tmp_path):
    from mamr_cosim.sweep import ResultsFile, parse_sweep, read_results

    sweep = parse_sweep('[start]\nx = [0.0, 1.0]\n[plant]\nfault = ["brake_1_off", "brake_2_off"]\n'
                        'fault_time = 0.5\n')
    rows = sweep.manoeuvres()
    assert sorted((r["start_x"], r["plant.fault"]) for r in rows) == [
        (0.0, "brake_1_off"), (0.0, "brake_2_off"), (1.0, "brake_1_off"), (1.0, "brake_2_off")]
    assert {r["plant.fault_time"] for r in rows} == {0.5}
    fixed = parse_sweep('[plant]\nfault = "brake_2_off"\n').manoeuvres()
    assert [r["plant.fault"] for r in fixed] == ["brake_2_off"]
    path = tmp_path / "results.csv"
    out = ResultsFile(path, ["id", "plant.fault", "parked"])
    out.open()
    out.write({"id": 0, "plant.fault": "brake_2_off", "parked": True})
    out.close()
    assert read_results(path) == [{"id": 0, "plant.fault": "brake_2_off", "parked": True}]


# ------------------------------------------------------------------ a brake stuck on (stuck_brake.py)
def test_a_slide_on_both_brakes_runs_straight_on_equal_wheels_and_curves_on_unequal_ones():
    """The strategy's premise, closed form: sliding on both brakes (one stuck) with F_max the
    robot gains (F - 2 mu_k m g / 3) / m and keeps its heading; with unequal wheels it turns
    toward the stronger one at omega = b (mu_1 - mu_2) g / (3 |alpha| u)."""
    p = Plant(PlantParams(fault="brake_1_on"))
    p.u = 0.3
    for _ in range(50):
        p.step(15.0, True, True, 0.01)
    assert p.u == pytest.approx(0.3 + 0.5 * (15.0 - 2 * 0.7 * 3.0 * G / 3) / 3.0, abs=1e-6)
    assert p.theta == 0.0 and p.y == 0.0
    unequal = PlantParams(fault="brake_1_on", mu_k_1=0.7, mu_s_1=0.9, mu_k_2=0.63, mu_s_2=0.81)
    p = Plant(unequal)
    p.u = 0.5
    for _ in range(300):
        p.step((0.7 + 0.63) * 3.0 * G / 3, True, True, 0.01)
    assert p.omega == pytest.approx(0.12 * 0.07 * G / (3 * 0.10 * p.u), rel=0.05)


def test_the_stuck_wheels_goal_puts_the_centre_on_the_target_after_the_last_pivot():
    """A pivot about the stuck wheel keeps its ground point (the plant), and with that point at
    target_wheel(target) the centre is at the target once the heading is theta_f."""
    import math
    import random

    from mamr_cosim.model import ControllerParams
    from mamr_cosim.model.params import Fault
    from mamr_cosim.model.stuck_brake import StuckBrakeDriver, wheel_point

    rng = random.Random(4)
    for fault, side in ((Fault.BRAKE_1_ON, 1.0), (Fault.BRAKE_2_ON, -1.0)):
        d = StuckBrakeDriver(fault, ControllerParams())
        for _ in range(20):
            target = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi))
            wx, wy = d.target_wheel(target)
            # the body point (alpha, side b) from the centre, rotated by theta_f
            c, s = math.cos(target[2]), math.sin(target[2])
            assert wx - (c * -0.10 - s * side * 0.12) == pytest.approx(target[0], abs=1e-12)
            assert wy - (s * -0.10 + c * side * 0.12) == pytest.approx(target[1], abs=1e-12)
        plant = Plant(PlantParams(fault=FAULTS[fault]), 0.3, -0.2, 0.4)
        w0 = wheel_point(plant.x, plant.y, plant.theta, side, -0.10, 0.12)
        for k in range(100):      # a pivot pushed forward below the stuck wheel's grip, coasting
            plant.step(4.0 if k < 40 else 0.0, side > 0, side < 0, 0.01)
        assert side * (plant.theta - 0.4) == pytest.approx(1.2474, abs=1e-3)   # forward: toward it
        w1 = wheel_point(plant.x, plant.y, plant.theta, side, -0.10, 0.12)
        assert math.hypot(w1[0] - w0[0], w1[1] - w0[1]) < 1e-9


@pytest.mark.parametrize("fault", ["brake_1_on", "brake_2_on"])
@pytest.mark.parametrize("onset", [0.0, 5.0])
def test_exp1_parks_with_a_brake_stuck_on(fault, onset):
    """Pivots about the stuck wheel, launches, slides on both brakes, parks (issue 14 asks
    5 cm and 5 deg; 9.6-13.9 mm and 0.34 deg measured)."""
    summary, result = _exp1(fault=fault, fault_time=onset)
    assert summary["fault"] == fault and onset < summary["fault_time"] < onset + 2.5
    assert summary["parked"] and summary["stopped_by"] == "condition"
    assert summary["position_error"] < 0.02 and abs(summary["heading_error_deg"]) < 2.0
    assert summary["time_to_park"] < 25.0
    # after the detection the stuck brake is never commanded off (nothing could turn about
    # the other wheel), and the robot slid on both brakes
    stuck = result.columns.index("controller.brake_1" if fault == "brake_1_on" else "controller.brake_2")
    other = result.columns.index("controller.brake_2" if fault == "brake_1_on" else "controller.brake_1")
    F = result.columns.index("controller.F_d")
    after = [r for r in result.rows if r[0] > summary["fault_time"] + 1e-9]
    assert after and all(r[stuck] for r in after)
    assert any(r[other] and r[F] > 13.0 for r in after)


def test_a_drive_too_weak_to_slide_on_both_brakes_stops_with_the_reason():
    """6 kg: 2 mu_s N = 35 N and even the launch (one wheel's 17.7 N) is out of reach of 15 N."""
    summary, result = _exp1(fault="brake_1_on", m=6.0)
    assert summary["fault"] == "brake_1_on" and not summary["parked"]
    assert summary["stopped_by"] == "controller: drive too weak for the friction"
    assert summary["sim_time"] < 10.0        # the run ends there, not at the 60 s limit
    last = dict(zip(result.columns, result.rows[-1], strict=True))
    assert abs(last["plant.u"]) < 1e-3 and abs(last["plant.omega"]) < 1e-2
    assert last["controller.brake_1"] and last["controller.brake_2"] and last["controller.F_d"] == 0.0


def test_the_stuck_brake_leg_round_trips_through_json_mid_slide():
    import math

    from mamr_cosim.model import Phase, SmcController

    params = PlantParams(fault="brake_2_on")
    plant, ctrl = Plant(params, 0.0, 1.0, math.radians(30.0)), SmcController()
    head = _closed_loop(ctrl, plant, 0.0, 6.0)
    assert ctrl.fault == 4 and ctrl.phase == Phase.STUCK_SLIDE and head[-1][1] == int(Phase.STUCK_SLIDE)
    _same_after_a_json_round_trip(ctrl, plant, params, 6.0, 9.0)


def test_the_stall_probe_pushes_one_way_so_a_stuck_brake_is_not_taken_for_a_dead_drive():
    """Capture-volume start (0, 1.5, 135 deg), Brake 1 stuck: the probe (both brakes off)
    pivots the robot about the stuck wheel; the pivot law's demand then flipped sign every
    0.1-0.2 s and the probe with it, no force held long enough to judge, and after 1 s the
    stall was called drive_off (a stop). The probe keeps the direction it began with."""
    from mamr_cosim.runner import run_scenario
    from mamr_cosim.scenarios import ScenarioRun
    from mamr_cosim.system import SystemDescription

    system = SystemDescription(plant="model", controller="model", plant_parameters={"fault": "brake_1_on"},
                               stop_time=60.0)
    summary, result = run_scenario(ScenarioRun("cv166", (0.0, 1.5, 135.0), ((2.0, 0.0, 0.0, 0),)), system)
    assert summary["fault"] == "brake_1_on" and summary["fault_time"] < 3.0
    assert summary["parked"] and summary["position_error"] < 0.02
    i, b1, b2 = (result.columns.index(f"controller.{n}") for n in ("F_d", "brake_1", "brake_2"))
    probe = [r[i] for r in result.rows if not r[b1] and not r[b2] and r[0] < summary["fault_time"]]
    assert probe and len({f for f in probe}) == 1 and abs(probe[0]) == 2.5
