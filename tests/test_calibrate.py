"""Calibration from logged runs (issue 13): schedule, loaders, the fit, the CLI, HIL end to end."""

import csv
import json
import math
import random
import select
import subprocess
import sys
import time
from contextlib import contextmanager

import pytest
from scipy.stats import t as student_t

from mamr_cosim import calibration as C
from mamr_cosim.calibration.intervals import t_quantile
from mamr_cosim.calibration.problem import Problem
from mamr_cosim.cosim.manipulators import StopWhen
from mamr_cosim.errors import ConfigError
from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.model.params import ParameterError
from mamr_cosim.model.schedule import CommandSchedule, identify_schedule
from mamr_cosim.params_file import load_params
from mamr_cosim.parking.schedule_unit import SCHEDULE_DONE, ScheduleControllerUnit
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS, ScenarioRun
from mamr_cosim.system import SystemDescription

CLI = [sys.executable, "-m", "mamr_cosim.cli"]
TRUTH = {"mu_k": 0.55, "mu_s": 0.74, "I": 0.065}
# a loaded 2-core machine: the watchdog, link timeout and resend rate of the HIL runs are generous
TOLERANT = ["--set", "plant.watchdog=1.0", "--set", "plant.link_timeout=2",
            "--set", "plant.resend_interval=0.01"]


def _synthetic_csv(path, schedule, truth, seed=2, sigma=1e-3, sigma_deg=0.3, h=0.01):
    """Poses of the model with ``truth`` under ``schedule`` plus Gaussian noise, as a plain CSV log."""
    p = Plant(PlantParams(**truth))
    rng = random.Random(seed)
    n = round(schedule.duration / h)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(C.CSV_COLUMNS)
        for k in range(n + 1):
            t = k * h
            F, b1, b2 = schedule.command_at(t)
            w.writerow([t, F, int(b1), int(b2), p.x + rng.gauss(0, sigma), p.y + rng.gauss(0, sigma),
                        p.theta + rng.gauss(0, math.radians(sigma_deg))])
            if k < n:
                p.step(F, b1, b2, h)
    return path


# ------------------------------------------------------------------------------ the schedule
def test_schedule_holds_each_part_and_is_safe_outside():
    s = CommandSchedule([(0.5, 3.0, False, True, "a"), (0.25, -2.0, True, False, "b")])
    assert s.duration == pytest.approx(0.75)
    assert s.command_at(-0.01) == (0.0, True, True)
    assert s.command_at(0.0) == (3.0, False, True)
    assert s.command_at(0.49) == (3.0, False, True)
    assert s.command_at(0.5) == (-2.0, True, False)        # a part starts at its start time
    assert s.command_at(0.74) == (-2.0, True, False)
    assert s.command_at(0.75) == (0.0, True, True)
    assert [s.index_at(t) for t in (-1, 0, 0.6, 0.75)] == [-1, 0, 1, 2]
    with pytest.raises(ParameterError):
        CommandSchedule([(0.0, 1.0, True, True)])
    with pytest.raises(ParameterError):
        CommandSchedule([])


def test_identify_schedule_has_every_part_the_docs_name():
    s = identify_schedule()
    labels = {p.label.split(" ")[0] + " " + p.label.split(" ")[1] if " " in p.label else p.label
              for p in s.parts}
    for want in ("pivot brake", "straight +3", "straight -8", "hard stop", "coast", "break-away brake",
                 "creep ramp"):
        assert any(lab.startswith(want) for lab in labels), want
    # pivots on each brake, both ways
    for b1, b2 in ((True, False), (False, True)):
        forces = {p.F_d for p in s.parts
                  if (p.brake_1, p.brake_2) == (b1, b2) and p.label.startswith("pivot")}
        assert forces == {4.0, -4.0, 7.0, -7.0}
    assert max(abs(p.F_d) for p in s.parts) == 15.0
    assert 25.0 < s.duration < 35.0


def test_schedule_unit_runs_through_the_master_and_stops_at_the_end(tmp_path):
    s = CommandSchedule([(0.3, 5.0, False, False), (0.2, 0.0, True, True)], "short")
    system = SystemDescription(plant="model", controller=ScheduleControllerUnit(s), step=0.01, stop_time=5.0,
                               stop_when=None)
    stop = [StopWhen(SCHEDULE_DONE, "schedule played")]
    summary, result = run_scenario(ScenarioRun("short", (0, 0, 0), ((0, 0, 0, 0),)), system, tmp_path,
                                   manipulators=stop)
    # the schedule ends its run by a stop condition on its own output; it does not claim to park
    assert summary["stopped_by"] == "schedule played" and not summary["parked"]
    assert summary["sim_time"] == pytest.approx(0.5) and "controller.parked" not in result.columns
    data = result.as_arrays()
    # row k+1 holds the command of [t_k, t_k+1) (Gauss-Seidel, controller first)
    assert list(data["controller.F_d"][1:31]) == [5.0] * 30
    assert list(data["controller.brake_1"][31:]) == [1] * 20
    # the robot accelerated at F / m for 0.3 s (5 N is above the dead zone); the time stepping
    # moves with the velocity at the end of each 1 ms substep: x = a h^2 n (n + 1) / 2, n = 300
    a, h, n = 5.0 / 3.0, 1e-3, 300
    assert data["plant.x"][30] == pytest.approx(0.5 * a * h * h * n * (n + 1), rel=1e-9)


# ------------------------------------------------------------------------------ loaders
def test_run_folder_replays_exactly_through_the_model(tmp_path):
    """A model run folder, read back with its command shift, replays to rounding."""
    s = identify_schedule()
    system = SystemDescription(plant="model", controller=ScheduleControllerUnit(s), plant_parameters=TRUTH,
                               step=0.01, stop_time=60.0, stop_when=SCHEDULE_DONE)
    run_scenario(ScenarioRun("identify", (0.5, -0.2, 10.0), ((0, 0, 0, 0),)), system, tmp_path)
    run = C.load_run(tmp_path)
    assert run.timing == "grid" and run.lead == 0.0 and run.params == TRUTH
    pos, head = C.pose_rms(run, C.simulate_free(run, PlantParams(**TRUTH)))
    assert pos < 1e-12 and head < 1e-12
    wrong, _ = C.pose_rms(run, C.simulate_free(run, PlantParams()))
    assert wrong > 5e-3


def test_csv_log_layout(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("time,F_d,brake_1,brake_2,x,y,theta,extra\n0,5,0,0,0,0,0,9\n0.1,0,1,1,0.1,0,0,9\n"
                    "0.3,0,1,1,0.2,0,0,9\n")
    run = C.load_csv(path)
    assert run.t == [0.0, 0.1, 0.3]
    assert run.F_d == [5.0, 0.0] and run.brake_1 == [False, True]
    assert run.sample_at == [0, 1, 2] and run.pose[2] == (0.2, 0.0, 0.0)
    lead = C.load_csv(path, lead=0.02)
    assert lead.t == pytest.approx([0.0, 0.08, 0.1, 0.28, 0.3]) and lead.sample_at == [0, 1, 3]


@pytest.mark.parametrize("text, message", [
    ("time,F_d,brake_1,x,y,theta\n0,0,1,0,0,0\n", "lacks the column brake_2"),
    ("time,F_d,brake_1,brake_2,x,y,theta\n0,0,1,1,0,0,0\n0,0,1,1,0,0,0\n0.1,0,1,1,0,0,0\n",
     "time does not increase"),
    ("time,F_d,brake_1,brake_2,x,y,theta\n0,a,1,1,0,0,0\n", "not a number"),
])
def test_bad_csv_logs(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        C.load_csv(path)


# ------------------------------------------------------------------------------ the fit
@pytest.mark.slow
def test_fit_recovers_the_parameters_within_their_intervals(tmp_path):
    """Synthetic identify run, 1 mm and 0.3 deg pose noise: within 5 %, the 95 % intervals cover the truth."""
    path = _synthetic_csv(tmp_path / "identify.csv", identify_schedule(), TRUTH)
    result = C.calibrate([C.load_csv(path)], ["mu_k", "mu_s", "I"])
    for p in result.parameters:
        truth = TRUTH[p.name]
        assert abs(p.value - truth) < 0.05 * truth, p
        assert abs(p.value - truth) <= p.half_width, p
        assert p.half_width < 0.02 * truth        # and the intervals say something
        assert p.initial == PlantParams().__getattribute__(p.name)
    run = result.runs[0]
    assert run.rms_position == pytest.approx(math.sqrt(2) * 1e-3, rel=0.1)     # what is left is the noise
    assert math.degrees(run.rms_heading) == pytest.approx(0.3, rel=0.1)
    assert run.free_rms_position < 0.25 * run.free_rms_position_before
    assert result.values["m"] == 3.0 and result.values["mu_k"] == result.parameters[0].value
    # the [plant] section reads back through the parameter-file loader, values exact
    out = tmp_path / "fit.toml"
    out.write_text(C.plant_toml(result, [str(path)]))
    assert load_params(out)["plant"] == {p.name: p.value for p in result.parameters}


@pytest.mark.slow
def test_a_start_on_the_mu_s_equals_mu_k_edge_still_finds_the_robot(tmp_path):
    """Started at mu_s = mu_k, the fit must not stop at the edge of the valid plants.

    Below mu_k a static coefficient is no plant at all; before the projection onto
    mu_s >= mu_k the residuals were a constant wall there and the trust region stopped on
    the edge (mu_k = mu_s = 0.6998, I = 0.0569 from this start), reporting it as converged.
    """
    path = _synthetic_csv(tmp_path / "identify.csv", identify_schedule(), TRUTH)
    start = {"mu_k": 0.7, "mu_s": 0.7, "I": 0.05}
    result = C.calibrate([C.load_csv(path)], ["mu_k", "mu_s", "I"], params=start)
    for p in result.parameters:
        assert abs(p.value - TRUTH[p.name]) <= p.half_width, p
    # the refit's variables: mu_s as its excess over mu_k, bounded at 0 (z0: mu_s - mu_k over the scale)
    prob = Problem([C.load_csv(path)], ["mu_k", "mu_s"], {**result.values}, C.SEGMENT, excess=True)
    assert prob.bounds()[0][1] == 0.0
    assert prob.z0()[1] * prob.scale[1] == pytest.approx(result.values["mu_s"] - result.values["mu_k"])
    values = prob.values([0.6 / prob.scale[0], 0.1 / prob.scale[1]])
    assert (values["mu_k"], values["mu_s"]) == (0.6, pytest.approx(0.7))
    # and a negative excess (the bound's finite differences step there) is raised to mu_k
    values = prob.values([0.6 / prob.scale[0], -0.1 / prob.scale[1]])
    assert (values["mu_k"], values["mu_s"]) == (0.6, 0.6)
    assert prob.residuals(prob.z0())[0] != 1e6
    # the fit's own variables: mu_s itself, raised to mu_k where the optimiser moves it below
    plain = Problem([C.load_csv(path)], ["mu_k", "mu_s"], {**result.values}, C.SEGMENT)
    zp = [0.6 / plain.scale[0], 0.5 / plain.scale[1]]
    values = plain.values(zp)
    assert (values["mu_k"], values["mu_s"]) == (0.6, 0.6)
    assert plain.shortfalls(plain.raw_values(zp)) == [pytest.approx(0.1)]   # what calibrate() refits on


@pytest.mark.slow
def test_a_robot_whose_static_friction_equals_its_kinetic_one_is_calibrated(tmp_path):
    """mu_s = mu_k is a valid robot: the fit finds it, mu_s within its interval.

    The optimiser ends below mu_k, where the projection makes the cost flat in mu_s; before the
    refit with mu_s as its excess over mu_k the calibration stopped there with "the runs do not
    determine mu_s" (also a real-time identify run in CI, whose noise put the fit there).
    """
    truth = {"mu_k": 0.55, "mu_s": 0.55, "I": 0.065}
    path = _synthetic_csv(tmp_path / "identify.csv", identify_schedule(), truth)
    result = C.calibrate([C.load_csv(path)], ["mu_k", "mu_s", "I"])
    got = {p.name: p for p in result.parameters}
    for name in ("mu_k", "I"):
        assert abs(got[name].value - truth[name]) < 0.01 * truth[name], got[name]
        assert abs(got[name].value - truth[name]) <= got[name].half_width, got[name]
    assert got["mu_s"].value >= got["mu_k"].value
    assert abs(got["mu_s"].value - truth["mu_s"]) <= got["mu_s"].half_width


@pytest.mark.slow
def test_the_realistic_plant_parameters_are_fittable_by_name(tmp_path):
    """params/rig.toml as the truth: per-wheel friction, motor lag and rolling resistance by name."""
    rig = load_params("params/rig.toml")["plant"]
    path = _synthetic_csv(tmp_path / "rig.csv", identify_schedule(), rig, sigma=2e-4, sigma_deg=0.1)
    fit = ["mu_k_1", "mu_k_2", "tau_motor", "c_roll"]
    start = {**rig, "mu_k_1": 0.6, "mu_k_2": 0.6, "tau_motor": 0.02, "c_roll": 0.03}
    result = C.calibrate([C.load_csv(path)], fit, start)
    for p in result.parameters:
        assert p.initial == start[p.name]
        assert abs(p.value - rig[p.name]) < 0.05 * rig[p.name], p
        assert abs(p.value - rig[p.name]) <= p.half_width, p


def test_parameters_the_runs_cannot_tell_apart_are_warned_about(tmp_path):
    """Friction enters only as mu_k N = mu_k m g / 3: mu_k and g cannot be told apart."""
    s = CommandSchedule([(0.5, 0.0, True, True), (0.6, 6.0, False, False), (0.8, 0.0, True, True),
                         (0.6, -6.0, False, False), (0.8, 0.0, True, True)])
    path = _synthetic_csv(tmp_path / "one_force.csv", s, {"mu_k": 0.6}, sigma_deg=0.05)
    result = C.calibrate([C.load_csv(path)], ["mu_k", "g"])
    assert abs(result.correlation[0][1]) > 0.95
    assert any("mu_k and g" in w for w in result.warnings)
    assert all(not math.isfinite(p.half_width) for p in result.parameters)       # no interval to give
    assert result.to_json()["parameters"][0]["ci95"] is None
    # their product is what the hard stops measure: 0.6 * 9.81
    mu, g = (p.value for p in result.parameters)
    assert mu * g == pytest.approx(0.6 * 9.81, rel=0.01)


def test_the_t_quantile_of_a_95_percent_interval():
    """Student's t at 0.975 (tables): 12.706 for 1 degree of freedom, 3.182 for 3, 1.960 for many."""
    assert t_quantile(1) == pytest.approx(12.7062047, rel=1e-7)
    assert t_quantile(3) == pytest.approx(3.1824463, rel=1e-7)
    assert t_quantile(30) == pytest.approx(2.0422725, rel=1e-7)
    assert t_quantile(10**7) == pytest.approx(1.9599640, rel=1e-6)


def test_interval_half_width_is_the_t_quantile_times_the_standard_deviation(tmp_path):
    """A 95 % interval's half width is t(0.975, dof) standard deviations, dof = residuals - variables.

    Three residuals per pose, less the fitted parameters and the five states of each segment.
    """
    s = CommandSchedule([(0.4, 6.0, False, False), (0.4, 0.0, True, True), (0.4, -6.0, False, False),
                         (0.4, 0.0, True, True)])
    path = _synthetic_csv(tmp_path / "s.csv", s, {"mu_k": 0.6})
    result = C.calibrate([C.load_csv(path)], ["mu_k", "m"])
    run = result.runs[0]
    assert (run.samples, run.segments) == (161, 2)
    assert result.dof == 3 * 161 - 2 - 5 * 2
    q = student_t.ppf(0.975, result.dof)
    assert q == pytest.approx(1.96501, abs=1e-5)
    for p in result.parameters:
        assert 0.0 < p.std < 0.01 * p.value, p
        assert p.half_width == pytest.approx(q * p.std, rel=1e-12), p
        assert result.to_json()["parameters"][result.parameters.index(p)]["ci95"] == pytest.approx(
            [p.value - q * p.std, p.value + q * p.std], rel=1e-12)


def test_fit_errors(tmp_path):
    path = _synthetic_csv(tmp_path / "s.csv", CommandSchedule([(0.4, 6.0, False, False),
                                                               (0.4, 0.0, True, True)]), {})
    run = C.load_csv(path)
    with pytest.raises(ConfigError, match="not a plant parameter"):
        C.calibrate([run], ["mu_q"])
    with pytest.raises(ConfigError, match="twice"):
        C.calibrate([run], ["m", "m"])
    with pytest.raises(ConfigError, match="do not determine F_max"):
        C.calibrate([run], ["F_max"])            # never saturates: no effect at all
    with pytest.raises(ConfigError, match="did not converge"):
        C.calibrate([run], ["m", "mu_k"], max_nfev=1)


# ------------------------------------------------------------------------------ command line
def _cli(*args, cwd=None):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "trajectory.csv").write_text("time,plant.x,plant.y,plant.theta\n0,0,0,0\n0.01,0,0,0\n")
    good = _synthetic_csv(tmp_path / "good.csv", CommandSchedule([(0.4, 6.0, False, False),
                                                                  (0.4, 0.0, True, True)]), {})
    out = tmp_path / "out" / "fit.toml"
    cases = [
        ([str(folder), "--fit", "mu_k"], "lacks the columns controller.F_d, controller.brake_1"),
        ([str(good), "--fit", "mu_kk"], "'mu_kk' is not a plant parameter"),
        ([str(good), "--fit", "m,mu_k", "--max-evals", "1"], "did not converge"),
        ([str(tmp_path / "nowhere"), "--fit", "m"], "neither a run folder nor a CSV file"),
    ]
    for args, message in cases:
        r = _cli("calibrate", *args, "--out", str(out), "--quiet")
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], r.stderr
        assert r.stdout == ""
        assert not out.parent.exists()
        assert not (folder / "calibration.png").exists() and not (tmp_path / "calibration.png").exists()


# ------------------------------------------------------------------------------ HIL end to end
@contextmanager
def virtual_robot(*args):
    proc = subprocess.Popen([*CLI, "virtual-robot", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        assert ready, "virtual-robot printed no port path"
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def _hil_run(port, out, *args):
    """One run over the port; a run the loaded machine broke (link lost) is tried again, four times at most.

    On a machine shared with other jobs the adapter's 0.1 s write timeout can expire when the
    host process is not scheduled for that long (pyserial checks the clock after the write).
    """
    for _ in range(5):
        r = _cli("run", *args, "--plant", port, "--out", str(out), "--json", *TOLERANT)
        if r.returncode == 0:
            return json.loads(r.stdout.splitlines()[-1])
        assert "plant link" in r.stderr or "serial port" in r.stderr, r.stderr
        time.sleep(2.0)                 # let a burst of load pass
    raise AssertionError(f"HIL run failed five times: {r.stderr}")


@pytest.mark.slow
def test_virtual_robot_identify_calibrate_then_exp1(tmp_path):
    """The Must-show: calibrate a virtual robot from its identify run, then predict its exp1."""
    from mamr_cosim.cosim.fmi import FmuUnit
    from mamr_cosim.fmu.build import ensure_fmus

    sets = [a for k, v in TRUTH.items() for a in ("--set", f"{k}={v}")]
    with virtual_robot(*sets, "--pose-noise", "0.001", "--heading-noise", "0.3", "--seed", "3") as port:
        summary = _hil_run(port, tmp_path / "identify", "identify")
        assert summary["stopped_by"] == "schedule played"      # the schedule played to its end
        run_dir = tmp_path / "identify" / "identify"
        out = tmp_path / "robot.toml"
        r = _cli("calibrate", str(run_dir), "--fit", "mu_k,mu_s,I", "--out", str(out), "--json")
        assert r.returncode == 0, r.stderr
        report = json.loads(r.stdout)
        for p in report["parameters"]:
            truth = TRUTH[p["name"]]
            assert abs(p["value"] - truth) < 0.05 * truth, p
            # each 95 % interval covers the truth in 95 % of runs, so all three together in only
            # about 86 %; a real-time run is not repeatable, so this test allows 1.7 half widths
            # (99.9 %) and benchmarks/calibrate_coverage.py measures the coverage over many seeds
            lo, hi = p["ci95"]
            assert abs(p["value"] - truth) <= 1.7 * (hi - lo) / 2, p
        assert (tmp_path / "robot.png").stat().st_size > 10_000      # the figure, next to --out
        fitted = load_params(out)["plant"]
        assert set(fitted) == set(TRUTH)
        # a second run on the same robot, closed loop
        _hil_run(port, tmp_path / "exp1", "exp1", "--controller", "model")
    exp1 = C.load_run(tmp_path / "exp1" / "exp1")
    assert exp1.timing == "device"
    fmu = ensure_fmus()["MamrPlant"]
    calibrated = C.pose_rms(exp1, C.replay(exp1, FmuUnit(fmu, "plant"), fitted))[0]
    default = C.pose_rms(exp1, C.replay(exp1, FmuUnit(fmu, "plant")))[0]
    assert calibrated < default / 3, (calibrated, default)


def test_scenarios_unchanged():
    assert "identify" not in SCENARIOS          # verify and sweeps see only the paper's runs


def test_fit_progress_reports_cost_and_parameters_every_batch_of_seconds():
    import io

    import numpy as np

    from mamr_cosim.calibration.progress import FitProgress

    class Problem:                  # residuals z - 1 on two scaled parameters
        P = 2
        fit = ("mu_k", "I")

        def residuals(self, z):
            return np.asarray(z, dtype=float) - 1.0

        def values(self, zp):
            return {"mu_k": 0.5 * zp[0], "I": 0.1 * zp[1], "fault": "none"}     # every plant parameter

    now = [0.0]
    out = io.StringIO()
    progress = FitProgress(out, every=2.0, clock=lambda: now[0])
    fun = progress.residuals(Problem(), "pass 1")
    points = ((0.5, [3.0, 1.0]), (1.5, [2.0, 1.0]), (2.0, [5.0, 5.0]), (3.0, [1.0, 1.0]), (4.5, [1.0, 2.0]))
    for t, z in points:
        now[0] = t
        assert list(fun(np.array(z))) == [z[0] - 1.0, z[1] - 1.0]
    assert progress.evaluations == 5
    assert out.getvalue().splitlines() == [
        "calibrate: pass 1, 3 evaluations, cost 0.5: mu_k=1, I=0.1",      # at 2 s: best so far z = (2, 1)
        "calibrate: pass 1, 5 evaluations, cost 0: mu_k=0.5, I=0.1",      # at 4.5 s: best z = (1, 1)
    ]
