"""The control laws as functions: rate estimates, the pivot PD, the sliding law, modulation.

Each function reads and writes only the state parts it is given
(:mod:`~mamr_cosim.model.state`) and the parameters (:class:`~.params.ControllerParams`),
so a test can call one law alone.  docs/controller.md gives the reasons behind the laws.
"""

import math

from .geometry import clamp, wrap_angle

#: a pose held unchanged this long means rest, not a sensor between frames [s]
HOLD_REST = 0.05
#: times closer than this count as equal (a float step added up vs integer ticks) [s]
TIME_TOL = 1e-9
#: above v_max + OVERSPEED v_guard the sliding law's drive pushes no more
OVERSPEED = 0.25
#: backward cruise speed, as a fraction of v_max, once a backward slide lost its heading
BACK_SLOW = 0.5
#: time constant of the position plan on the last stretch before landing on a waypoint [s]
PLAN_TIME = 0.2
#: that plan's speed stays within these fractions of v_coast (slower stalls, faster overshoots)
PLAN_SPEED_RANGE = (0.5, 1.5)
#: largest loop gain per step the speed loop is given, K2 h (a 2 kg robot stays stable) [kg]
LOOP_GAIN_STEP = 1.2
#: the drive counts as too weak for one brake once F_hat reaches this fraction of F_max
WEAK_DRIVE = 0.97
#: ... while the robot makes less than this fraction of v_ref
WEAK_SPEED = 0.5
#: a halt teaches its deceleration only from above this multiple of v_coast (below, the
#: distance is mostly the delays: brakes, latency, the step)
LEARN_HALT_SPEED = 3.0
#: a halt shorter than this teaches nothing [m]
LEARN_HALT_DIST = 1e-3
#: the learnt halting deceleration stays within this floor [m/s^2] and multiple of a_halt
HALT_DECEL_MIN = 0.3
HALT_DECEL_MAX = 3.0
#: a sigma-delta pulse is due once the remainder reaches this fraction of one pulse
PULSE_THRESHOLD = 0.5
#: the stop window spans at least this many communication steps (two poses to difference)
MIN_WINDOW_STEPS = 2.0
#: over the stop window the yaw rate must stay below this fraction of rate_tol (the window's
#: mean rate is steadier than the filtered one, so the limit is tighter)
WINDOW_RATE_FRACTION = 0.5
#: the rest test before a stop is published (:func:`at_rest`, issue 20): its window [s], ...
REST_WINDOW = 0.2
#: ... the pose noise it is designed for (the envelope's top, examples/robustness.toml:
#: 1 mm each axis, 0.3 deg) ...
REST_NOISE_XY = 1e-3
REST_NOISE_THETA = math.radians(0.3)
#: ... its thresholds in standard errors of the window's fitted rates under that noise ...
REST_SIGMAS = 5.5
#: ... the fewest new poses the window must hold ...
REST_MIN_POSES = 4
#: ... and how long before the window the hold must have begun: the sensor's latency and the
#: brakes' delay (the envelope's tops, 20 ms and 30 ms), so that every pose of the window
#: shows the robot braked [s]
REST_LATENCY = 0.02
REST_DELAY = REST_LATENCY + 0.03


# ------------------------------------------------------------------ estimates
def estimate_rates(est, laws, x, y, th, dt, rate_filter):
    """Filtered forward speed and yaw rate from the pose difference (a held pose keeps them)."""
    prev = est.prev_pose
    if prev is not None and (x, y, th) == prev and dt > 0.0:
        # the same pose again: a sensor holding its last frame (frames slower than the
        # step); keep the rates until a new frame, or call it rest after HOLD_REST
        est.fresh = False
        est.held += dt
        if est.held >= HOLD_REST:
            est.u = est.om = 0.0
            laws.edot = None
        return
    est.prev_pose = (x, y, th)
    span = dt + est.held
    est.held = 0.0
    est.fresh = True
    if prev is None or span <= 0.0:
        return
    px, py, pth = prev
    dth = wrap_angle(th - pth)
    mid = pth + 0.5 * dth
    u = ((x - px) * math.cos(mid) + (y - py) * math.sin(mid)) / span
    om = dth / span
    est.span = span
    tau = rate_filter
    a = span / (tau + span) if tau > 0.0 else 1.0
    est.u += a * (u - est.u)
    est.om += a * (om - est.om)


def windowed_rates(est, t, x, y, th, stop_window):
    """Speed and yaw rate over the last ``stop_window``: robust to pose noise."""
    w = est.window
    w.append((t, x, y, th))
    span = max(stop_window, MIN_WINDOW_STEPS * est.dt)
    while len(w) > 2 and w[1][0] <= t - span + TIME_TOL:
        w.pop(0)
    t0, x0, y0, th0 = w[0]
    T = t - t0
    if T <= 0.0:
        est.v_w = est.om_w = 0.0
        return
    est.v_w = math.hypot(x - x0, y - y0) / T
    est.om_w = wrap_angle(th - th0) / T


def rest_window(est, t, x, y, th):
    """Keep the new poses (not held frames) of the last REST_WINDOW for :func:`at_rest`."""
    if not est.fresh:
        return
    w = est.rest
    w.append((t, x, y, th))
    while len(w) > 2 and w[1][0] <= t - REST_WINDOW + TIME_TOL:
        w.pop(0)


def window_fit(w):
    """Least-squares rates over the poses ``w`` (t, x, y, theta): ``(v, omega, standard error)``.

    ``v`` is the fitted speed (the norm of the x and y slopes), ``omega`` the heading's slope;
    the standard error is that of a slope per unit of pose noise, ``1 / sqrt(sum (t - t_mean)^2)``.
    """
    t0, _, _, th0 = w[0]
    n = len(w)
    ts = [q[0] - t0 for q in w]
    hs = [wrap_angle(q[3] - th0) for q in w]
    tm = sum(ts) / n
    sxx = sum((ti - tm) ** 2 for ti in ts)
    if sxx <= 0.0:
        return math.inf, math.inf, math.inf

    def slope(values):
        vm = sum(values) / n
        return sum((ti - tm) * (v - vm) for ti, v in zip(ts, values, strict=True)) / sxx

    vx, vy = slope([q[1] for q in w]), slope([q[2] for q in w])
    return math.hypot(vx, vy), slope(hs), 1.0 / math.sqrt(sxx)


def at_rest(est, hold_since):
    """Whether the robot is at rest by a test that pose noise cannot pass by chance (issue 20).

    Only a robot held (both brakes, no force) since ``hold_since`` [s] is tested, and only
    on poses that show the robot under the hold.  It is at rest when either its pose has
    not changed for HOLD_REST up to a pose taken after the hold began (REST_LATENCY: noise
    changes every frame; a robot at rest under a hold stays at rest), or a line fitted
    through the new poses of the last REST_WINDOW, all taken REST_DELAY after the hold
    began (a braked robot, whose speed only falls), at least REST_MIN_POSES of them, has a
    speed below REST_SIGMAS standard errors of REST_NOISE_XY and a yaw rate below
    REST_SIGMAS standard errors of REST_NOISE_THETA.
    docs/controller.md, "A stop only at rest", gives the false-pass rates.
    """
    if hold_since is None:
        return False
    held_for = est.t - hold_since + TIME_TOL
    if est.held >= HOLD_REST and held_for >= REST_LATENCY:
        return True
    w = est.rest
    if held_for < REST_WINDOW + REST_DELAY or len(w) < REST_MIN_POSES \
            or w[-1][0] - w[0][0] < REST_WINDOW - TIME_TOL:
        return False
    v, om, se = window_fit(w)
    return v < REST_SIGMAS * REST_NOISE_XY * se and abs(om) < REST_SIGMAS * REST_NOISE_THETA * se


def stopped(est, p):
    """Whether the robot is at rest: by the filtered rates, or over a full window."""
    return (abs(est.u) < p.v_stop and abs(est.om) < p.rate_tol) or \
        (est.v_w < p.v_stop and abs(est.om_w) < WINDOW_RATE_FRACTION * p.rate_tol and
         est.window[-1][0] - est.window[0][0] >= p.stop_window - TIME_TOL)


def error_rate(laws, est, e, rate_filter):
    """Rate of the heading error ``e``, filtered as the rates are; held between frames."""
    if not est.fresh and laws.edot is not None:
        return laws.edot          # no new frame: the last rate
    prev = laws.e_prev
    laws.e_prev = e
    if prev is None or est.dt <= 0.0 or laws.edot is None:
        laws.edot = -est.om
    else:
        # filtered as the rates are (rate_filter): a raw difference of a noisy heading
        # over one step is +-0.3 rad/s at 0.1 deg of noise, larger than lambda e
        span = max(est.span, est.dt)
        tau = rate_filter
        a = span / (tau + span) if tau > 0.0 else 1.0
        laws.edot += a * (wrap_angle(e - prev) / span - laws.edot)
    return laws.edot


# ------------------------------------------------------------------ force modulation
def modulated(laws, dt, F, lo, hi):
    """|F| clamped to ``hi``; a demand below ``lo`` (the dead zone) as pulses of ``lo``.

    Sigma-delta modulation: the pulses carry the demanded impulse on average, so a
    small demand is neither amplified to ``lo`` (a limit cycle at a large step) nor lost.
    """
    if abs(F) >= lo:
        laws.impulse = 0.0
        return clamp(F, -hi, hi)
    h = dt if dt > 0.0 else 1.0
    laws.impulse += F * h
    if abs(laws.impulse) >= PULSE_THRESHOLD * lo * h:
        out = lo if laws.impulse > 0.0 else -lo
        laws.impulse -= out * h
        return out
    return 0.0


# ------------------------------------------------------------------ pivot
def pivot_pd(laws, dt, p, pivot, cap, e, edot):
    """Drive force of a pivot about the wheel on side ``pivot`` (+1 left) toward heading error ``e``.

    ``theta'' = y_p F_d / I_p``: the PD's sign follows the pivot side; saturating ``e``
    bounds the pivot rate near ``Kp e_max / Kd``, so the held wheel holds against the
    centripetal force.  ``cap`` is that wheel's adapted force limit.
    """
    e_sat = clamp(e, -p.pivot_error_max, p.pivot_error_max)
    # integral action on the last degrees (the error clamped to pivot_band): rolling
    # resistance and the drive's dead zone otherwise hold the pivot a degree or two short
    if dt > 0.0 and p.pivot_integral_time > 0.0:
        lim = p.F_min / p.Kp * p.pivot_integral_time
        laws.e_int = clamp(laws.e_int + clamp(e, -p.pivot_band, p.pivot_band) * dt, -lim, lim)
    F = pivot * (p.Kp * (e_sat + laws.e_int / p.pivot_integral_time) + p.Kd * edot)
    return modulated(laws, dt, F, min(p.F_min, cap), min(p.F_reach_max, cap))


# ------------------------------------------------------------------ sliding law
def surface(laws, dt, p, e, edot, lam, frozen):
    """Sliding surface with integral action: S = de/dt + lambda (e + (1/T) int e dt).

    Switched brakes of unequal friction, with their delays, limit-cycle around the
    surface: the mean of sgn(S) then balances the two wheels' yaw moments, not the
    heading error, and a worn wheel leaves a standing heading error of several
    degrees.  The integral (bounded by ``slide_integral_max``) removes it; ``frozen``
    (halting, or rolling free to the stop point) holds it: no brake acts there but a
    heading error beyond free_band, and an integral winding up would trip it.
    """
    if dt > 0.0 and not frozen:
        lim = p.slide_integral_max * p.slide_integral_time
        laws.s_int = clamp(laws.s_int + e * dt, -lim, lim)
    return edot + lam * (e + laws.s_int / p.slide_integral_time)


def stop_ahead(dist, v, a_hat, h, margin):
    """Whether a halt must begin now to stop ``dist`` ahead (speed ``v``, deceleration ``a_hat``)."""
    return dist - max(v, 0.0) * (v / (2.0 * a_hat) + h) <= margin


def speed_reference(laws, p, t, h, dist, v_top, planned):
    """The stopping law's speed reference ``v_ref = K1 d / K2`` (ramped, capped at ``v_top``).

    On the last stretch (``v_law < v_coast``) it does not fall below ``v_coast``: the robot
    arrives at a speed the loop holds.  ``planned``: that stretch lands on an intermediate
    waypoint and follows a position plan at ``v_coast`` from where it began (the next leg
    starts when this one ends; a speed loop keeps the distance each brake pulse loses).
    """
    v_law = max(dist, 0.0) * p.K1 / p.K2
    laws.coast = v_law < p.v_coast
    if laws.coast and planned:
        if laws.plan is None:
            laws.plan = (t, dist)
        t_c, d_c = laws.plan
        d_plan = max(d_c - p.v_coast * (t - t_c), 0.0)
        lo, hi = PLAN_SPEED_RANGE
        v_law = clamp(p.v_coast + (dist - d_plan) / PLAN_TIME, lo * p.v_coast, hi * p.v_coast)
        v_ref = min(v_law, v_top, laws.v_ref + p.a_ramp * h)
    else:
        v_ref = min(max(v_law, p.v_coast), v_top, laws.v_ref + p.a_ramp * h)
    laws.v_ref = v_ref
    return v_ref


def slide_brakes(p, S, sigma, v, v_ref, rolling_free, one_brake):
    """Brakes of the sliding law: sgn(S) picks the brake, or the free-rolling third state.

    Rolling free (``rolling_free``: the drive too weak, the last stretch, one brake dead),
    both brakes are off unless the heading needs one (|S| > free_band) or the robot is
    faster than v_ref + v_band (not with one brake: it would yaw the robot toward itself).
    """
    if rolling_free:
        on = abs(S) > p.free_band or (v > v_ref + p.v_band and not one_brake)
        left = on and ((S >= 0.0) if sigma > 0.0 else (S < 0.0))
        return left, on and not left
    left = (S >= 0.0) if sigma > 0.0 else (S < 0.0)
    return left, not left


def brake_dwell(laws, t, p, left, right, was_left, was_right, free):
    """Engage a brake only ``brake_dwell`` after the last engagement.

    So that a solenoid's release delay does not put both brakes on at every switch.
    """
    if (left and not was_left) or (right and not was_right):
        if t - laws.switched < p.brake_dwell - TIME_TOL:
            left, right = was_left and left, was_right and right
            if not (left or right) and not free:
                left, right = was_left, was_right
        else:
            laws.switched = t
    return left, right


def drive_force(adapt, p, h, K2, v_ref, v, one):
    """Speed loop ``F_hat + K2 (v_ref - v)``; the compensation of this brake state adapts.

    One friction compensation per brake state (``one``: one brake on; else both off), each
    adapted by integral action while that state is commanded.  Above cruise the drive
    pushes no more (one compensation for two wheels of unequal friction drove the robot on
    the weaker brake to 0.8 m/s).
    """
    F_hat = adapt.F_hat if one else adapt.F_hat0
    err = v_ref - v
    F_des = F_hat + K2 * err
    if h > 0.0:
        F_hat = clamp(F_hat + K2 / p.adapt_time * err * h, 0.0, p.F_max)
        if one:
            adapt.F_hat = F_hat
        else:
            adapt.F_hat0 = F_hat
    if v > p.v_max + OVERSPEED * p.v_guard:
        F_des = min(F_des, 0.0)
    return F_des


def loop_gain(p, h):
    """The speed loop's gain: ``K2``, at most LOOP_GAIN_STEP / h."""
    return min(p.K2, LOOP_GAIN_STEP / h) if h > 0.0 else p.K2


def watch_drive(adapt, t, p, v, v_ref):
    """Switch to the free-rolling law when the drive cannot beat one brake's friction."""
    if adapt.free:
        return
    if adapt.F_hat >= WEAK_DRIVE * p.F_max and v < WEAK_SPEED * v_ref:
        if adapt.weak_since is None:
            adapt.weak_since = t
        elif t - adapt.weak_since >= p.adapt_time:
            adapt.free = True
    else:
        adapt.weak_since = None


def learn_halt(adapt, pose, p):
    """Deceleration of the halt just finished (delays included), for the next prediction."""
    if adapt.halt_start is None:
        return
    x0, y0, v0 = adapt.halt_start
    adapt.halt_start = None
    d = math.hypot(pose[0] - x0, pose[1] - y0)
    # only from a halt at speed: from v_coast the distance is mostly the delays (brakes,
    # latency, the step), linear in v, and as a deceleration it made the next halt from
    # 0.5 m/s come 0.28 m early
    if v0 > LEARN_HALT_SPEED * p.v_coast and d > LEARN_HALT_DIST:
        adapt.a_hat = clamp(v0 * v0 / (2.0 * d), HALT_DECEL_MIN, HALT_DECEL_MAX * p.a_halt)
