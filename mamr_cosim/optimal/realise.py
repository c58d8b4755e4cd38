"""A realisable schedule from the optimum: sum-up rounding, the exact plant, corrections.

The realisable problem's optimum (kinetic friction bound, motor lag kept) gives per
interval a drive-force command and the friction force each braked wheel should give.  On
the run's communication step h it becomes binary brakes and a force command by sum-up
rounding (SUR): a brake's duty is |f_i| / (mu_k_i N) on a sliding wheel (a braked sliding
wheel gives exactly mu_k N, so the duty's average is the force), 1 on a wheel the optimum
holds at rest (a braked wheel at rest holds any force up to mu_s N); a force below the
dead zone is rounded between 0 and the dead zone.  The rounded commands are played open
loop through the exact plant (:class:`mamr_cosim.model.plant.Plant`), then both brakes
hold until the robot is at rest.  While the rest pose misses the target by more than the
tolerance, a correction is solved by the same optimisation from that rest pose and played
after it.  The schedule is the concatenation; its time ends when the robot is at rest.
"""

import copy
import dataclasses
import math

from ..errors import OptimalError
from ..model.plant import Plant
from ..model.schedule import CommandSchedule, SchedulePart
from .problem import solve, wrap

#: shooting intervals of a correction from rest (a short manoeuvre)
CORRECTION_INTERVALS = 20
#: IPOPT iteration limit of a re-plan or a correction (warm started, they converge in tens)
REPLAN_ITER = 200
#: IPOPT iteration limit of a correction from rest (a cold start)
CORRECTION_ITER = 1000
#: contact speed below which the optimum holds a wheel at rest [m/s]
V_HOLD = 0.02


def _state_at(sol, t):
    k = min(sol.interval_at(t), len(sol.controls) - 1)
    t0, t1 = sol.times[k], sol.times[k + 1]
    a = min(1.0, max(0.0, (t - t0) / (t1 - t0))) if t1 > t0 else 0.0
    state = [(1 - a) * s0 + a * s1 for s0, s1 in zip(sol.states[k], sol.states[k + 1], strict=True)]
    return state, sol.controls[k]


def rounded_commands(sol, plant_params, step):
    """Sum-up rounding of a solution on the step grid: list of ``(F_d, brake_1, brake_2)``.

    Parameters
    ----------
    sol : Solution
        A ``realisable`` solution.
    plant_params : PlantParams
    step : float
        Communication step [s].

    Returns
    -------
    list of tuple
        One command per step, ``ceil(T / step)`` of them.
    """
    p = plant_params
    N = p.normal_load
    caps = [max(p.wheel_friction(w)[0] - p.c_roll, 1e-9) * N for w in (1, 2)]
    n = max(1, math.ceil(sol.T / step - 1e-9))
    acc = [0.0, 0.0, 0.0]        # accumulated duty minus what was rounded on (brake 1, 2, force)
    out = []
    for j in range(n):
        t = min((j + 0.5) * step, sol.T)
        X, (F, f1, f2) = _state_at(sol, t)
        u, om = X[3], X[4]
        brakes = []
        for i, (f, v) in enumerate(((f1, u - p.b * om), (f2, u + p.b * om))):
            force = max(0.0, abs(f) - p.c_roll * N)
            duty = 1.0 if (abs(v) < V_HOLD and force > 0.05 * caps[i]) else min(1.0, force / caps[i])
            acc[i] += duty
            on = acc[i] >= 0.5
            acc[i] -= 1.0 if on else 0.0
            brakes.append(on)
        dz = p.F_deadzone
        if abs(F) >= dz or dz == 0.0:
            cmd = F
        else:
            acc[2] += abs(F) / dz
            on = acc[2] >= 0.5
            acc[2] -= 1.0 if on else 0.0
            cmd = math.copysign(dz, F) if on else 0.0
        out.append((float(cmd), brakes[0], brakes[1]))
    return out


def play(plant, commands, step, settle=3.0):
    """Play commands on a plant, then both brakes until it is at rest.

    Parameters
    ----------
    plant : Plant
        Played from its current state.
    commands : list of tuple
        ``(F_d, brake_1, brake_2)`` per step.
    step : float
        Step [s].
    settle : float
        Longest hold [s].

    Returns
    -------
    list of tuple
        The commands played, the hold steps included.
    """
    played = []
    for c in commands:
        plant.step(c[0], c[1], c[2], step)
        played.append(c)
    for _ in range(int(math.ceil(settle / step))):
        if plant.u == 0.0 and plant.omega == 0.0 and abs(plant.drive_force) < 1e-9:
            break
        plant.step(0.0, True, True, step)
        played.append((0.0, True, True))
    return played


def pose_error(plant, target):
    """(position error [m], heading error [deg]) of a plant from a target (x, y, deg)."""
    return (math.hypot(plant.x - target[0], plant.y - target[1]),
            math.degrees(wrap(plant.theta - math.radians(target[2]))))


def remaining_legs(sol, t, min_rest):
    """(index of the first leg still ahead at ``t``, its rest and the later legs' durations).

    A leg with less than ``min_rest`` seconds left counts as done (its via point passed).
    """
    legs = list(sol.legs) or [sol.T]
    end = 0.0
    for j, d in enumerate(legs):
        end += d
        if end - t >= min_rest or j == len(legs) - 1:
            return j, [max(end - t, 0.0)] + legs[j + 1:]
    return len(legs) - 1, [0.0]


def tail(sol, t, state, legs=()):
    """The part of a solution after time ``t``, beginning at ``state``, as a warm start."""
    k = min(sol.interval_at(t), len(sol.controls) - 1)
    times = [0.0] + [tt - t for tt in sol.times[k + 1:]]
    states = [list(state)] + sol.states[k + 1:]
    controls = sol.controls[k:]
    from .problem import Solution
    return Solution(times[-1], times, states, controls, sol.variant, 0.0, tuple(legs))


def realise(sol, start, target, plant_params, step, via=(), n_intervals=40, pos_tol=0.015,
            deg_tol=1.5, max_corrections=5, replan_every=0.25, replan_until=0.06, max_replans=40,
            constraints=None):
    """Binary schedule from a realisable solution, re-planned and corrected on the exact plant.

    The rounded commands are played on the exact plant for ``replan_every`` seconds (a third
    of the remaining time once that is shorter, at least two steps); from the
    plant's state there (moving) the realisable problem is solved again for the rest,
    warm-started from the rest of the previous optimum (a failed re-plan keeps the previous
    plan), until less than ``replan_until`` s remain; the last plan is played to its end and
    both brakes hold until rest.  While the rest pose misses the target, a correction from it
    is solved and played the same way (with re-plans).

    Parameters
    ----------
    sol : Solution
        ``realisable`` solution from ``start`` to ``target`` (through ``via``).
    start, target : tuple
        Poses (x, y, deg).
    plant_params : PlantParams
    step : float
        Communication step of the run [s].
    via : sequence of tuple
        Via points the first solution passes through; a re-plan passes through those still
        ahead (a via point less than two steps ahead counts as passed).
    n_intervals : int
        Intervals of a re-plan or correction problem.
    pos_tol, deg_tol : float
        Rest error below which no correction is added [m], [deg].
    max_corrections : int
        Most corrections from rest.
    replan_every : float
        Time between re-plans on the way [s].
    replan_until : float
        Remaining time below which no re-plan is made [s].
    max_replans : int
        Most re-plans on the way of each plan (the first and each correction).
    constraints : dict, optional
        Keywords of :func:`~mamr_cosim.optimal.problem.solve` every re-plan and correction
        takes too (``obstacles``, ``footprint``, ``clearance``).

    Returns
    -------
    dict
        ``commands`` (per step), ``time`` [s], ``final_pose`` (x, y, deg), ``position_error``
        [m], ``heading_error_deg``, ``corrections`` (kept), ``replans`` (those of the correction
        candidates not kept included), ``solver_time`` [s] of the re-plans and corrections (all
        candidates), ``failures`` (the messages of solves that failed),
        ``first_rest`` (position error, heading error, time at the first rest).
    """
    p = plant_params
    plant = Plant(p, start[0], start[1], math.radians(start[2]))
    log = {"solver_time": 0.0, "replans": 0, "failures": []}
    opts = dict(replan_every=replan_every, replan_until=replan_until, max_replans=max_replans,
                constraints=dict(constraints or {}))
    commands = _drive(plant, sol, target, tuple(via), p, step, n_intervals, log, **opts)
    corrections = 0
    err, derr = pose_error(plant, target)
    first = (err, derr, len(commands) * step)
    while (err > pos_tol or abs(derr) > deg_tol) and corrections < max_corrections:
        best = _correction(plant, target, p, step, log, opts, pos_tol, deg_tol)
        if best is None or _score(best[2], pos_tol, deg_tol) >= _score((err, derr), pos_tol, deg_tol):
            break
        plant, more, (err, derr) = best
        corrections += 1
        commands += more
    return {"commands": commands, "time": len(commands) * step,
            "final_pose": (plant.x, plant.y, math.degrees(plant.theta)),
            "position_error": err, "heading_error_deg": derr, "corrections": corrections,
            "replans": log["replans"], "solver_time": log["solver_time"], "failures": log["failures"],
            "first_rest": first}


#: drive-force limits of the correction candidates, as fractions of F_max (a slower
#: correction spreads a few millimetres over more steps: less rounding error per step)
CORRECTION_FORCES = (1.0, 0.5, 0.25)


def _score(error, pos_tol, deg_tol):
    """Size of a rest error in tolerances: max(position / pos_tol, |heading| / deg_tol)."""
    return max(error[0] / pos_tol, abs(error[1]) / deg_tol)


def _correction(plant, target, p, step, log, opts, pos_tol, deg_tol):
    """The best correction from the plant's rest pose, tried on copies of the exact plant.

    Candidates: the realisable problem from the rest pose with the drive force limited to
    each fraction of :data:`CORRECTION_FORCES` (at least twice the dead zone), each played on a
    copy of the plant (with re-plans).  The first that parks within the tolerance is taken,
    else the one that ends nearest (in tolerances).

    Returns
    -------
    tuple or None
        ``(plant copy after it, commands, (position error, heading error))``; None when no
        candidate solves.
    """
    here = (plant.x, plant.y, math.degrees(plant.theta))
    best = None
    for frac in CORRECTION_FORCES:
        F = frac * p.F_max
        if frac < 1.0 and F < 2.0 * p.F_deadzone:
            break
        q = p if frac == 1.0 else dataclasses.replace(p, F_max=F)
        fix = None
        for n in (CORRECTION_INTERVALS, 2 * CORRECTION_INTERVALS):
            try:
                fix = solve(here, target, q, variant="realisable", n_intervals=n, max_iter=CORRECTION_ITER,
                            **opts["constraints"])
                break
            except OptimalError as exc:
                log["failures"].append(str(exc))
        if fix is None:
            continue
        log["solver_time"] += fix.solver_time
        trial = copy.deepcopy(plant)
        more = _drive(trial, fix, target, (), q, step, CORRECTION_INTERVALS, log, **opts)
        error = pose_error(trial, target)
        if best is None or _score(error, pos_tol, deg_tol) < _score(best[2], pos_tol, deg_tol):
            best = (trial, more, error)
        if _score(error, pos_tol, deg_tol) <= 1.0:
            break
    return best


def _drive(plant, sol, target, via, p, step, n_intervals, log, replan_every, replan_until, max_replans,
           constraints):
    """Play a plan on the plant with re-plans from its state on the way, then hold until rest.

    Returns the commands played; ``log`` collects the solver time, re-plans and failures.
    """
    commands = []
    lag = p.tau_motor > 0.0
    cmds = rounded_commands(sol, p, step)
    every = max(1, int(round(replan_every / step)))
    played = 0              # commands of the current plan played so far
    replans = 0
    while replans < max_replans and sol.T - played * step > replan_until:
        rest = sol.T - played * step
        k = min(max(2, min(every, int(rest / (3 * step)))), len(cmds) - played)
        for c in cmds[played:played + k]:
            plant.step(c[0], c[1], c[2], step)
        commands += cmds[played:played + k]
        played += k
        if played >= len(cmds):
            break
        vel = (plant.u, plant.omega, plant.drive_force if lag else 0.0)
        state = _unwrapped([plant.x, plant.y, plant.theta, plant.u, plant.omega]
                           + ([vel[2]] if lag else []), sol, played * step)
        here = (state[0], state[1], math.degrees(state[2]))
        rest = sol.T - played * step
        _, legs = remaining_legs(sol, played * step, 2 * step)
        ahead = via[len(via) - (len(legs) - 1):] if len(legs) > 1 else ()
        try:
            nxt = solve(here, target, p, via=ahead, variant="realisable",
                        n_intervals=n_intervals if rest > 1.0 else CORRECTION_INTERVALS,
                        guess=tail(sol, played * step, state, legs), start_velocity=vel,
                        max_iter=REPLAN_ITER, **constraints)
        except OptimalError as exc:
            log["failures"].append(str(exc))
            continue
        log["solver_time"] += nxt.solver_time
        replans += 1
        sol, cmds, played = nxt, rounded_commands(nxt, p, step), 0
    log["replans"] += replans
    return commands + play(plant, cmds[played:], step)


def _unwrapped(state, sol, t):
    """``state`` with its heading on the turn of the solution's heading at ``t``."""
    ref = _state_at(sol, t)[0][2]
    out = list(state)
    out[2] = ref + wrap(out[2] - ref)
    return out


def to_schedule(commands, step, name="optimal"):
    """The per-step commands as a :class:`CommandSchedule` (equal neighbours merged)."""
    parts = []
    for c in commands:
        if parts and tuple(parts[-1][1:]) == tuple(c):
            parts[-1][0] += 1
        else:
            parts.append([1, *c])
    return CommandSchedule([SchedulePart(k * step, F, bool(b1), bool(b2)) for k, F, b1, b2 in parts], name)
