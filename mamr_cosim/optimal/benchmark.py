"""The time-optimal benchmark of one manoeuvre: lower bound, realised schedule, the SMC.

:func:`optimal_benchmark` is what ``mamr-cosim optimal`` reports (issue 22); :func:`write_outputs`
writes ``optimal.json`` and ``schedule.csv`` into a folder.
"""

import itertools
import json
import math
import time
from dataclasses import asdict, fields
from pathlib import Path

from ..errors import OptimalError
from ..model import PlantParams
from ..model.obstacles import DEFAULT_FOOTPRINT, min_clearance
from .guesses import polyline_guess
from .obstacles import check_fixed, detours, path_clearance
from .problem import poses_rad, require_casadi, solve
from .realise import realise, to_schedule


def _turn_options(start, target, via):
    """Whole-turn offsets per leg to try: 0, and the other way round for a change over 90 deg."""
    poses = poses_rad(start, target, via)
    opts = []
    for a, b in zip(poses, poses[1:], strict=False):
        d = b[2] - a[2]
        opts.append((0, -1 if d > 0 else 1) if abs(d) > math.pi / 2 else (0,))
    return list(itertools.product(*opts))[:4]


def chain(solutions):
    """Solutions of consecutive legs (each from rest to rest) as one multi-leg Solution."""
    from .problem import Solution
    times, states, controls, legs = [0.0], [list(solutions[0].states[0])], [], []
    for sol in solutions:
        t0 = times[-1]
        times += [t0 + t for t in sol.times[1:]]
        states += [list(x) for x in sol.states[1:]]
        controls += [list(u) for u in sol.controls]
        legs.append(sol.T)
    return Solution(times[-1], times, states, controls, solutions[0].variant,
                    sum(s.solver_time for s in solutions), tuple(legs))


def lower_bound(start, target, plant_params, via=(), n_intervals=40, guesses=(), turns=True, obstacles=(),
                footprint=DEFAULT_FOOTPRINT):
    """Best optimum of the relaxed problem over several starts (headings either way, warm starts).

    Parameters
    ----------
    start, target : tuple
        Poses (x, y, deg).
    plant_params : PlantParams
    via : sequence of tuple
    n_intervals : int
        Intervals per leg.
    guesses : sequence of Solution
        Further warm starts (e.g. the realisable optimum, which is feasible for the relaxation).
    turns : bool
        Start from the straight-line guesses too (headings either way round) and, with via
        points, from the legs solved one by one from rest to rest; with obstacles also from
        the detours passing them on either side
        (:func:`~mamr_cosim.optimal.obstacles.detours`).
    obstacles : sequence of Circle or Box, optional
        Fixed obstacles: the footprint keeps out of them at every node (the necessary form,
        docs/optimal.md).
    footprint : Footprint, optional
        The robot's outline.

    Returns
    -------
    tuple
        ``(best Solution, list of T of every converged start, wall time [s])``.

    Raises
    ------
    OptimalError
        When no start converges.
    """
    found, wall, last = [], 0.0, None
    starts = [dict(turns=t) for t in _turn_options(start, target, via)] if turns else []
    if via and turns:
        t0 = time.perf_counter()
        try:        # each leg from rest to rest, in a row: feasible for the via problem
            starts.append(dict(guess=chain([lower_bound(a, b, plant_params, (), n_intervals)[0]
                                            for a, b in zip((start,) + tuple(via), tuple(via) + (target,),
                                                            strict=True)])))
        except OptimalError as exc:
            last = exc
        wall += time.perf_counter() - t0
    if obstacles and turns:
        starts += [dict(guess=polyline_guess(pl, start, target, plant_params, n_intervals))
                   for pl in detours(start, target, obstacles, footprint)]
    starts += [dict(guess=g) for g in guesses]
    extra = dict(obstacles=tuple(obstacles), footprint=footprint) if obstacles else {}
    for kw in starts:
        t0 = time.perf_counter()
        try:
            found.append(solve(start, target, plant_params, via=via, n_intervals=n_intervals, **kw, **extra))
        except OptimalError as exc:
            last = exc
        wall += time.perf_counter() - t0
    if not found:
        raise OptimalError(f"no lower bound: {last}")
    best = min(found, key=lambda s: s.T)
    return best, [s.T for s in found], wall


def _smc_time(start, target, via, plant_params, step, controller, stop_time):
    from ..envelope import EnvelopeCase, simulate

    default = PlantParams()
    plant = {f.name: getattr(plant_params, f.name) for f in fields(PlantParams)
             if getattr(plant_params, f.name) != getattr(default, f.name)}
    waypoints = tuple(tuple(w[:3]) + (int(w[3]) if len(w) > 3 else 0,) for w in tuple(via) + (target,))
    man = EnvelopeCase(start=tuple(start), waypoints=waypoints, plant=plant,
                    controller=dict(controller or {}), step=step, stop_time=stop_time)
    out = simulate(man, record=True)
    return (out["time_to_park"] if out["parked"] else None), [list(q) for q in out["path"]]


#: the result's entries that are rows or paths, not numbers (left out of optimal.json)
PATHS = ("schedule_rows", "lower_path", "schedule_path", "smc_path")


def optimal_benchmark(start, target, via=(), plant_params=None, step=0.01, controller=None,
                      n_intervals=40, smc=True, stop_time=120.0, obstacles=(), clearance=None,
                      footprint=DEFAULT_FOOTPRINT):
    """Lower bound, realised schedule and the SMC's time for one manoeuvre.

    Parameters
    ----------
    start, target : tuple
        Start pose at rest and target pose at rest (x [m], y [m], heading [deg]); a target
        may carry a fourth entry (direction for the SMC, ignored by the optimisation).
    via : sequence of tuple
        Intermediate poses: the optimisation passes through them at any speed, the SMC
        parks at each (its waypoints).
    plant_params : PlantParams, optional
        The run's plant (default: the defaults).
    step : float
        Communication step of the run: the schedule's grid and the SMC's step [s].
    controller : dict, optional
        ControllerParams fields to change for the SMC run.
    n_intervals : int
        Shooting intervals per leg.
    smc : bool
        Also run the SMC (in-process model units, :func:`mamr_cosim.envelope.simulate`).
    stop_time : float
        Simulated-time limit of the SMC run [s].
    obstacles : sequence of Circle or Box, optional
        Fixed obstacles (no via points with them): path constraints of both problems at
        every node, the schedule's re-plans and corrections included; the SMC runs through
        the planner's via points around them (:func:`~mamr_cosim.planning.planner.plan_route`),
        as ``mamr-cosim run --obstacle`` does.
    clearance : float, optional
        Clearance the realisable problem and the planner keep from the obstacles [m]
        (default the planner's 0.05); the lower bound keeps none.
    footprint : Footprint, optional
        The robot's outline.

    Returns
    -------
    dict
        ``T_lower``, ``T_realisable`` (the realisable problem's optimum before rounding),
        ``T_schedule``, ``T_smc`` [s] (None when the SMC does not park), ``ratio_smc``
        (T_smc / T_lower), ``ratio_schedule`` (T_schedule / T_lower),
        ``schedule_final_pose`` (x, y, deg), ``schedule_position_error`` [m],
        ``schedule_heading_error_deg``, ``schedule_parked`` (within 2 cm / 2 deg),
        ``corrections`` (from rest, kept), ``replans`` (on the way, the correction candidates' included),
        ``failed_solves`` (re-plans or
        corrections that did not converge and were skipped), ``lower_starts`` (T of every
        converged start of the relaxation), ``solver_time`` and ``solver_cpu_time``
        (wall time of all solves) [s], ``smc_time`` (wall time of the SMC run) [s],
        ``schedule_rows`` (the rows of schedule.csv) and the paths ``lower_path`` (of the
        lower-bound optimum), ``schedule_path`` (the schedule on the exact plant) and
        ``smc_path`` (the SMC run), each a list of (t, x, y, theta [rad]).  With obstacles also
        ``obstacles`` (their specs), ``clearance`` [m], ``smc_via`` (the planner's via points,
        x, y, deg, direction), and the smallest exact clearance [m] of the footprint along
        ``lower_path`` (its nodes), ``schedule_path`` and ``smc_path``:
        ``lower_min_clearance``, ``schedule_min_clearance``, ``smc_min_clearance``.

    Raises
    ------
    OptimalError
        No solver installed, the problem infeasible or not converged, a moving obstacle,
        via points with obstacles, a start or target whose footprint meets an obstacle.
    PlanningError
        No route for the SMC around the obstacles (a ``ConfigError``, one line).
    """
    require_casadi()
    p = plant_params if plant_params is not None else PlantParams()
    start = tuple(float(v) for v in start[:3])
    tgt = tuple(float(v) for v in target[:3])
    via3 = tuple(tuple(float(v) for v in q[:3]) for q in via)
    obstacles = check_fixed(obstacles)
    if clearance is None:
        from ..planning.planner import DEFAULT_CLEARANCE as clearance
    route, smc_via, smc_target = (), via, target
    if obstacles:
        route, smc_via, smc_target = _route(start, target, via, obstacles, clearance, footprint, controller)
    best, real, rs, starts, solver_time, solver_cpu = _solve(start, tgt, p, via3, step, n_intervals, route,
                                                             obstacles, footprint, clearance)
    t1 = time.perf_counter()
    T_smc, smc_path = (_smc_time(start, smc_target, smc_via, p, step, controller, stop_time) if smc
                       else (None, []))
    smc_time = time.perf_counter() - t1
    sched = to_schedule(rs["commands"], step)
    rows = [[t, part.F_d, int(part.brake_1), int(part.brake_2)]
            for t, part in zip(sched.starts, sched.parts, strict=True)]
    rows.append([sched.duration, 0.0, 1, 1])
    T_lower = best.T
    schedule_path = _replay(sched, start, p, step)
    lower_path = [[t, s[0], s[1], s[2]] for t, s in zip(best.times, best.states, strict=True)]
    extra = _obstacle_record(obstacles, clearance, smc_via, footprint, lower_path, schedule_path,
                             smc_path) if obstacles else {}
    return {
        "T_lower": T_lower, "T_realisable": real.T, "T_schedule": rs["time"], "T_smc": T_smc,
        "ratio_smc": T_smc / T_lower if T_smc is not None else None,
        "ratio_schedule": rs["time"] / T_lower,
        "schedule_final_pose": list(rs["final_pose"]),
        "schedule_position_error": rs["position_error"],
        "schedule_heading_error_deg": rs["heading_error_deg"],
        "schedule_parked": rs["position_error"] <= 0.02 and abs(rs["heading_error_deg"]) <= 2.0,
        "corrections": rs["corrections"], "replans": rs["replans"], "failed_solves": len(rs["failures"]),
        "lower_starts": starts,
        "solver_time": solver_time, "solver_cpu_time": solver_cpu, "smc_time": smc_time,
        "schedule_rows": rows,
        "lower_path": lower_path, "schedule_path": schedule_path, "smc_path": smc_path,
        "plant_params": asdict(p), "step": step, **extra,
    }


def _solve(start, tgt, p, via3, step, n_intervals, route, obstacles, footprint, clearance):
    """Both problems and the realisation: the bound from every start, the realisable optimum,
    its rounded schedule on the exact plant, and the solvers' wall and CPU time.

    Returns
    -------
    tuple
        ``(best, real, realised, starts, solver_time, solver_cpu_time)``: the lowest converged
        relaxation, the realisable optimum, :func:`realise`'s result and the T of every
        converged start of the relaxation.
    """
    cons = dict(obstacles=obstacles, footprint=footprint, clearance=clearance) if obstacles else {}
    geo = dict(obstacles=obstacles, footprint=footprint) if obstacles else {}
    t0, c0 = time.perf_counter(), time.process_time()
    route_guess = (polyline_guess(route, start, tgt, p, n_intervals),) if len(route) > 2 else ()
    relaxed, first_starts, _ = lower_bound(start, tgt, p, via3, n_intervals, guesses=route_guess, **geo)
    polylines = ([route] if len(route) > 2 else []) + detours(start, tgt, obstacles, footprint, clearance)
    tries = [dict(guess=relaxed)] + ([] if obstacles else [{}]) + [
        dict(guess=polyline_guess(pl, start, tgt, p, n_intervals)) for pl in polylines]
    real = _first_solved(start, tgt, p, tries, via=via3, variant="realisable", n_intervals=n_intervals,
                         **cons)
    try:    # the realisable optimum is feasible for the relaxation: a start from it ends no higher
        warm, warm_starts, _ = lower_bound(start, tgt, p, via3, n_intervals, guesses=(real,), turns=False,
                                           **geo)
    except OptimalError:
        warm, warm_starts = relaxed, []
    best = min((warm, relaxed), key=lambda s: s.T)
    starts = first_starts + warm_starts
    rs = realise(real, start, tgt, p, step, via=via3, n_intervals=n_intervals, constraints=cons)
    return best, real, rs, starts, time.perf_counter() - t0, time.process_time() - c0


def _obstacle_record(obstacles, clearance, smc_via, footprint, lower_path, schedule_path, smc_path):
    """The result's obstacle fields: the specs, the clearance, the SMC's via points and the
    smallest exact clearance of the footprint along each of the three paths [m]."""
    from ..model.obstacles import format_obstacle

    return {"obstacles": [format_obstacle(o) for o in obstacles], "clearance": clearance,
            "smc_via": [list(q) for q in smc_via],
            "lower_min_clearance": path_clearance(lower_path, obstacles, footprint),
            "schedule_min_clearance": path_clearance(schedule_path, obstacles, footprint),
            "smc_min_clearance": path_clearance(smc_path, obstacles, footprint)}


def _first_solved(start, target, p, tries, **kw):
    """The first of the warm starts ``tries`` (keywords of :func:`solve`) that solves; else its error."""
    last = None
    for extra in tries:
        try:
            return solve(start, target, p, **extra, **kw)
        except OptimalError as exc:
            last = exc
    raise last


def _route(start, target, via, obstacles, clearance, footprint, controller):
    """The planner's route around the obstacles: (polyline guess, SMC via points, SMC target).

    Raises :class:`OptimalError` for via points or a start / target meeting an obstacle, the
    planner's ``PlanningError`` when it finds no route.
    """
    from ..planning.planner import plan_route
    from ..planning.route import controller_params

    if via:
        raise OptimalError("optimal: with obstacles the planner chooses the via points "
                           "(give the target only)")
    for what, q in (("start", start), ("target", target)):
        if min_clearance((q[0], q[1], math.radians(q[2])), obstacles, footprint) <= 0.0:
            raise OptimalError(f"optimal: the {what} ({q[0]:g}, {q[1]:g}, {q[2]:g} deg) footprint meets "
                               "an obstacle")
    direction = int(target[3]) if len(target) > 3 else 0
    plan = plan_route((start[0], start[1], math.radians(start[2])),
                      (target[0], target[1], math.radians(target[2]), direction), obstacles,
                      clearance=clearance, footprint=footprint, params=controller_params(controller))
    smc_via = tuple((x, y, math.degrees(th), int(d)) for x, y, th, d in plan.via)
    smc_target = tuple(target[:3]) + (int(plan.waypoints[-1][3]),)
    route = [tuple(start[:2])] + [tuple(q[:2]) for q in smc_via] + [tuple(target[:2])]
    return route, smc_via, smc_target


def _replay(schedule, start, p, step):
    """(t, x, y, theta) of a schedule played on the exact plant, at every step."""
    from ..model.plant import Plant
    plant = Plant(p, start[0], start[1], math.radians(start[2]))
    path = [[0.0, plant.x, plant.y, plant.theta]]
    for k in range(int(round(schedule.duration / step))):
        plant.step(*schedule.command_at(k * step), step)
        path.append([(k + 1) * step, plant.x, plant.y, plant.theta])
    return path


def write_outputs(result, out_dir):
    """Write ``optimal.json`` (the result without its rows and path) and ``schedule.csv``.

    Parameters
    ----------
    result : dict
        From :func:`optimal_benchmark`.
    out_dir : str or Path
        Created if missing.

    Returns
    -------
    tuple of Path
        ``(optimal.json, schedule.csv)``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = result["schedule_rows"]
    schedule = to_schedule_rows(rows)
    csv_path = out / "schedule.csv"
    schedule.to_csv(csv_path)
    js = out / "optimal.json"
    js.write_text(json.dumps({k: v for k, v in result.items() if k not in PATHS}, indent=2) + "\n")
    return js, csv_path


def to_schedule_rows(rows, name="optimal"):
    """A :class:`~mamr_cosim.model.schedule.CommandSchedule` from ``schedule_rows``."""
    from ..model.schedule import CommandSchedule, SchedulePart
    return CommandSchedule([SchedulePart(t1 - t0, F, bool(b1), bool(b2))
                            for (t0, F, b1, b2), (t1, *_) in zip(rows, rows[1:], strict=False)], name)
