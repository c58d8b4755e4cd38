"""The minimum-time parking problem of the plant model as a CasADi/IPOPT NLP.

Direct multiple shooting with free final time: per leg (start -> via points -> target)
``n_intervals`` intervals of equal length T_leg / n, piecewise-constant controls (drive
force F and the friction forces f_1, f_2 of the braked wheels along x_r), RK4 inside each
interval.  The state is the plant's (x, y, theta, u, omega) and, when the realisable
problem keeps the motor lag, the drive force itself.

Two variants share the code (docs/optimal.md):

- ``relaxed``: the lower bound.  |f_i| <= max(mu_s_i, c_roll) N and f_i v_i <= 0 at both
  ends of every interval (any dissipative friction force a brake or a rolling wheel can
  give, engaged fully or not at all or anything between), |F| <= F_max (dead zone,
  motor lag and the no-load limit relaxed).
- ``realisable``: the same with the kinetic bound mu_k_i N (what a sliding braked wheel
  gives; a stuck one holds at least that) and the motor lag kept as a state, so that the
  optimum can be played as binary brakes by sum-up rounding (realise.py).

CasADi is imported when a problem is solved, never at import time of the package.
"""

import math
import time
from dataclasses import dataclass

from ..errors import OptimalError
from ..model.obstacles import DEFAULT_FOOTPRINT, min_clearance

#: the one line a missing solver gives
MISSING = "mamr-cosim optimal needs the optional extra: pip install 'mamr-cosim[optimal]'"


#: power a friction force may feed in, f_i v_i <= POWER_SLACK [W] (a widening of the relaxation)
POWER_SLACK = 1e-3


def require_casadi():
    """Import CasADi or raise :class:`~mamr_cosim.errors.OptimalError` with :data:`MISSING`.

    Returns
    -------
    module
        The ``casadi`` module.
    """
    try:
        import casadi
    except ImportError:
        raise OptimalError(MISSING) from None
    return casadi


def wrap(a):
    """``a`` wrapped to (-pi, pi] [rad]."""
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Solution:
    """A solved problem: total time, the grid and the states and controls on it.

    Parameters
    ----------
    T : float
        Total time [s].
    times : list of float
        Node times (n_legs * n + 1 values) [s].
    states : list of list
        State at each node: ``[x, y, theta, u, omega]`` (+ ``[Fm]`` with the motor lag).
    controls : list of list
        Per interval ``[F, f_1, f_2]`` (F the command when the lag is a state).
    variant : str
        ``relaxed`` or ``realisable``.
    solver_time : float
        Wall time of the solve(s) [s].
    legs : tuple of float, optional
        Duration of each leg (start -> via points -> target) [s]; empty: one leg.
    """

    T: float
    times: list
    states: list
    controls: list
    variant: str
    solver_time: float
    legs: tuple = ()

    def control_at(self, t):
        """The piecewise-constant control ``[F, f_1, f_2]`` in force at time ``t``."""
        lo, hi = 0, len(self.controls) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self.times[mid] <= t:
                lo = mid
            else:
                hi = mid - 1
        return self.controls[lo]

    def interval_at(self, t):
        """Index of the interval containing ``t``."""
        k = 0
        while k + 1 < len(self.controls) and self.times[k + 1] <= t:
            k += 1
        return k


def rhs(X, F, f1, f2, p, tau=0.0):
    """Right-hand side of the plant's equations of motion (docs/physics.md), CasADi or float.

    Parameters
    ----------
    X : sequence
        ``(x, y, theta, u, omega[, Fm])``.
    F : drive force [N] (the command when ``tau`` > 0: then X carries the force Fm).
    f1, f2 : friction forces of the Brake 1 (left, y = +b) and Brake 2 wheel along x_r [N].
    p : PlantParams
    tau : float
        Motor time constant kept as a state (0: F acts at once).
    """
    cs = require_casadi()
    th, u, om = X[2], X[3], X[4]
    Fm = X[5] if tau > 0.0 else F
    Ia = p.yaw_inertia_axle
    w = -p.alpha * om
    out = [u * cs.cos(th) - w * cs.sin(th),
           u * cs.sin(th) + w * cs.cos(th),
           om,
           (Fm + f1 + f2) / p.m - p.alpha * om * om,
           (p.alpha * p.m * u * om + p.b * (f2 - f1)) / Ia]
    if tau > 0.0:
        out.append((F - Fm) / tau)
    return cs.vertcat(*out)


def _rk4(X, F, f1, f2, dt, p, tau, sub):
    h = dt / sub
    for _ in range(sub):
        k1 = rhs(X, F, f1, f2, p, tau)
        k2 = rhs(X + 0.5 * h * k1, F, f1, f2, p, tau)
        k3 = rhs(X + 0.5 * h * k2, F, f1, f2, p, tau)
        k4 = rhs(X + h * k3, F, f1, f2, p, tau)
        X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def friction_caps(p, variant):
    """Largest friction force of each braked wheel in the variant [N]: (cap_1, cap_2)."""
    N = p.normal_load
    caps = []
    for wheel in (1, 2):
        mu_k, mu_s = p.wheel_friction(wheel)
        caps.append(max(mu_s, p.c_roll) * N if variant == "relaxed" else mu_k * N)
    return tuple(caps)


def poses_rad(start, target, via=()):
    """Start, via points and target in radians, each heading unwrapped to the nearest turn of the previous."""
    out = [(float(start[0]), float(start[1]), math.radians(start[2]))]
    for q in tuple(via) + (target,):
        th = math.radians(q[2])
        out.append((float(q[0]), float(q[1]), out[-1][2] + wrap(th - out[-1][2])))
    return out


def solve(start, target, plant_params, via=(), variant="relaxed", n_intervals=40, sub=2,
          guess=None, turns=None, start_velocity=(0.0, 0.0, 0.0), max_iter=1500, obstacles=(),
          footprint=DEFAULT_FOOTPRINT, clearance=0.0):
    """Solve the minimum-time problem once from one initial guess.

    Parameters
    ----------
    start, target : tuple
        Poses (x [m], y [m], heading [deg]); the start at rest (or ``start_velocity``), the
        target at rest.
    plant_params : PlantParams
    via : sequence of tuple
        Poses passed through (any speed) in order.
    variant : str
        ``relaxed`` (lower bound) or ``realisable``.
    n_intervals : int
        Shooting intervals per leg.
    sub : int
        RK4 steps per interval.
    guess : Solution, optional
        Warm start (its grid is interpolated).
    turns : sequence of int, optional
        Whole turns added to each leg's heading change (multi-start over the way round).
    start_velocity : tuple
        ``(u, omega, Fm)`` at the start.
    max_iter : int
        IPOPT iteration limit.
    obstacles : sequence of Circle or Box, optional
        Fixed obstacles the footprint keeps out of at every node (optimal/obstacles.py).
    footprint : Footprint, optional
        The robot's outline.
    clearance : float, optional
        Clearance of the ``realisable`` problem from the obstacles [m]; less where the start
        or the target has less (what they have, less 5 mm); the ``relaxed`` problem keeps
        none (it contains every collision-free motion).

    Returns
    -------
    Solution

    Raises
    ------
    OptimalError
        When IPOPT does not converge.
    """
    cs = require_casadi()
    p = plant_params
    tau = p.tau_motor if variant == "realisable" else 0.0
    poses = poses_rad(start, target, via)
    legs = len(poses) - 1
    turns = tuple(turns) if turns is not None else (0,) * legs
    for j in range(legs):
        poses[j + 1] = poses[j + 1][:2] + (poses[j + 1][2] + 2 * math.pi * sum(turns[:j + 1]),)
    obstacles = tuple(obstacles)
    nlp = _problem(p, variant, n_intervals, sub, legs, max_iter, obstacles, footprint)
    opti, T, X, U = nlp["opti"], nlp["T"], nlp["X"], nlp["U"]
    if obstacles:
        ends = [min_clearance((q[0], q[1], q[2]), obstacles, footprint) for q in (poses[0], poses[-1])]
        opti.set_value(nlp["clearance"], max(0.0, min([clearance] + [e - 0.005 for e in ends])))
    u0, om0, F0 = start_velocity
    init = [poses[0][0], poses[0][1], poses[0][2], u0, om0] + ([F0] if tau > 0.0 else [])
    opti.set_value(nlp["init"], init)
    opti.set_value(nlp["poses"], cs.DM(poses[1:]).T)
    _initial_guess(opti, X, U, T, poses, p, n_intervals, nlp["nx"], guess)
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise OptimalError(f"the {variant} problem did not solve: {str(exc).splitlines()[-1]}") from None
    wall = time.perf_counter() - t0
    Tv = [float(v) for v in cs.DM(sol.value(T)).full().ravel()]
    Xv = cs.DM(sol.value(X)).full()
    Uv = cs.DM(sol.value(U)).full()
    times = [0.0]
    for j in range(legs):
        for _ in range(n_intervals):
            times.append(times[-1] + Tv[j] / n_intervals)
    return Solution(sum(Tv), times, [list(map(float, Xv[:, k])) for k in range(Xv.shape[1])],
                    [list(map(float, Uv[:, k])) for k in range(Uv.shape[1])], variant, wall, tuple(Tv))


_CACHE = {}


def _problem(p, variant, n, sub, legs, max_iter, obstacles=(), footprint=DEFAULT_FOOTPRINT):
    """The NLP of one plant, variant, grid and obstacles, built once.

    The start, the poses and the clearance are parameters.
    """
    key = (p, variant, n, sub, legs, max_iter) + ((obstacles, footprint) if obstacles else ())
    if key in _CACHE:
        return _CACHE[key]
    cs = require_casadi()
    tau = p.tau_motor if variant == "realisable" else 0.0
    nx = 6 if tau > 0.0 else 5
    Xs, Us, dts = cs.MX.sym("x", nx), cs.MX.sym("u", 3), cs.MX.sym("dt")
    step = cs.Function("step", [Xs, Us, dts], [_rk4(Xs, Us[0], Us[1], Us[2], dts, p, tau, sub)])
    step = step.expand()
    cap1, cap2 = friction_caps(p, variant)
    opti = cs.Opti()
    T = opti.variable(legs)
    X = opti.variable(nx, legs * n + 1)
    U = opti.variable(3, legs * n)
    init = opti.parameter(nx)
    poses = opti.parameter(3, legs)
    opti.minimize(cs.sum1(T))
    b = p.b
    for j in range(legs):
        opti.subject_to(opti.bounded(0.02, T[j], 300.0))
        Xk = X[:, j * n:(j + 1) * n]
        Xn = X[:, j * n + 1:(j + 1) * n + 1]
        Uk = U[:, j * n:(j + 1) * n]
        mapped = step.map(n)
        opti.subject_to(Xn == mapped(Xk, Uk, cs.repmat(T[j] / n, 1, n)))
        for Xe in (Xk, Xn):
            # friction against the contact's velocity (a wheel with no friction has none to orient)
            # (to POWER_SLACK W: a slack that only widens the relaxation and eases IPOPT at v = 0)
            if cap1 > 0.0:
                opti.subject_to(Uk[1, :] * (Xe[3, :] - b * Xe[4, :]) <= POWER_SLACK)
            if cap2 > 0.0:
                opti.subject_to(Uk[2, :] * (Xe[3, :] + b * Xe[4, :]) <= POWER_SLACK)
        opti.subject_to(X[0:3, (j + 1) * n] == poses[:, j])
    opti.subject_to(opti.bounded(-p.F_max, U[0, :], p.F_max))
    for row, cap in ((1, cap1), (2, cap2)):
        opti.subject_to(opti.bounded(-cap, U[row, :], cap) if cap > 0.0 else U[row, :] == 0)
    if tau > 0.0:
        opti.subject_to(opti.bounded(-p.F_max, X[5, :], p.F_max))
        opti.subject_to(X[5, legs * n] == 0)
    opti.subject_to(X[:, 0] == init)
    opti.subject_to(X[3:5, legs * n] == 0)
    clearance = None
    if obstacles:
        from .obstacles import add_constraints
        clearance = opti.parameter()
        add_constraints(opti, X[0:3, 1:], obstacles, footprint, variant, clearance)
    opti.solver("ipopt", {"print_time": False, "expand": True},
                {"print_level": 0, "max_iter": max_iter, "tol": 1e-8, "acceptable_tol": 1e-6,
                 "sb": "yes", "mu_strategy": "adaptive"})
    _CACHE[key] = {"opti": opti, "T": T, "X": X, "U": U, "init": init, "poses": poses, "nx": nx,
                   "clearance": clearance}
    return _CACHE[key]


def _initial_guess(opti, X, U, T, poses, p, n, nx, guess):
    """Straight-line interpolation of the poses, or a previous solution resampled."""
    legs = len(poses) - 1
    if guess is not None:
        Tg = guess.T
        # per leg when the guess has the same legs, else the legs share its time equally
        Tl = list(guess.legs) if len(guess.legs) == legs else [Tg / legs] * legs
        for j in range(legs):
            opti.set_initial(T[j], Tl[j])
        for k in range(legs * n + 1):
            j = min(k // n, legs - 1)
            t = min(Tg, sum(Tl[:j]) + Tl[j] * (k - j * n) / n)
            i = min(guess.interval_at(t), len(guess.controls) - 1)
            t0, t1 = guess.times[i], guess.times[i + 1]
            a = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
            s = [(1 - a) * guess.states[i][r] + a * guess.states[i + 1][r] for r in range(min(nx, 5))]
            if nx > 5:
                s.append(guess.states[i][5] if len(guess.states[i]) > 5 else guess.controls[i][0])
            opti.set_initial(X[:, k], s)
            if k < legs * n:
                opti.set_initial(U[:, k], guess.controls[i])
        return
    for j in range(legs):
        (xa, ya, ta), (xb, yb, tb) = poses[j], poses[j + 1]
        d = math.hypot(xb - xa, yb - ya)
        Tj = 2.0 * math.sqrt(max(d, 0.05) * p.m / p.F_max) + 0.8 * math.sqrt(abs(tb - ta) + 0.05)
        opti.set_initial(T[j], Tj)
        opti.set_initial(U[:, j * n:(j + 1) * n], 0.0)
        for k in range(n + 1):
            s = k / n
            shape = 3 * s * s - 2 * s ** 3
            vel = 6 * s * (1 - s) / Tj
            st = [xa + (xb - xa) * shape, ya + (yb - ya) * shape, ta + (tb - ta) * shape,
                  d * vel, (tb - ta) * vel] + ([0.0] if nx > 5 else [])
            opti.set_initial(X[:, j * n + k], st)
