"""MAMR plant: 2-DOF nonholonomic robot with ON/OFF braked wheels.

Velocity-level time stepping (Moreau-Jean): per substep h the free velocity
nu* = (u, omega) gets the drive impulse and the gyroscopic terms, then the
friction impulses p_i of the braked wheels solve the box problem

    v+ = v* + W p,   |p_i| <= mu_i N h,   p_i = -mu_i N h sgn(v+_i) unless v+_i = 0,

with W = J M^-1 J^T, J_i = [1, -y_i], M = diag(m, I + m alpha^2).  The pose takes
the exact SE(2) exponential of the new body twist (u, w = -alpha omega, omega).
See docs/physics.md for the derivation and the checks.
"""

import math

from .params import POSE, PlantParams

try:
    import cython
except ImportError:             # no Cython installed: the pure-Python build
    import types
    cython = types.SimpleNamespace(compiled=False)
if cython.compiled:             # (Cython decides this when it compiles and drops the other branch)
    # the compiled build (plant.pxd types the loop): C's libm, the functions math wraps
    from cython.cimports.libc.math import atan2, cos, fabs, sin
else:
    from math import atan2, cos, sin
    fabs = abs                  # on floats the same as C's fabs, and quicker than math.fabs

_PI = math.pi
# rounding allowance on the sign conditions of a sliding contact [m/s]
_TOL = 1e-12
# contact speed below which a braked wheel counts as at rest [m/s]
_REST = 1e-12


def motor_force(command, F_max, F_deadzone):
    """Force the drive motor gives for a command: dead zone, then saturation."""
    if abs(command) < F_deadzone:
        return 0.0
    if command > F_max:
        return F_max
    if command < -F_max:
        return -F_max
    return float(command)


def solve_one_contact(v, w, c):
    """Friction impulse of one braked wheel: (p, stuck) with v+ = v + w p."""
    p = -v / w
    if p > c:
        return c, False
    if p < -c:
        return -c, False
    return p, True


def solve_two_contacts(v1, v2, A, B, c1, c2):
    """Exact solution of the 2-contact box problem with W = [[A, B], [B, A]].

    Returns (p1, p2, stuck1, stuck2).  W is positive definite (A > |B|), so the
    problem is a strictly convex QP; the stick/slip-sign cases are enumerated
    until the one whose complementarity conditions hold is found.
    """
    det = A * A - B * B
    # both stick
    p1 = -(A * v1 - B * v2) / det
    p2 = -(A * v2 - B * v1) / det
    if -c1 <= p1 <= c1 and -c2 <= p2 <= c2:
        return p1, p2, True, True
    # one sticks, the other slides
    for s2 in ((1.0, -1.0) if v2 >= 0.0 else (-1.0, 1.0)):
        q2 = -s2 * c2
        q1 = -(v1 + B * q2) / A
        if -c1 <= q1 <= c1 and s2 * (v2 + B * q1 + A * q2) >= -_TOL:
            return q1, q2, True, False
    for s1 in ((1.0, -1.0) if v1 >= 0.0 else (-1.0, 1.0)):
        q1 = -s1 * c1
        q2 = -(v2 + B * q1) / A
        if -c2 <= q2 <= c2 and s1 * (v1 + A * q1 + B * q2) >= -_TOL:
            return q1, q2, False, True
    # both slide
    for s1 in ((1.0, -1.0) if v1 >= 0.0 else (-1.0, 1.0)):
        for s2 in ((1.0, -1.0) if v2 >= 0.0 else (-1.0, 1.0)):
            q1 = -s1 * c1
            q2 = -s2 * c2
            if s1 * (v1 + A * q1 + B * q2) >= -_TOL and s2 * (v2 + B * q1 + A * q2) >= -_TOL:
                return q1, q2, False, False
    raise ArithmeticError(f"no solution of the contact problem for v=({v1}, {v2})")


if not cython.compiled:
    # what the loop of substeps calls, for the pure-Python build to bind as locals (a local
    # is looked up faster than a global); the compiled build calls the C functions instead
    _LOOP_FUNCTIONS = (sin, cos, fabs, solve_one_contact, solve_two_contacts)


class Plant:
    """State and stepping of the robot.

    Parameters
    ----------
    params : PlantParams
        Physical parameters.
    x0, y0, theta0 : float
        Initial pose of the centre of mass [m, m, rad].
    """

    __slots__ = ("params", "x", "y", "theta", "u", "omega", "stuck_left", "stuck_right",
                 "drive_force", "brake_state", "_brake_command", "_brake_wait",
                 "_m", "_Ia", "_sm", "_sI", "_b", "_alpha", "_N", "_gyro", "_A", "_B",
                 "_ideal_motor", "_ideal_brakes", "_mu1", "_mu2", "time", "_stuck_force")

    def __init__(self, params=None, x0=0.0, y0=0.0, theta0=0.0):
        self.params = params if params is not None else PlantParams()
        p = self.params
        self._m = p.m
        self._Ia = p.yaw_inertia_axle
        # the scales of the gyroscopic rotation's coordinates (sqrt(m) u, sqrt(Ia) omega)
        self._sm, self._sI = math.sqrt(p.m), math.sqrt(self._Ia)
        self._b = p.b
        self._alpha = p.alpha
        self._N = p.normal_load
        # rate of the energy-preserving gyroscopic rotation per unit omega
        self._gyro = p.alpha * math.sqrt(p.m / self._Ia)
        self._A = 1.0 / p.m + p.b * p.b / self._Ia
        self._B = 1.0 / p.m - p.b * p.b / self._Ia
        self._ideal_motor = p.tau_motor == 0.0 and p.v_noload == 0.0
        self._ideal_brakes = p.brake_delay_on == 0.0 and p.brake_delay_off == 0.0
        self._mu1, self._mu2 = p.wheel_friction(1), p.wheel_friction(2)
        self.reset(x0, y0, theta0)

    def reset(self, x0=0.0, y0=0.0, theta0=0.0):
        """Put the robot at rest at the given pose, no wheel stuck, no force.

        The brakes take the first command :meth:`step` gets without delay (the robot was
        standing with its brakes as first commanded).
        """
        for name, v in zip(POSE.names, (x0, y0, theta0), strict=True):
            if not math.isfinite(v):
                raise ValueError(f"initial pose {name} must be finite (got {v!r})")
        self.x, self.y, self.theta = float(x0), float(y0), float(theta0)
        self.u = 0.0
        self.omega = 0.0
        self.stuck_left = False
        self.stuck_right = False
        self.drive_force = 0.0
        # per brake (left, right): whether it grips, the last command, the time until a
        # pending change of state takes effect (None: none pending)
        self.brake_state = [None, None]
        self._brake_command = [None, None]
        self._brake_wait = [None, None]
        self.time = 0.0             # since the reset: when a fault begins [s]
        self._stuck_force = None    # force a stuck drive holds (None: not failed yet) [N]

    @property
    def wheel_speeds(self):
        """Speeds of the left and right wheel contacts along x_r [m/s]."""
        return self.u - self._b * self.omega, self.u + self._b * self.omega

    @property
    def kinetic_energy(self):
        """Kinetic energy 1/2 m u^2 + 1/2 (I + m alpha^2) omega^2 [J]."""
        return 0.5 * self._m * self.u ** 2 + 0.5 * self._Ia * self.omega ** 2

    def get_state(self):
        """All internal state as a tuple (for save and restore)."""
        return (self.x, self.y, self.theta, self.u, self.omega,
                self.stuck_left, self.stuck_right, self.drive_force,
                *self.brake_state, *self._brake_command, *self._brake_wait,
                self.time, self._stuck_force)

    def set_state(self, state):
        """Restore a tuple (or list, as after JSON) from :meth:`get_state`."""
        (self.x, self.y, self.theta, self.u, self.omega,
         self.stuck_left, self.stuck_right, self.drive_force,
         bl, br, cl, cr, wl, wr, self.time, self._stuck_force) = state
        self.brake_state = [bl, br]
        self._brake_command = [cl, cr]
        self._brake_wait = [wl, wr]

    def _command_brakes(self, left, right):
        """Register the brake commands of a step: a change starts its delay."""
        p = self.params
        for i, cmd in enumerate((left, right)):
            if self._brake_command[i] is None:          # first command: already in effect
                self.brake_state[i] = cmd
            elif cmd != self._brake_command[i]:
                self._brake_wait[i] = (None if cmd == self.brake_state[i]
                                       else p.brake_delay_on if cmd else p.brake_delay_off)
            self._brake_command[i] = cmd

    def step(self, force_command, brake_left, brake_right, duration):
        """Advance by ``duration`` seconds with constant inputs.

        The interval is cut into the fewest equal substeps no longer than
        ``params.substep``.  Brake changes and the drive force resolve per substep.  An
        actuator fault (``params.fault``) overrides the commands from ``params.fault_time``
        on; a step in which it begins is integrated in two parts, before and after.
        """
        t0 = self.time
        self.time = t0 + duration
        if self.params.fault == "none":
            self._integrate(force_command, brake_left, brake_right, duration)
            return
        onset = self.params.fault_time
        if t0 < onset < t0 + duration:
            self._integrate(force_command, brake_left, brake_right, onset - t0)
            duration -= onset - t0
        elif t0 < onset:
            self._integrate(force_command, brake_left, brake_right, duration)
            return
        self._integrate(*self._faulty(force_command, brake_left, brake_right), duration)

    def _faulty(self, force_command, brake_left, brake_right):
        """The commands the failed actuators carry out."""
        p = self.params
        fault = p.fault
        if fault == "brake_1_off":
            brake_left = False
        elif fault == "brake_2_off":
            brake_right = False
        elif fault == "brake_1_on":
            brake_left = True
        elif fault == "brake_2_on":
            brake_right = True
        elif fault == "drive_off":
            force_command = 0.0
        elif fault == "drive_stuck":
            if self._stuck_force is None:      # the force it gave the moment it failed
                self._stuck_force = self.drive_force
            force_command = self._stuck_force
        return force_command, brake_left, brake_right

    def _integrate(self, force_command, brake_left, brake_right, duration):
        """Integrate ``duration`` seconds with constant commands, in equal substeps."""
        if not math.isfinite(force_command):
            raise ValueError(f"drive force command must be finite (got {force_command!r})")
        if not duration > 0.0:
            raise ValueError(f"step duration must be positive (got {duration!r})")
        p = self.params
        n = max(1, math.ceil(duration / p.substep - 1e-9))
        h = duration / n
        F = motor_force(force_command, p.F_max, p.F_deadzone)
        brakes = self._brake_plan(brake_left, brake_right, h)
        motor = None if self._ideal_motor else self._motor_plan(h)
        (self.x, self.y, self.theta, self.u, self.omega, self.stuck_left, self.stuck_right,
         self.drive_force, brake_left, brake_right,
         pend_l, wait_l, pend_r, wait_r) = self._substeps(n, h, F, brakes, motor)
        if not self._ideal_brakes:
            self.brake_state = [brake_left, brake_right]
            self._brake_wait = [wait_l if pend_l else None, wait_r if pend_r else None]

    def _brake_plan(self, brake_left, brake_right, h):
        """The brakes over a step: ``(left, right, pend_l, wait_l, pend_r, wait_r, cmd_l, cmd_r, eps)``.

        Ideal brakes take the commands at once (no change pending); else the commands start
        their delays and a change takes effect at the first substep that starts at least its
        delay after the command (to ``eps``, a rounding allowance).  ``pend_*``: whether a
        change is pending, ``wait_*``: its time left (0.0 when none is).
        """
        if self._ideal_brakes:
            self.brake_state = [brake_left, brake_right]
            self._brake_command = [brake_left, brake_right]
            return brake_left, brake_right, False, 0.0, False, 0.0, brake_left, brake_right, 0.0
        self._command_brakes(brake_left, brake_right)
        (left, right), (wait_l, wait_r) = self.brake_state, self._brake_wait
        cmd_l, cmd_r = self._brake_command
        return (left, right, wait_l is not None, 0.0 if wait_l is None else wait_l,
                wait_r is not None, 0.0 if wait_r is None else wait_r, cmd_l, cmd_r, 1e-6 * h)

    def _motor_plan(self, h):
        """A DC motor's per-substep constants: ``(lag, 1 / v_noload or 0)``."""
        p = self.params
        lag = 1.0 - math.exp(-h / p.tau_motor) if p.tau_motor > 0.0 else 1.0
        return lag, (1.0 / p.v_noload if p.v_noload > 0.0 else 0.0)

    def _substeps(self, n, h, F, brakes, motor):
        """``n`` substeps of ``h`` from the state held: :func:`substeps` on the parameters.

        Returns the new ``(x, y, theta, u, omega, stuck_left, stuck_right, drive_force,
        brake_left, brake_right, pending_left, wait_left, pending_right, wait_right)``
        (a wait counts only while its change is pending).
        """
        p = self.params
        brake_left, brake_right, pend_l, wait_l, pend_r, wait_r, cmd_l, cmd_r, eps = brakes
        lag, inv_v0 = (0.0, 0.0) if motor is None else motor
        (mu_k1, mu_s1), (mu_k2, mu_s2) = self._mu1, self._mu2
        return substeps(
            n, h, self.x, self.y, self.theta, self.u, self.omega, self.stuck_left, self.stuck_right,
            F, motor is not None, self.drive_force, lag, inv_v0,
            brake_left, brake_right, not self._ideal_brakes, pend_l, wait_l, pend_r, wait_r,
            cmd_l, cmd_r, eps, p.F_max, self._m, self._Ia, self._sm, self._sI, self._b, self._alpha,
            self._gyro, self._N, mu_k1, mu_s1, mu_k2, mu_s2, p.c_roll, self._A, self._B)


def substeps(n, h, x, y, th, u, om, stuck_l, stuck_r, F, dc, drive_force, lag, inv_v0,
             brake_left, brake_right, timed, pend_l, wait_l, pend_r, wait_r, cmd_l, cmd_r, eps,
             F_max, m, Ia, sm, sI, b, alpha, gyro, N, mu_k1, mu_s1, mu_k2, mu_s2, c_roll, A, B):
    """``n`` substeps of ``h``: the Moreau-Jean step of the module docstring.

    Plain numbers in and out, so that the compiled build (``plant.pxd``) runs it as a C
    loop on C doubles, with the same operations in the same order as the pure-Python one.

    Parameters
    ----------
    n, h : int, float
        Number and length of the substeps [s].
    x, y, th, u, om : float
        Pose [m, m, rad] and velocities [m/s, rad/s] at the start.
    stuck_l, stuck_r : bool
        Whether each braked wheel sticks at the start.
    F : float
        Drive force after dead zone and saturation [N].
    dc : bool
        Whether the drive is a DC motor (``lag``, ``inv_v0``: its per-substep lag and
        1 / v_noload or 0, ``drive_force``: the force it gives at the start); else it
        gives ``F`` at once.
    brake_left, brake_right : bool
        Whether each brake grips at the start.
    timed : bool
        Whether brake changes take their delays (``pend_*``: a change pending, ``wait_*``:
        its time left [s], ``cmd_*``: the state it brings, ``eps``: rounding allowance [s]).
    F_max, m, Ia, sm, sI, b, alpha, gyro, N, mu_k1, mu_s1, mu_k2, mu_s2, c_roll, A, B : float
        The plant's constants: see :class:`Plant` (``sm``, ``sI``: sqrt(m), sqrt(Ia),
        ``gyro``: gyroscopic rate per unit omega, ``N``: normal load, ``A``, ``B``: the
        entries of W).

    Returns
    -------
    tuple
        ``(x, y, th, u, om, stuck_l, stuck_r, drive_force, brake_left, brake_right,
        pend_l, wait_l, pend_r, wait_r)`` at the end (theta in (-pi, pi]).
    """
    if not cython.compiled:
        sin, cos, fabs, solve_one_contact, solve_two_contacts = _LOOP_FUNCTIONS
    half_gyro = 0.5 * h * gyro
    if dc:
        du_drive = 0.0              # set in each substep
        Fm = drive_force
    else:
        du_drive = h * F / m
        Fm = F
    muN_h = N * h
    ck1, cs1, ck2, cs2 = mu_k1 * muN_h, mu_s1 * muN_h, mu_k2 * muN_h, mu_s2 * muN_h
    roll = c_roll > 0.0
    cr = c_roll * muN_h
    rest = _REST
    for _k in range(n):
        if timed:
            if pend_l:
                if wait_l <= eps:
                    brake_left, pend_l = cmd_l, False
                else:
                    wait_l -= h
            if pend_r:
                if wait_r <= eps:
                    brake_right, pend_r = cmd_r, False
                else:
                    wait_r -= h
        if dc:
            # DC motor: the force available in the direction of motion falls with speed
            target = F
            if inv_v0:
                if target > 0.0:
                    limit = F_max * (1.0 - u * inv_v0)
                    if limit < target:
                        target = limit if limit > 0.0 else 0.0
                elif target < 0.0:
                    limit = F_max * (1.0 + u * inv_v0)
                    if limit < -target:
                        target = -limit if limit > 0.0 else 0.0
            Fm += (target - Fm) * lag
            du_drive = h * Fm / m
        # a braked wheel at rest at the start of the substep holds with mu_s (Karnopp)
        if brake_left and not stuck_l:
            stuck_l = fabs(u - b * om) < rest
        if brake_right and not stuck_r:
            stuck_r = fabs(u + b * om) < rest
        # gyroscopic terms: exact-norm Cayley rotation of (sqrt(m) u, sqrt(Ia) omega)
        t = half_gyro * om
        tt = t * t
        d = 1.0 / (1.0 + tt)
        c, s = (1.0 - tt) * d, 2.0 * t * d
        pu, po = sm * u, sI * om
        u = (c * pu - s * po) / sm + du_drive
        om = (s * pu + c * po) / sI
        # friction impulses of the braked wheels (and rolling resistance of free ones)
        if roll or (brake_left and brake_right):
            v1, v2 = u - b * om, u + b * om
            c1 = (cs1 if stuck_l else ck1) if brake_left else cr
            c2 = (cs2 if stuck_r else ck2) if brake_right else cr
            if roll:
                # the common case first: both wheels keep rolling (sliding) the same way
                p1 = -c1 if v1 > 0.0 else c1
                p2 = -c2 if v2 > 0.0 else c2
                w1, w2 = v1 + A * p1 + B * p2, v2 + B * p1 + A * p2
                if v1 * w1 > 0.0 and v2 * w2 > 0.0:
                    stuck_l = stuck_r = False
                else:
                    p1, p2, stuck_l, stuck_r = solve_two_contacts(v1, v2, A, B, c1, c2)
            else:
                p1, p2, stuck_l, stuck_r = solve_two_contacts(v1, v2, A, B, c1, c2)
            if stuck_l and stuck_r:
                u = om = 0.0        # both contacts at rest: J is invertible
            else:
                u += (p1 + p2) / m
                om += b * (p2 - p1) / Ia
                if stuck_l:
                    u = b * om      # v_left = 0 exactly, not only to rounding
                elif stuck_r:
                    u = -b * om
        elif brake_left:
            p1, stuck_l = solve_one_contact(u - b * om, A, cs1 if stuck_l else ck1)
            stuck_r = False
            om -= b * p1 / Ia
            u = b * om if stuck_l else u + p1 / m
        elif brake_right:
            p2, stuck_r = solve_one_contact(u + b * om, A, cs2 if stuck_r else ck2)
            stuck_l = False
            om += b * p2 / Ia
            u = -b * om if stuck_r else u + p2 / m
        else:
            stuck_l = stuck_r = False
        # pose: exact SE(2) exponential of the body twist (u, -alpha omega, omega)
        w = -alpha * om
        dth = om * h
        if fabs(dth) < 1e-4:
            dth2 = dth * dth
            sinc = 1.0 - dth2 / 6.0
            cosc = 0.5 * dth * (1.0 - dth2 / 12.0)
        else:
            sinc = sin(dth) / dth
            cosc = (1.0 - cos(dth)) / dth
        bx = h * (u * sinc - w * cosc)
        by = h * (u * cosc + w * sinc)
        ct, st = cos(th), sin(th)
        x += ct * bx - st * by
        y += st * bx + ct * by
        th += dth
    # keep theta in (-pi, pi]
    if th > _PI or th <= -_PI:
        th = atan2(sin(th), cos(th))
    return (x, y, th, u, om, stuck_l, stuck_r, Fm, brake_left, brake_right, pend_l, wait_l, pend_r, wait_r)
