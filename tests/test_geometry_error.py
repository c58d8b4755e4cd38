"""Issue 20: the braked wheels a few centimetres from where the controller assumes them.

A slip is a wheel that moves, not a pose that differs from the model's prediction: a pivot
about a wheel up to ``slip_geometry_tol`` from the assumed one is no slip, a held wheel that
slides is one (closed loops of the pure plant, the sensor and the controller).
"""

import math

import pytest

from mamr_cosim.model import ControllerParams, Plant, PlantParams, SensorParams, SmcController
from mamr_cosim.model.geometry import body_point
from mamr_cosim.model.phases import Event
from mamr_cosim.model.sensor import MocapSensor
from mamr_cosim.model.supervisor import PIVOT_SLIPS, SLIP_MARGIN, wheel_moved

P = ControllerParams()


# ------------------------------------------------------------------ the test itself
def _rotated_about(pivot, start, dth):
    """Pose ``start`` rotated by ``dth`` about the ground point ``pivot``."""
    x, y, th = start
    c, s = math.cos(dth), math.sin(dth)
    dx, dy = x - pivot[0], y - pivot[1]
    return pivot[0] + c * dx - s * dy, pivot[1] + s * dx + c * dy, th + dth


@pytest.mark.parametrize("dth", [0.1, 0.5, 1.5, 3.0, -2.0])
def test_a_pivot_about_a_wheel_3_cm_off_in_alpha_and_b_is_no_slip(dth):
    start = (0.3, -0.2, 0.4)
    assumed = (P.alpha, P.b)
    true = (P.alpha - 0.03, P.b + 0.03)          # 4.24 cm from the assumed wheel
    anchor = body_point(*start, *assumed) + (start[2],)
    pose = _rotated_about(body_point(*start, *true), start, dth)
    assert not wheel_moved(anchor, *pose, *assumed, P.slip_dist, P.slip_geometry_tol)
    # the old test (no geometry allowance) called it a slip once the assumed point moved 1 cm
    moved = 2 * math.hypot(0.03, 0.03) * abs(math.sin(dth / 2))
    assert wheel_moved(anchor, *pose, *assumed, P.slip_dist, 0.0) == (moved > P.slip_dist)


@pytest.mark.parametrize("dth", [0.0, 0.05, 0.1, 0.3, 1.5])
def test_a_held_wheel_that_slides_is_a_slip(dth):
    # a pivot about the assumed wheel and a slide of that wheel: a slip beyond slip_dist, and beyond
    # what a wheel geometry_tol off explains by half of slip_dist (the old test while 2 tol sin(dth/2)
    # is below half of slip_dist: dth < 6.4 deg)
    start = (0.0, 0.0, 0.0)
    anchor = body_point(*start, P.alpha, -P.b) + (0.0,)
    x, y, th = _rotated_about(anchor[:2], start, dth)
    slide = max(P.slip_dist, SLIP_MARGIN * P.slip_dist + 2 * P.slip_geometry_tol * math.sin(abs(dth) / 2))
    assert (slide == P.slip_dist) == (dth < 0.11)
    assert not wheel_moved(anchor, x + slide - 0.001, y, th, P.alpha, -P.b, P.slip_dist, P.slip_geometry_tol)
    assert wheel_moved(anchor, x + slide + 0.001, y, th, P.alpha, -P.b, P.slip_dist, P.slip_geometry_tol)


# ------------------------------------------------------------------ closed loop
def _closed_loop(start, target, plant, sensor=None, h=0.01, T=90.0):
    """Run to park or stop; return (controller, plant, the held wheel's true motion at each slip)."""
    pp = PlantParams(**plant)
    robot = Plant(pp, start[0], start[1], math.radians(start[2]))
    mocap = MocapSensor(SensorParams(**sensor), robot.x, robot.y, robot.theta) if sensor else None
    ctrl = SmcController(ControllerParams(), [(target[0], target[1], math.radians(target[2]), 0)])
    true_anchor, moved = None, []
    for k in range(int(T / h) + 1):
        t = k * h
        pose = mocap.update(t, robot.x, robot.y, robot.theta) if mocap else (robot.x, robot.y, robot.theta)
        began = ctrl.leg.anchor is None
        F, left, right = ctrl.update(t, *pose, h)
        if began and ctrl.leg.anchor is not None:       # a pivot began: where its wheel truly is
            side = ctrl.leg.pivot
            true_anchor = body_point(robot.x, robot.y, robot.theta, pp.alpha, side * pp.b)
        if any(ev == Event.SLIPPED for _, ev, _ in ctrl.transitions) or ctrl.mode.stopping == PIVOT_SLIPS:
            if true_anchor is not None:
                wx, wy = body_point(robot.x, robot.y, robot.theta, pp.alpha, side * pp.b)
                moved.append(math.hypot(wx - true_anchor[0], wy - true_anchor[1]))
            true_anchor = None
        if ctrl.parked or ctrl.stop_reason:
            break
        robot.step(F, left, right, h)
    return ctrl, robot, moved


NOISE = {"noise_xy": 0.001, "noise_theta": math.radians(0.3), "frame_rate": 100.0, "seed": 4}


@pytest.mark.parametrize("sensor", [None, NOISE], ids=["exact", "noisy"])
@pytest.mark.parametrize("da,db", [(-0.03, -0.03), (-0.03, 0.03), (0.03, -0.02), (0.02, 0.03)])
@pytest.mark.parametrize("start,target", [((0.0, 0.0, -50.0), (2.0, 1.0, 75.0)),
                                          ((0.0, 1.0, 30.0), (2.0, 0.0, 0.0))], ids=["exp4_75", "exp1"])
def test_a_geometry_error_of_3_cm_never_counts_as_a_slip(start, target, da, db, sensor):
    # before: exp4 with theta_f = 75 deg on a robot with alpha, b 3 cm off stopped 0.31-0.32 m short
    # with "pivot wheel cannot hold" after 9 slips of a wheel that never moved (true geometry: parked
    # at 10.6 s); exp1 with (-3, +3) cm parked after 4 false slips at 17.4 s (true geometry: 10.1 s)
    plant = {"alpha": P.alpha + da, "b": P.b + db}
    ctrl, robot, moved = _closed_loop(start, target, plant, sensor)
    assert ctrl.mode.slips == 0, moved
    assert ctrl.parked, (ctrl.stop_reason, robot.x, robot.y)
    assert math.hypot(robot.x - target[0], robot.y - target[1]) <= 0.02


@pytest.mark.parametrize("geometry", [{}, {"alpha": P.alpha - 0.03, "b": P.b + 0.03}], ids=["true", "off"])
def test_a_real_slip_of_a_low_friction_wheel_is_detected_where_the_wheel_moved(geometry):
    # the Brake 1 wheel on ice: its first pivot slides; the slip is seen after about slip_dist of
    # true wheel motion (1.1-1.2 cm; 9.9 mm with the geometry 3 cm off), never before the wheel moved
    # SLIP_MARGIN slip_dist (what the test guarantees); the other wheel then parks it
    plant = {"mu_k_1": 0.05, "mu_s_1": 0.05, **geometry}
    ctrl, robot, moved = _closed_loop((0.0, 0.0, -50.0), (2.0, 1.0, 0.0), plant)
    assert ctrl.mode.slips >= 1
    assert all(SLIP_MARGIN * P.slip_dist < m <= 1.5 * P.slip_dist for m in moved), moved
    assert ctrl.parked


@pytest.mark.parametrize("geometry", [{}, {"alpha": P.alpha + 0.03, "b": P.b - 0.03}], ids=["true", "off"])
def test_a_pivot_that_cannot_hold_on_either_wheel_stops_with_its_reason(geometry):
    # both wheels on ice: every slip is a wheel that moved, and the controller gives up
    # with stop_reason 2 once both force caps are at F_pivot_min
    plant = {"mu_k": 0.02, "mu_s": 0.02, **geometry}
    ctrl, robot, moved = _closed_loop((0.0, 1.0, 30.0), (2.0, 0.0, 0.0), plant, T=120.0)
    assert ctrl.stop_reason == PIVOT_SLIPS
    assert len(moved) == ctrl.mode.slips > 8
    assert min(moved) > SLIP_MARGIN * P.slip_dist


# ------------------------------------------------------------------ calibrated geometry
ROBOT = {"alpha": P.alpha - 0.03, "b": P.b + 0.03}      # its braked wheels 3 cm from the assumed ones


@pytest.mark.slow
def test_calibrate_fits_alpha_and_b_and_its_file_parks_the_robot_that_stopped_short(tmp_path):
    # the must-show of issue 20: an identify run (1 mm / 0.3 deg pose noise) of a robot with alpha
    # and b 3 cm off; `calibrate --fit alpha,b` recovers them within 3 mm (here within 0.1 mm), and
    # the file it writes sets the controller's geometry as well as the plant's
    from test_calibrate import _synthetic_csv

    from mamr_cosim.cli import main
    from mamr_cosim.envelope import Manoeuvre, parks, simulate
    from mamr_cosim.model.schedule import identify_schedule
    from mamr_cosim.params_file import load_params

    log = _synthetic_csv(tmp_path / "identify.csv", identify_schedule(), ROBOT)
    out = tmp_path / "robot.toml"
    assert main(["calibrate", str(log), "--fit", "alpha,b", "--out", str(out), "--no-figure"]) == 0
    calibrated = load_params(out)
    for name, truth in ROBOT.items():
        assert abs(calibrated["plant"][name] - truth) < 0.003
        assert calibrated["controller"][name] == calibrated["plant"][name]
    # exp4 with theta_f = 75 deg: with the assumed geometry and the slip test without its geometry
    # allowance the robot stopped 0.31 m short with "pivot wheel cannot hold"; with the file's
    # geometry it parks, also with that strict slip test, and sooner than uncalibrated
    strict = {"slip_geometry_tol": 0.0}
    exp4 = {"start": (0.0, 0.0, -50.0), "waypoints": ((2.0, 1.0, 75.0, 0),), "plant": ROBOT}
    before = simulate(Manoeuvre(**exp4, controller=strict))
    assert before["stopped_by"] == "pivot wheel cannot hold" and before["position_error"] > 0.25
    after = simulate(Manoeuvre(**exp4, controller={**strict, **calibrated["controller"]}))
    assert parks(after, pos_tol=0.01), after
    uncalibrated = simulate(Manoeuvre(**exp4))
    assert parks(uncalibrated) and after["time_to_park"] < uncalibrated["time_to_park"]


def _result(fitted, fixed):
    from mamr_cosim.calibration import CalibrationResult, FittedParameter
    values = {**PlantParams().__dict__, **fitted, **fixed}
    params = [FittedParameter(n, v, getattr(PlantParams(), n), 1e-4, 2e-4) for n, v in fitted.items()]
    return CalibrationResult(params, [], [], [], values, fixed, 1, 0.0, "")


@pytest.mark.parametrize("fitted,fixed", [({"alpha": -0.1297, "b": 0.1501}, {}),
                                          ({"I": 0.06}, {"alpha": -0.125, "b": 0.14}),
                                          ({"b": 0.1501}, {})])
def test_the_calibrated_file_sets_the_controllers_geometry_to_the_plants(tmp_path, fitted, fixed):
    from mamr_cosim.calibration import plant_toml
    from mamr_cosim.params_file import load_params
    out = tmp_path / "robot.toml"
    out.write_text(plant_toml(_result(fitted, fixed)))
    params = load_params(out)
    for name in ("alpha", "b"):
        plant_value = params["plant"].get(name, getattr(PlantParams(), name))
        assert params["controller"][name] == plant_value
    assert params["controller"]["b"] == fitted.get("b", fixed.get("b"))


def test_a_fit_without_the_geometry_leaves_the_controller_alone(tmp_path):
    from mamr_cosim.calibration import plant_toml
    assert "[controller]" not in plant_toml(_result({"mu_k": 0.55}, {"m": 4.0}))


def _identify_log(path, truth, body, seed=5, sigma=1e-3, sigma_deg=0.3, h=0.01):
    """An identify run of the robot ``truth`` whose rigid body reports the point ``body``, as a CSV log."""
    import csv
    import random

    from mamr_cosim.calibration import CSV_COLUMNS
    from mamr_cosim.model.schedule import identify_schedule
    schedule = identify_schedule()
    robot, rng = Plant(PlantParams(**truth)), random.Random(seed)
    n = round(schedule.duration / h)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for k in range(n + 1):
            F, b1, b2 = schedule.command_at(k * h)
            x, y = body_point(robot.x, robot.y, robot.theta, *body)
            w.writerow([k * h, F, int(b1), int(b2), x + rng.gauss(0, sigma), y + rng.gauss(0, sigma),
                        robot.theta + rng.gauss(0, math.radians(sigma_deg))])
            if k < n:
                robot.step(F, b1, b2, h)
    return path


@pytest.mark.slow
def test_calibrate_fits_the_rigid_bodys_offset_from_the_centre_of_mass_with_the_geometry(tmp_path):
    # the mocap rigid body's point 2 cm ahead of and 1.5 cm right of the centre of mass, the wheels
    # 3 cm off: alpha, b, body_x, body_y fitted together, each within 3 mm, the offset in [sensor]
    from mamr_cosim import calibration as C
    from mamr_cosim.params_file import load_params
    body = {"body_x": 0.02, "body_y": -0.015}
    log = _identify_log(tmp_path / "identify.csv", ROBOT, tuple(body.values()))
    result = C.calibrate([C.load_csv(log)], ["alpha", "b", "body_x", "body_y"])
    truth = {**ROBOT, **body}
    for p in result.parameters:
        assert abs(p.value - truth[p.name]) < 0.003, p
    assert result.runs[0].rms_position < 1.1 * math.sqrt(2) * 1e-3      # what is left is the noise
    out = tmp_path / "robot.toml"
    out.write_text(C.plant_toml(result))
    written = load_params(out)
    assert set(written["sensor"]) == set(body) and set(written["plant"]) == set(ROBOT)
    assert SensorParams(**written["sensor"]).body_x == result.values["body_x"]
