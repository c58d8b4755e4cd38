"""The minimum-time parking benchmark (issue 22): the bound, the schedule, the SMC, the CSV."""

import builtins
import json
import math
import subprocess
import sys

import pytest

from mamr_cosim.errors import ConfigError, OptimalError
from mamr_cosim.model import PlantParams
from mamr_cosim.model.params import ParameterError
from mamr_cosim.model.plant import Plant
from mamr_cosim.model.schedule import CommandSchedule, SchedulePart

EXP1 = ((0.0, 1.0, 30.0), (2.0, 0.0, 0.0))


def test_import_does_not_load_casadi():
    code = ("import sys, mamr_cosim, mamr_cosim.optimal.benchmark, mamr_cosim.optimal.realise; "
            "print('casadi' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_casadi_is_one_line(monkeypatch):
    from mamr_cosim.optimal.benchmark import optimal_benchmark
    real_import = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == "casadi" or name.startswith("casadi."):
            raise ImportError("No module named 'casadi'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "casadi", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_casadi)
    with pytest.raises(OptimalError) as exc:
        optimal_benchmark(*EXP1)
    assert str(exc.value) == "mamr-cosim optimal needs the optional extra: pip install 'mamr-cosim[optimal]'"
    assert isinstance(exc.value, ConfigError)


def test_csv_round_trip(tmp_path):
    sched = CommandSchedule([SchedulePart(0.25, 10.5, False, True), SchedulePart(0.01, -15.0, True, False),
                             SchedulePart(1.0 / 3.0, 0.0, False, False)], "s")
    path = tmp_path / "schedule.csv"
    sched.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "time,F_d,brake_1,brake_2"
    assert len(lines) == 5 and lines[-1].endswith(",0.0,1,1")
    back = CommandSchedule.from_csv(path)
    assert back.name == "schedule.csv"
    assert len(back.parts) == 3
    for a, b in zip(sched.parts, back.parts, strict=True):
        assert b.duration == pytest.approx(a.duration, abs=1e-15)
        assert (b.F_d, b.brake_1, b.brake_2) == (a.F_d, a.brake_1, a.brake_2)
    for t in (0.0, 0.1, 0.25, 0.255, 0.3, 0.59, 0.6, 1.0):
        assert back.command_at(t) == sched.command_at(t)
    assert back.command_at(0.6) == (0.0, True, True)


@pytest.mark.parametrize("text, what", [
    ("time,F_d,brake_1\n0,1,0\n1,0,1\n", "needs the columns"),
    ("time,F_d,brake_1,brake_2\n0,1,0,0\n", "last row"),
    ("time,F_d,brake_1,brake_2\n0,1,0,0\n0.5,1,2,0\n1,0,1,1\n", "brake value"),
    ("time,F_d,brake_1,brake_2\n0,1,0,0\n0.5,1,1,0\n0.5,0,1,1\n", "times must increase"),
])
def test_csv_errors(tmp_path, text, what):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=what):
        CommandSchedule.from_csv(path)


def test_straight_slide_has_the_closed_form_time():
    """Brakes with no friction, no lag, no rolling resistance: bang-bang, T = 2 sqrt(d m / F_max)."""
    pytest.importorskip("casadi")
    from mamr_cosim.optimal.benchmark import lower_bound
    p = PlantParams(mu_k=0.0, mu_s=0.0, c_roll=0.0, tau_motor=0.0, m=3.0, F_max=15.0)
    for d in (0.5, 2.0):
        best, starts, _ = lower_bound((0.0, 0.0, 0.0), (d, 0.0, 0.0), p)
        exact = 2.0 * math.sqrt(d * p.m / p.F_max)
        assert abs(best.T / exact - 1.0) < 0.01
        assert best.T == pytest.approx(exact, rel=1e-6)


def test_infeasible_target_is_one_error_line():
    """With no friction the robot cannot turn: a heading change is infeasible."""
    pytest.importorskip("casadi")
    from mamr_cosim.optimal.problem import solve
    p = PlantParams(mu_k=0.0, mu_s=0.0)
    with pytest.raises(OptimalError) as exc:
        solve((0.0, 0.0, 0.0), (1.0, 0.0, 30.0), p, max_iter=200)
    assert "\n" not in str(exc.value)
    assert str(exc.value).startswith("the relaxed problem did not solve")


def test_sum_up_rounding_keeps_the_average_friction():
    """A sliding wheel asked for 40 % of mu_k N is braked in 40 % of the steps."""
    from mamr_cosim.optimal.problem import Solution
    from mamr_cosim.optimal.realise import rounded_commands
    p = PlantParams()
    cap = p.wheel_friction(1)[0] * p.normal_load
    n = 10
    sol = Solution(1.0, [k / n for k in range(n + 1)], [[0, 0, 0, 1.0, 0.0]] * (n + 1),
                   [[5.0, -0.4 * cap, 0.0]] * n, "realisable", 0.0)
    cmds = rounded_commands(sol, p, 0.01)
    assert len(cmds) == 100
    assert sum(c[1] for c in cmds) == 40
    assert not any(c[2] for c in cmds)
    assert all(c[0] == 5.0 for c in cmds)
    # a force below the dead zone: rounded between 0 and the dead zone with the same average
    sol = Solution(1.0, [0.0, 1.0], [[0, 0, 0, 1.0, 0.0]] * 2, [[0.6, 0.0, 0.0]], "realisable", 0.0)
    forces = [c[0] for c in rounded_commands(sol, p, 0.01)]
    assert sum(forces) == pytest.approx(60.0)
    assert set(forces) == {0.0, p.F_deadzone}


@pytest.fixture(scope="module")
def exp1():
    pytest.importorskip("casadi")
    from mamr_cosim.optimal.benchmark import optimal_benchmark
    return optimal_benchmark(*EXP1)


def test_exp1_bound_schedule_and_smc(exp1):
    r = exp1
    print(f"exp1: T_lower {r['T_lower']:.3f} s, T_schedule {r['T_schedule']:.2f} s, "
          f"T_smc {r['T_smc']:.2f} s, "
          f"T_smc/T_lower {r['ratio_smc']:.2f}, T_schedule/T_lower {r['ratio_schedule']:.2f}, "
          f"solver {r['solver_time']:.1f} s")
    assert 1.30 < r["T_lower"] < 1.40
    assert r["T_lower"] <= r["T_realisable"] <= r["T_schedule"]
    assert r["T_lower"] <= r["T_smc"]
    assert r["T_smc"] == pytest.approx(9.89, abs=0.05)
    assert r["ratio_smc"] == pytest.approx(r["T_smc"] / r["T_lower"])
    assert r["schedule_parked"]
    assert r["schedule_position_error"] <= 0.02
    assert abs(r["schedule_heading_error_deg"]) <= 2.0
    assert r["T_schedule"] < 2.0 * r["T_lower"]


def test_exp1_schedule_file_parks_on_the_exact_plant(exp1, tmp_path):
    from mamr_cosim.optimal.benchmark import write_outputs
    js, csv_path = write_outputs(exp1, tmp_path)
    assert js.name == "optimal.json" and csv_path.name == "schedule.csv"
    sched = CommandSchedule.from_csv(csv_path)
    assert sched.duration == pytest.approx(exp1["T_schedule"], abs=1e-9)
    (x0, y0, d0), (xf, yf, df) = EXP1
    plant = Plant(PlantParams(), x0, y0, math.radians(d0))
    h = exp1["step"]
    for k in range(int(round(sched.duration / h)) + 50):
        plant.step(*sched.command_at(k * h), h)
    assert math.hypot(plant.x - xf, plant.y - yf) <= 0.02
    assert abs(math.degrees(plant.theta) - df) <= 2.0
    final = (plant.x, plant.y, math.degrees(plant.theta))
    assert final == pytest.approx(exp1["schedule_final_pose"], abs=1e-9)


def test_exp1_schedule_parks_through_the_plant_fmu(exp1, fmu_dir):
    from mamr_cosim.optimal.benchmark import to_schedule_rows
    from mamr_cosim.optimal.check import play_schedule
    out = play_schedule(to_schedule_rows(exp1["schedule_rows"]), EXP1[0], fmu_dir=fmu_dir)
    x, y, deg = out["final_pose"]
    assert math.hypot(x - 2.0, y) <= 0.02 and abs(deg) <= 2.0
    assert out["final_pose"] == pytest.approx(tuple(exp1["schedule_final_pose"]), abs=1e-9)


def test_schedule_file_for_the_controller_slot(tmp_path):
    from mamr_cosim.parking.schedule_unit import ScheduleControllerUnit, load_schedule_file
    path = tmp_path / "schedule.csv"
    CommandSchedule([SchedulePart(0.5, 4.0, True, False)]).to_csv(path)
    sched = load_schedule_file(path)
    assert sched.duration == 0.5 and sched.command_at(0.2) == (4.0, True, False)
    assert ScheduleControllerUnit(sched).schedule is sched
    with pytest.raises(ConfigError, match="No such file"):
        load_schedule_file(tmp_path / "missing.csv")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match="needs the columns"):
        load_schedule_file(tmp_path / "bad.csv")


def test_exp1_figure(exp1, tmp_path):
    from mamr_cosim.optimal.plot import plot_optimal
    assert len(exp1["smc_path"]) == pytest.approx(exp1["T_smc"] / exp1["step"], abs=2)
    assert exp1["schedule_path"][-1][1:3] == pytest.approx(exp1["schedule_final_pose"][:2], abs=1e-12)
    out = plot_optimal(exp1, tmp_path / "optimal.png", target=EXP1[1])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_line_writes_a_schedule_that_run_plays_through_the_plant_fmu(tmp_path, capsys, fmu_dir):
    """``mamr-cosim optimal --json --out DIR`` then ``mamr-cosim run --controller
    schedule:DIR/schedule.csv`` on the plant FMU: the same final pose as the optimiser's check,
    within 2 cm / 2 deg of exp1's target."""
    pytest.importorskip("casadi")
    from mamr_cosim.cli import main

    out = tmp_path / "opt"
    assert main(["optimal", "--json", "--out", str(out)]) == 0
    [line] = [x for x in capsys.readouterr().out.splitlines() if x.startswith("{")]
    r = json.loads(line)
    for key in ("T_lower", "T_schedule", "T_smc", "ratio_smc", "ratio_schedule", "schedule_final_pose",
                "schedule_position_error", "schedule_heading_error_deg", "solver_time"):
        assert key in r
    assert "schedule_rows" not in r and "smc_path" not in r
    assert r["T_lower"] <= r["T_schedule"] and r["T_lower"] <= r["T_smc"]
    assert {p.name for p in out.iterdir()} >= {"optimal.json", "schedule.csv", "optimal.png"}
    assert json.loads((out / "optimal.json").read_text())["T_lower"] == r["T_lower"]
    code = main(["run", "--controller", f"schedule:{out / 'schedule.csv'}",
                 "--plant", str(fmu_dir / "MamrPlant.fmu"), "--fmu-dir", str(fmu_dir),
                 "--out", str(tmp_path / "play"), "--json"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 1 and not summary["parked"]           # open loop: it played, it does not claim to park
    assert summary["stopped_by"] == "schedule played"
    assert summary["sim_time"] == pytest.approx(r["T_schedule"], abs=1e-9)
    assert summary["final_pose"] == pytest.approx(r["schedule_final_pose"], abs=1e-6)
    x, y, deg = summary["final_pose"]
    assert math.hypot(x - 2.0, y) <= 0.02 and abs(deg) <= 2.0


def test_the_command_line_without_the_solver_is_one_line(monkeypatch, capsys):
    from mamr_cosim.cli import main
    from mamr_cosim.optimal.problem import MISSING
    real_import = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == "casadi" or name.startswith("casadi."):
            raise ImportError("No module named 'casadi'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "casadi", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_casadi)
    assert main(["optimal"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"mamr-cosim: error: {MISSING}"


# ------------------------------------------------------------------ fixed obstacles (issue 22, item 1)
ISSUE21 = ((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), "circle:1.5,0,0.3")


def test_outline_points_cover_the_footprint_edges():
    from mamr_cosim.model.obstacles import DEFAULT_FOOTPRINT as fp
    from mamr_cosim.optimal.obstacles import SPACING, outline_points
    pts = outline_points(fp)
    assert set(fp.corners) <= set(pts)
    ring = pts + pts[:1]
    gaps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(ring, ring[1:], strict=False)]
    assert max(gaps) <= SPACING + 1e-12
    assert sum(gaps) == pytest.approx(2 * (fp.x_max - fp.x_min + fp.y_max - fp.y_min))


@pytest.mark.parametrize("spec", ["circle:0,0,0.3", "circle:0,0,0.05", "box:0,0,0.6,0.2,30",
                                  "box:0.1,0,0.1,0.1,0"])
def test_obstacle_constraints_are_necessary_relaxed_and_sufficient_realisable(spec):
    """Over 3000 random poses about the obstacle: every pose whose footprint clears it satisfies the
    relaxed constraints (so the lower bound contains every collision-free motion), and every pose
    that satisfies the realisable ones clears it by the clearance (exact signed distance)."""
    cs = pytest.importorskip("casadi")
    import random

    from mamr_cosim.model.obstacles import DEFAULT_FOOTPRINT, min_clearance, parse_obstacle
    from mamr_cosim.optimal.obstacles import margins
    o = parse_obstacle(spec)
    rng = random.Random(3)
    poses = [(rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), rng.uniform(-math.pi, math.pi))
             for _ in range(3000)]
    rows = [cs.DM([[q[k] for q in poses]]) for k in range(3)]
    exact = [min_clearance(q, [o]) for q in poses]

    def feasible(variant):
        g = margins(*rows, [o], DEFAULT_FOOTPRINT, variant, 0.05)
        worst = [min(float(e[0, k]) for e in g) for k in range(len(poses))]
        return [w >= 0.0 for w in worst]

    relaxed, real = feasible("relaxed"), feasible("realisable")
    clear = [e >= 0.0 for e in exact]
    assert 300 < sum(clear) < 2900                      # the sample straddles the obstacle
    assert all(r for r, c in zip(relaxed, clear, strict=True) if c)
    assert sum(real) > 100
    assert all(e >= 0.05 - 1e-9 for e, r in zip(exact, real, strict=True) if r)


def test_detours_pass_an_obstacle_on_either_side():
    from mamr_cosim.model.obstacles import parse_obstacle
    from mamr_cosim.optimal.obstacles import detours
    start, target, spec = ISSUE21
    left, right = detours(start, target, [parse_obstacle(spec)], clearance=0.05)
    assert left[0] == (0.0, 0.0) and left[-1] == (3.0, 0.0) and right[-1] == (3.0, 0.0)
    assert left[1][0] == pytest.approx(1.5) and left[1][1] > 0.3 + 0.2 and right[1][1] < -0.5
    assert detours(start, target, [parse_obstacle("circle:1.5,2,0.3")]) == []


@pytest.fixture(scope="module")
def issue21():
    pytest.importorskip("casadi")
    from mamr_cosim.model.obstacles import parse_obstacle
    from mamr_cosim.optimal.benchmark import optimal_benchmark
    start, target, spec = ISSUE21
    return optimal_benchmark(start, target, obstacles=(parse_obstacle(spec, "o1"),))


@pytest.mark.slow
def test_issue21_obstacle_bound_schedule_and_smc(issue21):
    """--start 0,0,0 --target 3,0,0 --obstacle circle:1.5,0,0.3: the bound holds against the
    schedule and the SMC (through the planner's via point), the schedule clears the obstacle on
    the exact plant and parks within 2 cm / 2 deg."""
    r = issue21
    print(f"issue21: T_lower {r['T_lower']:.3f} s, T_schedule {r['T_schedule']:.2f} s, "
          f"T_smc {r['T_smc']:.2f} s, "
          f"clearance schedule {r['schedule_min_clearance']:.3f} m, SMC {r['smc_min_clearance']:.3f} m")
    assert r["T_lower"] <= r["T_realisable"] <= r["T_schedule"]
    assert r["T_lower"] <= r["T_smc"]
    assert 1.6 < r["T_lower"] < 2.0          # the free straight slide takes 1.32 s: the detour costs
    assert r["schedule_min_clearance"] >= 0.0
    assert r["smc_min_clearance"] >= 0.0 and len(r["smc_via"]) >= 1
    assert r["schedule_parked"]
    assert r["schedule_position_error"] <= 0.02 and abs(r["schedule_heading_error_deg"]) <= 2.0
    assert r["lower_min_clearance"] > -0.005     # nodes: only between outline samples
    assert r["obstacles"] == ["circle:1.5,0,0.29999999999999999"] and r["clearance"] == 0.05


@pytest.mark.slow
def test_issue21_schedule_file_clears_the_obstacle_on_the_exact_plant(issue21, tmp_path):
    from mamr_cosim.model.obstacles import min_clearance, parse_obstacle
    from mamr_cosim.optimal.benchmark import write_outputs
    from mamr_cosim.optimal.plot import plot_optimal
    _, csv_path = write_outputs(issue21, tmp_path)
    sched = CommandSchedule.from_csv(csv_path)
    o = parse_obstacle(ISSUE21[2])
    plant = Plant(PlantParams(), 0.0, 0.0, 0.0)
    worst = math.inf
    for k in range(int(round(sched.duration / 0.01))):
        plant.step(*sched.command_at(k * 0.01), 0.01)
        worst = min(worst, min_clearance((plant.x, plant.y, plant.theta), [o]))
    assert worst == pytest.approx(issue21["schedule_min_clearance"], abs=1e-9) and worst >= 0.0
    assert math.hypot(plant.x - 3.0, plant.y) <= 0.02
    assert plot_optimal(issue21, tmp_path / "o.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("extra, what", [
    (["--obstacle", "circle:1.5,0,0.3@0.1,0"], "moves"),
    (["--obstacle", "circle:0,0,0.3"], "the start (0, 0, 0 deg) footprint meets an obstacle"),
    (["--obstacle", "circle:1.5,0,0.3", "--via", "1,1,0"], "give the target only"),
    (["--obstacle", "circle:1.5,0"], "must be circle:X,Y,R"),
    (["--obstacle", "circle:1.5,0,0.3", "--clearance", "-1"], "--clearance must be zero or positive"),
])
def test_the_command_line_refuses_a_bad_obstacle_in_one_line(capsys, extra, what):
    pytest.importorskip("casadi")
    from mamr_cosim.cli import main
    assert main(["optimal", "--start", "0,0,0", "--target", "3,0,0", *extra]) == 2
    *progress, err = capsys.readouterr().err.strip().splitlines()
    assert err.startswith("mamr-cosim: error: ") and what in err
    assert all(line.endswith(": solving ...") for line in progress)


@pytest.mark.slow
def test_a_box_across_the_straight_path_bounds_and_is_cleared():
    """A box (0.4 x 0.5 m, 20 deg) across the issue-21 line: the same bound properties."""
    pytest.importorskip("casadi")
    from mamr_cosim.model.obstacles import parse_obstacle
    from mamr_cosim.optimal.benchmark import optimal_benchmark
    r = optimal_benchmark((0.0, 0.0, 0.0), (3.0, 0.0, 0.0),
                          obstacles=(parse_obstacle("box:1.5,0.1,0.4,0.5,20", "b1"),))
    assert r["T_lower"] <= r["T_realisable"] <= r["T_schedule"] <= r["T_smc"]
    assert 1.5 < r["T_lower"] < 2.0
    assert r["schedule_min_clearance"] >= 0.0 and r["smc_min_clearance"] >= 0.0
    assert r["schedule_parked"]
