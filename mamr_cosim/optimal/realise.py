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

import math

from ..errors import OptimalError
from ..model.plant import Plant
from ..model.schedule import CommandSchedule, SchedulePart
from .problem import solve, wrap

#: contact speed below which the optimum holds a wheel at rest [m/s]
V_HOLD = 0.02


def _state_at(sol, t):
    k = min(sol.interval_at(t), len(sol.controls) - 1)
    t0, t1 = sol.times[k], sol.times[k + 1]
    a = min(1.0, max(0.0, (t - t0) / (t1 - t0))) if t1 > t0 else 0.0
    return [(1 - a) * s0 + a * s1 for s0, s1 in zip(sol.states[k], sol.states[k + 1])], sol.controls[k]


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


def realise(sol, start, target, plant_params, step, via=(), n_intervals=40, pos_tol=0.01,
            deg_tol=1.0, max_corrections=4):
    """Binary schedule from a realisable solution, checked and corrected on the exact plant.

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
        Only for the record (the first solution passes through them).
    n_intervals : int
        Intervals of a correction problem.
    pos_tol, deg_tol : float
        Rest error below which no correction is added [m], [deg].
    max_corrections : int
        Most corrections.

    Returns
    -------
    dict
        ``commands`` (per step), ``time`` [s], ``final_pose`` (x, y, deg), ``position_error``
        [m], ``heading_error_deg``, ``corrections``, ``solver_time`` [s] of the corrections.
    """
    plant = Plant(plant_params, start[0], start[1], math.radians(start[2]))
    commands = play(plant, rounded_commands(sol, plant_params, step), step)
    corrections, solver_time = 0, 0.0
    err, derr = pose_error(plant, target)
    while (err > pos_tol or abs(derr) > deg_tol) and corrections < max_corrections:
        here = (plant.x, plant.y, math.degrees(plant.theta))
        try:
            fix = solve(here, target, plant_params, variant="realisable", n_intervals=n_intervals)
        except OptimalError:
            break
        solver_time += fix.solver_time
        corrections += 1
        commands += play(plant, rounded_commands(fix, plant_params, step), step)
        err, derr = pose_error(plant, target)
    return {"commands": commands, "time": len(commands) * step,
            "final_pose": (plant.x, plant.y, math.degrees(plant.theta)),
            "position_error": err, "heading_error_deg": derr, "corrections": corrections,
            "solver_time": solver_time}


def to_schedule(commands, step, name="optimal"):
    """The per-step commands as a :class:`CommandSchedule` (equal neighbours merged)."""
    parts = []
    for c in commands:
        if parts and (parts[-1][1:] == c):
            parts[-1][0] += 1
        else:
            parts.append([1, *c])
    return CommandSchedule([SchedulePart(k * step, F, bool(b1), bool(b2)) for k, F, b1, b2 in parts], name)
