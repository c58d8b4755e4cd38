"""Is the robot at rest when the controller says it stopped? (issue 20: a stop reason before rest)

Runs manoeuvres in-process (:func:`mamr_cosim.envelope.manoeuvre_system`, the model plant,
controller and motion-capture sensor, as ``sweep --units model``) with pose noise of 1 mm /
0.3 deg at communication steps of 5, 10, 20 and 50 ms, and checks the TRUE plant velocity
at every stop event:

* the step at which a ``stop_reason`` is first published (the run ends there), and
* each step at which the phase output becomes ``PARKED`` (every waypoint, the last one
  ends the run).

A stop event is a violation when the plant's ``|u| >= 1 mm/s`` or ``|omega| >= 0.01 rad/s``
at the time ``t_k`` whose (measured) pose the controller acted on.

Manoeuvres: draws of the robustness envelope (examples/robustness.toml: mass, friction per
wheel, brake delays, gains +-25 %, latency up to 20 ms; the noise set to its top) with
starts up to 4 m away, plus deliberately hard cases: multi-waypoint legs (a PARKED per
waypoint), turns in place, robots too heavy for the drive ("drive too weak"), slippery
pivots, a drive that fails mid-manoeuvre ("drive fault"), the rig's motor and frame drops.

    python benchmarks/rest_at_stop.py [--n 760] [--workers 2] [--quick]

Prints one line per violation and the totals: events, violations, largest |u| and |omega|
at a stop event.
"""

import argparse
import math
import random
import sys
from multiprocessing import Pool
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mamr_cosim.cosim.execution import Observer  # noqa: E402
from mamr_cosim.envelope import GAINS, Manoeuvre, manoeuvre_system  # noqa: E402
from mamr_cosim.model import ControllerParams  # noqa: E402
from mamr_cosim.model.phases import Phase  # noqa: E402
from mamr_cosim.runner import run_scenario  # noqa: E402

#: the true robot moves above these at a stop event: a violation
U_MOVING = 1e-3          # m/s
OMEGA_MOVING = 0.01      # rad/s
#: the issue's noise: 1 mm each axis, 0.3 deg
NOISE_XY = 1e-3
NOISE_THETA = math.radians(0.3)
STEPS = (0.005, 0.01, 0.02, 0.05)
#: the rig's plant (params/rig.toml) for the cases that use it
RIG = {"F_max": 15.0, "F_deadzone": 1.5, "v_noload": 1.5, "tau_motor": 0.01, "brake_delay_on": 0.025,
       "brake_delay_off": 0.015, "mu_k_1": 0.7, "mu_s_1": 0.9, "mu_k_2": 0.63, "mu_s_2": 0.81,
       "c_roll": 0.015}


class StopEvents(Observer):
    """Records the plant's true ``u``, ``omega`` at each stop event; ends the run like the sweep.

    Row ``k + 1`` of the execution holds the controller's outputs computed at ``t_k`` and the
    plant's state at ``t_{k+1}``: an event seen in row ``k + 1`` is judged on the plant's
    values of row ``k``.
    """

    def __init__(self):
        self.events = []           # (kind, t, |u|, |omega|)
        self._phase = None

    def started(self, execution):
        """Find the columns; take the first row's plant velocity."""
        cols = execution.columns
        self._ip = [cols.index(f"plant.{n}") - 1 for n in ("u", "omega")]
        self._ic = [cols.index(f"controller.{n}") - 1 for n in ("phase", "parked", "stop_reason")]
        self._state = [execution.values[i] for i in self._ip]

    def stepped(self, execution):
        """Record an event of this step; stop at a stop reason or parked."""
        t = (execution.step_index - 1) * execution.step
        u, om = self._state
        phase, parked, reason = (execution.values[i] for i in self._ic)
        phase = int(phase)
        if phase == Phase.PARKED and self._phase != Phase.PARKED:
            self.events.append(("parked", t, abs(u), abs(om)))
        self._phase = phase
        if int(reason or 0):
            self.events.append((f"stop_reason {int(reason)}", t, abs(u), abs(om)))
            return "stopped"
        if parked:
            return "parked"
        self._state = [execution.values[i] for i in self._ip]
        return None


def run(item):
    """One manoeuvre: ``(name, events)``."""
    name, man = item
    system, scen = manoeuvre_system(man)
    obs = StopEvents()
    run_scenario(scen, system, observers=(obs,))
    return name, obs.events


def _noisy(rng, **kw):
    kw.setdefault("noise_xy", NOISE_XY)
    kw.setdefault("noise_theta", NOISE_THETA)
    kw.setdefault("latency", rng.uniform(0.0, 0.02))
    kw.setdefault("seed", rng.randrange(1 << 30))
    return Manoeuvre(**kw)


def envelope(n, seed, radius=4.0):
    """Draws of the robustness envelope at the top noise, steps cycling through STEPS."""
    rng = random.Random(seed)
    base = ControllerParams()
    out = []
    for i in range(n):
        plant = {"m": rng.uniform(2.0, 6.0)}
        for k in (1, 2):
            mk = rng.uniform(0.2, 1.0)
            plant[f"mu_k_{k}"], plant[f"mu_s_{k}"] = mk, mk * rng.uniform(1.0, 1.3)
        plant["brake_delay_on"] = rng.uniform(0.0, 0.03)
        plant["brake_delay_off"] = rng.uniform(0.0, 0.03)
        ctrl = {g: getattr(base, g) * rng.uniform(0.75, 1.25) for g in GAINS}
        r = radius * math.sqrt(rng.random())
        b = rng.uniform(-math.pi, math.pi)
        start = (r * math.cos(b), r * math.sin(b), rng.uniform(-180.0, 180.0))
        target = (0.0, 0.0, rng.uniform(-180.0, 180.0), 0)
        out.append((f"env{i}", _noisy(rng, start=start, waypoints=(target,), plant=plant, controller=ctrl,
                                      step=STEPS[i % len(STEPS)], stop_time=60.0)))
    return out


def hard(seed, reps=3):
    """The deliberately hard cases, each at every step of STEPS, ``reps`` noise seeds."""
    rng = random.Random(seed)
    cases = {
        "exp5 A-B-C": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 1), (0.0, 0.0, 0.0, -1))),
        "square": dict(start=(0.0, 0.0, 0.0), waypoints=((1.0, 0.0, 90.0, 0), (1.0, 1.0, 180.0, 0),
                                                          (0.0, 1.0, -90.0, 0), (0.0, 0.0, 0.0, 0))),
        "zigzag": dict(start=(0.0, 0.0, 0.0), waypoints=((1.0, 0.5, 0.0, 0), (2.0, 0.0, 0.0, 0),
                                                          (3.0, 0.5, 0.0, 0))),
        "turn 180": dict(start=(0.0, 0.0, 0.0), waypoints=((0.0, 0.0, 180.0, 0),)),
        "turn 90 offset": dict(start=(0.0, 0.0, 0.0), waypoints=((0.03, 0.02, 90.0, 0),)),
        "near target": dict(start=(1.9, 0.05, 10.0), waypoints=((2.0, 0.0, 0.0, 0),)),
        "heavy, high friction": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                     plant={"m": 6.0, "mu_k": 1.0, "mu_s": 1.3}),
        "slippery": dict(start=(0.0, 1.0, 120.0), waypoints=((2.0, 0.0, -90.0, 0),),
                         plant={"mu_k": 0.2, "mu_s": 0.25}),
        "light, weak brakes": dict(start=(0.0, 0.0, 0.0), waypoints=((1.5, 1.0, 180.0, 0),),
                                   plant={"m": 2.0, "mu_k": 0.2, "mu_s": 0.22}),
        "drive off at 3 s": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                 plant={"fault": "drive_off", "fault_time": 3.0}),
        "drive off at 6 s": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                 plant={"fault": "drive_off", "fault_time": 6.0}),
        "drive stuck at 4 s": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                   plant={"fault": "drive_stuck", "fault_time": 4.0}),
        "brake 2 off at 2 s": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                   plant={"fault": "brake_2_off", "fault_time": 2.0}),
        "brake 1 on at 2 s": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),),
                                  plant={"fault": "brake_1_on", "fault_time": 2.0}),
        "rig exp1": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 0),), plant=dict(RIG)),
        "rig exp5": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 0.0, 1), (0.0, 0.0, 0.0, -1)),
                         plant=dict(RIG)),
        "delays 30 ms": dict(start=(0.0, 1.0, 30.0), waypoints=((2.0, 0.0, 45.0, 0),),
                             plant={"brake_delay_on": 0.03, "brake_delay_off": 0.03}),
    }
    out = []
    for name, kw in cases.items():
        for h in STEPS:
            for r in range(reps):
                out.append((f"{name} h={1e3 * h:.0f}ms #{r}", _noisy(rng, step=h, stop_time=60.0, **kw)))
    return out


def main(argv=None):
    """Run the manoeuvres, print the violations and the totals; exit 1 on a violation."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=760, help="envelope draws (default 760)")
    ap.add_argument("--reps", type=int, default=3, help="noise seeds per hard case and step (default 3)")
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="40 draws and one seed per hard case")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.reps = 40, 1
    items = hard(args.seed, args.reps) + envelope(args.n, args.seed)
    with Pool(args.workers) as pool:
        results = pool.map(run, items, chunksize=1)
    n = bad = 0
    kinds = {}
    u_max = om_max = 0.0
    for name, events in results:
        for kind, t, u, om in events:
            n += 1
            kinds[kind] = kinds.get(kind, 0) + 1
            u_max, om_max = max(u_max, u), max(om_max, om)
            if u >= U_MOVING or om >= OMEGA_MOVING:
                bad += 1
                print(f"VIOLATION {name}: {kind} at t={t:.3f} s with |u|={1e3 * u:.2f} mm/s "
                      f"|omega|={om:.4f} rad/s", flush=True)
    counts = ", ".join(f"{k}: {v}" for k, v in sorted(kinds.items()))
    print(f"manoeuvres {len(items)}, stop events {n} ({counts})")
    print(f"violations {bad} (|u| >= {1e3 * U_MOVING:.0f} mm/s or |omega| >= {OMEGA_MOVING} rad/s); "
          f"largest at a stop event |u| = {1e3 * u_max:.2f} mm/s, |omega| = {om_max:.4f} rad/s")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
