"""In-process evaluation of the controller over its operating envelope.

One manoeuvre is a system of in-process model units (plant ``"model"``, controller
``"model"`` and, when it has latency, noise or a frame rate, the model motion-capture
sensor between them) run by :func:`mamr_cosim.parking.run.execute`, the one run function
of every run (issue 9): Gauss-Seidel at the communication step, sensor then controller
then plant.  The effects the ideal plant lacks are the plant's and the sensor's own
parameters: brake engage/release delays (``brake_delay_on`` / ``brake_delay_off``),
latency and seeded pose noise (:class:`~mamr_cosim.model.sensor.MocapSensor`).

:func:`simulate` runs one manoeuvre and returns its outcome (final error, time to park,
largest speed, largest distance from the start-target line, why it stopped), tracked by
an observer of the execution; :func:`sample_envelope` draws a seeded Monte Carlo sample
of the envelope of issue 12; :func:`sensitivity` measures how far a +-0.1 % change of
one parameter moves a path.  ``python -m mamr_cosim.envelope`` prints the numbers (see
docs/controller.md).
"""

import math
import random
from dataclasses import dataclass, field

from .cosim.manipulators import Manipulator
from .defaults import STEP, STOP_TIME
from .model import ControllerParams, PlantParams, wrap_angle
from .model.controller import STOP_REASONS, Phase
from .model.params import CONTROLLER, PLANT, SENSOR

# the friction pairs sample_envelope draws: one per wheel, or the common pair
_FRICTION_DRAWS = {True: ((PLANT.mu_k_1, PLANT.mu_s_1), (PLANT.mu_k_2, PLANT.mu_s_2)),
                   False: ((PLANT.mu_k, PLANT.mu_s),)}


@dataclass
class EnvelopeCase:
    """One case of the envelope: a manoeuvre (start, waypoints) and its robot, gains and non-idealities.

    The task itself is :attr:`manoeuvre`, the one
    :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre`; the rest describes the system it runs on.

    Parameters
    ----------
    start : tuple
        Start pose (x [m], y [m], heading [deg]).
    waypoints : tuple
        ``(x, y, deg, direction)`` per waypoint (direction +1, -1 or 0 = auto).
    plant : dict
        :class:`~mamr_cosim.model.PlantParams` fields to change.
    controller : dict
        :class:`~mamr_cosim.model.ControllerParams` fields to change.
    step : float
        Communication step [s].
    stop_time : float
        Simulated-time limit [s].
    brake_delay_on, brake_delay_off : float
        Time from a brake command to the brake gripping (releasing) [s]: the plant's
        parameters of these names unless ``plant`` sets them.
    latency : float
        Age of the pose the controller receives [s] (the model MocapSensor).
    noise_xy, noise_theta : float
        Standard deviation of the pose noise [m], [rad].
    seed : int
        Seed of the noise.
    frame_rate : float
        Frame rate of the sensor [Hz]; 0 = no sensor unless latency or noise is set (then the
        sensor's default).
    """

    start: tuple = (0.0, 1.0, 30.0)
    waypoints: tuple = ((2.0, 0.0, 0.0, 0),)
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    step: float = STEP
    stop_time: float = STOP_TIME
    brake_delay_on: float = 0.0
    brake_delay_off: float = 0.0
    latency: float = 0.0
    noise_xy: float = 0.0
    noise_theta: float = 0.0
    seed: int = 0
    frame_rate: float = 0.0

    @property
    def manoeuvre(self):
        """The task: a :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre` named ``"envelope"``."""
        from .parking.manoeuvre import Manoeuvre as Task

        return Task.of(self.start, *self.waypoints, name="envelope")


#: the name the envelope case had before the manoeuvre was one description (kept for importers)
Manoeuvre = EnvelopeCase


def _segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    s = 0.0 if L2 == 0.0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / L2))
    return math.hypot(px - ax - s * dx, py - ay - s * dy)


# the sensor parameters a Manoeuvre carries as its own fields (same names as the sensor's)
_SENSOR_FIELDS = (SENSOR.frame_rate, SENSOR.latency, SENSOR.noise_xy, SENSOR.noise_theta, SENSOR.seed)


class _EnvelopeObserver(Manipulator):
    """Tracks one manoeuvre's outcome as the execution steps it; ends the run like the controller does.

    Row ``k + 1`` of the execution holds the controller's outputs computed at ``t_k`` (from the
    pose of row ``k``) and the plant's state at ``t_{k+1}``.  So at each step this observer
    takes the plant's values of the row before (time ``t_k``) for the path, the speed and the
    distance from the start-target line, and the controller's outputs of the new row: the
    outcome is the robot's state when the controller declared it parked (or gave up with
    the robot at rest), not one communication step after.

    Parameters
    ----------
    start, target : tuple
        ``(x, y)`` of the start and of the final waypoint [m] (the line between them).
    n_steps : int
        The time limit in communication steps.
    record : bool
        Keep the path ``(t, x, y, theta)`` at every communication point.
    """

    _PLANT = ("x", "y", "theta", "u", "omega")
    _CONTROLLER = ("brake_1", "brake_2", "parked", "stop_reason", "phase")

    def __init__(self, start, target, n_steps, record=False):
        self.start, self.target = start, target
        self.n_steps = n_steps
        self.path = [] if record else None
        self.max_speed = 0.0
        self.max_line = 0.0
        self.switches = 0
        self.time_to_park = None
        self.stopped_by = "time limit"
        self.sim_time = 0.0
        self.phase = 0
        self.pose = None

    def started(self, execution):
        """Find the columns and take the first row's plant state.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        cols = execution.columns
        self._ip = [cols.index(f"plant.{n}") - 1 for n in self._PLANT]
        self._ic = [cols.index(f"controller.{n}") - 1 for n in self._CONTROLLER]
        self._prev_brakes = None
        self._state = [execution.values[i] for i in self._ip]

    def stepped(self, execution):
        """Account for the point ``t_k`` the controller has just acted on; stop where it stops.

        Parameters
        ----------
        execution : Execution
            The running execution.

        Returns
        -------
        str or None
            ``"parked"``, ``"stopped"`` (the controller's stop reason, robot at rest),
            ``"time limit"`` or None to go on.
        """
        k = execution.step_index - 1
        t = k * execution.step
        x, y, th, u, om = self._state
        if self.path is not None:
            self.path.append((t, x, y, th))
        self.max_speed = max(self.max_speed, abs(u))
        self.max_line = max(self.max_line, _segment_distance(x, y, *self.start, *self.target))
        values = execution.values
        b1, b2, parked, reason, phase = (values[i] for i in self._ic)
        brakes = (bool(b1), bool(b2))
        if self._prev_brakes is not None and brakes != self._prev_brakes:
            self.switches += 1
        self._prev_brakes = brakes
        self.phase, self.sim_time, self.pose = phase, t, (x, y, th)
        if parked:
            self.time_to_park = t
            self.stopped_by = "parked"
            return "parked"
        reason = int(reason or 0)
        if reason:      # reported once the robot is at rest (runner.ControllerStop ends the run)
            self.stopped_by = STOP_REASONS.get(reason, str(reason))
            return "stopped"
        if k == self.n_steps:
            return "time limit"
        self._state = [values[i] for i in self._ip]
        return None


def manoeuvre_system(man):
    """The :class:`~mamr_cosim.parking.system.SystemDescription` and the manoeuvre of one envelope case.

    Plant and controller are the in-process model units (``"model"``); with latency,
    noise or a frame rate the model motion-capture sensor sits between them
    (:func:`~mamr_cosim.system.with_sensor`: sensor, controller, plant in that order, the
    pose sampled at t_k).  Brake delays are the plant's ``brake_delay_on`` / ``_off``.

    Parameters
    ----------
    man : EnvelopeCase
        What to run.

    Returns
    -------
    tuple
        ``(system, run)``; the system's stop time is one step past ``man.stop_time`` (the
        controller acts at the last point too) and it has no stop condition of its own:
        :func:`simulate`'s observer ends the run.
    """
    from .parking.system import SystemDescription, with_sensor

    plant = dict(man.plant)
    for p in (PLANT.brake_delay_on, PLANT.brake_delay_off):
        plant.setdefault(p.name, getattr(man, p.name))
    h = man.step
    n_steps = int(round(man.stop_time / h))
    system = SystemDescription(units={"plant": "model", "controller": "model"},
                               parameters={"plant": plant, "controller": dict(man.controller)},
                               step=h, stop_time=(n_steps + 1) * h, stop_when=None)
    x0, y0, d0 = man.start
    if man.latency > 0.0 or man.noise_xy > 0.0 or man.noise_theta > 0.0 or man.frame_rate:
        sensor = {p.name: getattr(man, p.name) for p in _SENSOR_FIELDS}
        sensor[SENSOR.frame_rate.name] = man.frame_rate or SENSOR.frame_rate.default
        system = with_sensor(system, "model", {
            **sensor, "x_true": x0, "y_true": y0, "theta_true": math.radians(d0)})
    return system, man.manoeuvre


def simulate(man, record=False):
    """Run one :class:`EnvelopeCase` through the execution core; return its outcome as a dict.

    The manoeuvre is a :func:`manoeuvre_system` run by :func:`~mamr_cosim.parking.run.execute`
    (the one run function) with an observer that tracks the speed, the distance from the
    start-target line and the brake switches, and ends the run when the controller parks or
    gives up with the robot at rest.

    Parameters
    ----------
    man : EnvelopeCase
        What to run.
    record : bool
        Also return the path ``(t, x, y, theta)`` at every communication point.

    Returns
    -------
    dict
        ``parked``, ``position_error`` [m], ``heading_error_deg``, ``time_to_park`` [s] or
        None, ``max_speed`` [m/s], ``max_line_distance`` [m] (from the segment start-final
        target), ``stopped_by`` (``parked``, ``time limit`` or the controller's stop
        reason), ``brake_switches``, ``sim_time`` and, with ``record``, ``path``.
    """
    from .parking.run import execute

    system, run = manoeuvre_system(man)
    xf, yf, degf = run.target
    obs = _EnvelopeObserver(run.start[:2], (xf, yf), int(round(man.stop_time / man.step)), record)
    execute(run, system, manipulators=(obs,))
    x, y, th = obs.pose
    out = {
        "parked": obs.time_to_park is not None,
        "position_error": math.hypot(x - xf, y - yf),
        "heading_error_deg": math.degrees(wrap_angle(th - math.radians(degf))),
        "time_to_park": obs.time_to_park,
        "max_speed": obs.max_speed,
        "max_line_distance": obs.max_line,
        "stopped_by": obs.stopped_by,
        "brake_switches": obs.switches,
        "sim_time": obs.sim_time,
        "phase": Phase(int(obs.phase)).name,
    }
    if record:
        out["path"] = obs.path
    return out


def parks(out, pos_tol=0.02, deg_tol=2.0):
    """True when an outcome is parked within ``pos_tol`` [m] and ``deg_tol`` [deg]."""
    return out["parked"] and out["position_error"] <= pos_tol and abs(out["heading_error_deg"]) <= deg_tol


#: gains the envelope varies by +-25 %
GAINS = tuple(p.name for p in (CONTROLLER.lambda1, CONTROLLER.lambda2, CONTROLLER.Kp, CONTROLLER.Kd,
                               CONTROLLER.K1, CONTROLLER.K2))


def sample_envelope(n, seed=12, stop_time=120.0, per_wheel=True):
    """A seeded Monte Carlo sample of issue 12's envelope, as a list of :class:`EnvelopeCase`.

    mu_k in [0.2, 1.0], mu_s in [mu_k, 1.3 mu_k] (per wheel when the plant has
    ``mu_k_1`` etc.), mass 2-6 kg, each gain of :data:`GAINS` within +-25 %, communication
    step 5-50 ms (whole milliseconds), brake delays up to 30 ms, latency up to 20 ms, noise
    up to 1 mm / 0.3 deg, start up to 10 m from the target in any direction and heading,
    any target heading.  ``per_wheel=False`` draws one friction pair for both wheels.
    """
    rng = random.Random(seed)
    base = ControllerParams()
    out = []
    for i in range(n):
        plant = {PLANT.m.name: rng.uniform(2.0, 6.0)}
        for k, s in _FRICTION_DRAWS[bool(per_wheel)]:
            mk = rng.uniform(0.2, 1.0)
            plant[k.name] = mk
            plant[s.name] = mk * rng.uniform(1.0, 1.3)
        ctrl = {g: getattr(base, g) * rng.uniform(0.75, 1.25) for g in GAINS}
        r = 10.0 * math.sqrt(rng.random())
        bearing = rng.uniform(-math.pi, math.pi)
        start = (r * math.cos(bearing), r * math.sin(bearing), rng.uniform(-180.0, 180.0))
        target = (0.0, 0.0, rng.uniform(-180.0, 180.0), 0)
        out.append(EnvelopeCase(
            start=start, waypoints=(target,), plant=plant, controller=ctrl,
            step=rng.randint(5, 50) / 1000.0, stop_time=stop_time,
            brake_delay_on=rng.uniform(0.0, 0.03), brake_delay_off=rng.uniform(0.0, 0.03),
            latency=rng.uniform(0.0, 0.02), noise_xy=rng.uniform(0.0, 0.001),
            noise_theta=math.radians(rng.uniform(0.0, 0.3)), seed=i))
    return out


def paper_runs():
    """The nine paper runs (mamr_cosim.scenarios) as :class:`EnvelopeCase` objects."""
    from .parking.scenarios import SCENARIOS
    return {r.name: EnvelopeCase(start=r.start, waypoints=r.waypoints)
            for s in SCENARIOS.values() for r in s.runs}


def path_distance(a, b):
    """Largest distance between two recorded paths at equal times [m] (the shorter is held)."""
    pa, pb = a["path"], b["path"]
    n = max(len(pa), len(pb))
    d = 0.0
    for i in range(n):
        _, xa, ya, _ = pa[min(i, len(pa) - 1)]
        _, xb, yb, _ = pb[min(i, len(pb) - 1)]
        d = max(d, math.hypot(xa - xb, ya - yb))
    return d


def _perturbed(man, unit, name, factor):
    import copy
    m = copy.deepcopy(man)
    if unit == "plant":
        m.plant[name] = m.plant.get(name, getattr(PlantParams(), name)) * factor
    else:
        m.controller[name] = m.controller.get(name, getattr(ControllerParams(), name)) * factor
    if unit == "plant" and name == PLANT.mu_k.name:
        m.plant.setdefault(PLANT.mu_s.name, PLANT.mu_s.default)
    return m


#: parameters the sensitivity check varies by +-0.1 %
SENSITIVITY = (("controller", g) for g in GAINS)
SENSITIVITY = tuple(SENSITIVITY) + tuple(("plant", p.name) for p in (PLANT.m, PLANT.I, PLANT.mu_k, PLANT.mu_s,
                                                                     PLANT.alpha, PLANT.b))


def sensitivity(man, params=SENSITIVITY, rel=1e-3):
    """Largest path change and time-to-park change over ``params`` each changed by +-``rel``.

    Returns
    -------
    list of (unit, name, sign, dpos [m], dtime [s])
        One row per perturbation; ``dtime`` is inf when one of the two runs did not park.
    """
    ref = simulate(man, record=True)
    rows = []
    for unit, name in params:
        for sign in (1.0, -1.0):
            m = _perturbed(man, unit, name, 1.0 + sign * rel)
            if unit == "plant" and m.plant.get(PLANT.mu_s.name, 1e9) < m.plant.get(PLANT.mu_k.name, 0.0):
                continue
            out = simulate(m, record=True)
            dt = (abs(out["time_to_park"] - ref["time_to_park"])
                  if out["parked"] and ref["parked"] else math.inf)
            rows.append((unit, name, sign, path_distance(ref, out), dt))
    return rows


def _percentiles(values, qs=(50, 90, 99, 100)):
    v = sorted(values)
    if not v:
        return {q: math.nan for q in qs}
    return {q: v[min(len(v) - 1, int(math.ceil(q / 100.0 * len(v))) - 1 if q else 0)] for q in qs}


def envelope_report(outcomes, cruise=None):
    """Parked fraction, error and time-to-park percentiles, runaways, of a list of outcomes."""
    cruise = ControllerParams().v_max if cruise is None else cruise
    ok = [o for o in outcomes if parks(o)]
    safe = [o for o in outcomes if not parks(o) and o["stopped_by"] not in ("time limit", "parked")]
    runaway = [o for o in outcomes if o["max_speed"] > cruise + 0.5]
    return {
        "n": len(outcomes),
        "parked_fraction": len(ok) / max(1, len(outcomes)),
        "stopped_safely": len(safe),
        "failed": len(outcomes) - len(ok) - len(safe),
        "runaways": len(runaway),
        "position_error_mm": _percentiles([1e3 * o["position_error"] for o in ok]),
        "heading_error_deg": _percentiles([abs(o["heading_error_deg"]) for o in ok]),
        "time_to_park_s": _percentiles([o["time_to_park"] for o in ok]),
        "max_speed": max((o["max_speed"] for o in outcomes), default=0.0),
        "max_line_distance": max((o["max_line_distance"] for o in outcomes), default=0.0),
    }


def sweep_report(rows, pos_tol=0.02, deg_tol=2.0):
    """Parked fraction and percentiles of a sweep's ``results.csv`` rows (``sweep.read_results``).

    Parameters
    ----------
    rows : list of dict
        One per manoeuvre, as :func:`mamr_cosim.sweep.read_results` gives them.
    pos_tol, deg_tol : float
        What counts as parked: the controller's ``parked`` and the final pose within
        ``pos_tol`` [m] and ``deg_tol`` [deg] of the target.

    Returns
    -------
    dict
        ``n``, ``parked_fraction`` (within the tolerances), ``stopped_safely`` (not parked,
        the controller's stop reason in ``stopped_by``), ``failed`` (neither: the time
        limit, or parked outside the tolerances), ``errors`` (a failed run),
        ``stopped_by`` (count per reason of the runs that did not park), percentiles
        50/90/99/100 of ``position_error_mm``,
        ``heading_error_deg`` and ``time_to_park_s`` over the parked runs, and
        ``max_position_error_mm`` over all runs (a runaway would show here: the sweep
        does not record the speed).
    """
    def ok(r):
        return (not r["error"] and r["parked"] and r["position_error"] <= pos_tol
                and abs(r["heading_error_deg"]) <= deg_tol)

    good = [r for r in rows if ok(r)]
    rest = [r for r in rows if not ok(r)]
    reasons = {}
    for r in rest:
        key = r["error"] and "error" or r["stopped_by"] or "?"
        reasons[key] = reasons.get(key, 0) + 1
    safe = [r for r in rest if not r["error"] and str(r["stopped_by"]).startswith("controller:")]
    errors = [r for r in rows if r["error"]]
    return {
        "n": len(rows),
        "parked_fraction": len(good) / max(1, len(rows)),
        "stopped_safely": len(safe),
        "failed": len(rest) - len(safe) - len(errors),
        "errors": len(errors),
        "stopped_by": reasons,
        "position_error_mm": _percentiles([1e3 * r["position_error"] for r in good]),
        "heading_error_deg": _percentiles([abs(r["heading_error_deg"]) for r in good]),
        "time_to_park_s": _percentiles([r["time_to_park"] for r in good]),
        "max_position_error_mm": max((1e3 * r["position_error"] for r in rows if not r["error"]),
                                     default=0.0),
    }


def main(argv=None):
    """Print the paper runs, the failure cases of issue 12 and an envelope sample."""
    import argparse
    import time
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="envelope manoeuvres (default 300)")
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--no-sensitivity", action="store_true")
    ap.add_argument("--only", choices=("paper", "cases", "envelope", "sensitivity"), default=None)
    ap.add_argument("--show-failures", action="store_true")
    ap.add_argument("--same-friction", action="store_true", help="one friction pair for both wheels")
    ap.add_argument("--sweep-results", metavar="CSV", default=None,
                    help="only report on a sweep's results.csv (parked within 2 cm and 2 deg, percentiles)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.sweep_results:
        from .sweep import read_results
        for k, v in sweep_report(read_results(args.sweep_results)).items():
            print(f"{k}: {v}")
        return
    fmt = "{:<22} parked={!s:<5} err={:7.1f} mm head={:+6.2f} deg t={:>6} vmax={:5.2f} line={:6.2f} {}"

    def show(name, o):
        tp = f"{o['time_to_park']:.2f}" if o["time_to_park"] is not None else "-"
        print(fmt.format(name, parks(o), 1e3 * o["position_error"], o["heading_error_deg"], tp,
                         o["max_speed"], o["max_line_distance"], o["stopped_by"]), flush=True)

    if args.only in (None, "paper"):
        for name, man in paper_runs().items():
            show(name, simulate(man))
    if args.only in (None, "cases"):
        for name, man in CASES.items():
            show(name, simulate(man))
    if args.only in (None, "sensitivity") and not args.no_sensitivity:
        for name, man in paper_runs().items():
            rows = sensitivity(man)
            worst = max(rows, key=lambda r: r[3])
            worst_t = max(rows, key=lambda r: r[4])
            print(f"sensitivity {name:<18} max dpos {1e3 * worst[3]:7.1f} mm ({worst[0]}.{worst[1]} "
                  f"{'+' if worst[2] > 0 else '-'})  max dt {worst_t[4]:.3f} s ({worst_t[1]})", flush=True)
    if args.only in (None, "envelope"):
        outs = []
        for i, man in enumerate(sample_envelope(args.n, args.seed, per_wheel=not args.same_friction)):
            o = simulate(man)
            outs.append(o)
            if args.show_failures and not parks(o):
                show(f"env{i}", o)
                print("   ", man)
        rep = envelope_report(outs)
        for k, v in rep.items():
            print(f"{k}: {v}")
    print(f"({time.perf_counter() - t0:.0f} s)")


#: the failure cases of issue 12, in-process
CASES = {
    "low_friction_exp1": EnvelopeCase(plant=PLANT.values(mu_k=0.2, mu_s=0.25)),
    "heavy_m6": EnvelopeCase(plant=PLANT.values(m=6.0)),
    "target_10m_ahead": EnvelopeCase(start=(0.0, 0.0, 0.0), waypoints=((10.0, 0.0, 0.0, 0),)),
    "turn_180_in_place": EnvelopeCase(start=(0.0, 0.0, 0.0), waypoints=((0.0, 0.0, 180.0, 0),)),
    "low_friction_heavy": EnvelopeCase(plant=PLANT.values(mu_k=0.2, mu_s=0.2, m=6.0)),
    "high_friction_heavy": EnvelopeCase(plant=PLANT.values(mu_k=1.0, mu_s=1.3, m=6.0)),
}


if __name__ == "__main__":
    main()
