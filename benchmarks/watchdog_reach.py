"""How far the robot moves when the host goes silent, as a function of the device watchdog.

For every communication step of the paper's first experiment (model plant and controller,
h = 10 ms) the host is assumed to stop there: the device holds the last command for the
watchdog timeout W, then enters its fail-safe (motor off, both brakes on) and the robot
slides to rest.  Printed: the robot's top speed, and for each W the largest and the median
distance from where the host stopped to where the robot comes to rest.  This is the
reasoning behind the protocol's default watchdog (docs/protocol.md, Fail-safe).

    python benchmarks/watchdog_reach.py
"""

import math
import statistics

from mamr_cosim.model import ControllerParams, Plant, PlantParams, SmcController
from mamr_cosim.scenarios import SCENARIOS

H = 0.01
WATCHDOGS = (0.0, 0.03, 0.1, 0.15, 0.2, 0.3, 0.5)


def trajectory():
    run = SCENARIOS["exp1"].runs[0]
    x0, y0, d0 = run.start
    plant = Plant(PlantParams(), x0, y0, math.radians(d0))
    wps = [(x, y, math.radians(d), direction) for x, y, d, direction in run.waypoints]
    ctrl = SmcController(ControllerParams(), wps)
    states = []
    for k in range(int(40 / H)):
        cmd = ctrl.update(k * H, plant.x, plant.y, plant.theta, H)
        states.append((plant.get_state(), cmd))
        plant.step(*cmd, H)
        if ctrl.parked:
            break
    return states


def reach(state, cmd, watchdog):
    p = Plant(PlantParams())
    p.set_state(state)
    x, y = p.x, p.y
    if watchdog > 0:
        p.step(*cmd, watchdog)
    for _ in range(300):                       # safe state for up to 3 s
        p.step(0.0, True, True, H)
        if abs(p.u) < 1e-4 and abs(p.omega) < 1e-3:
            break
    return math.hypot(p.x - x, p.y - y)


def main():
    states = trajectory()
    vmax = max(abs(s[3]) for s, _ in states)
    print(f"exp1: {len(states)} steps, top speed {vmax:.3f} m/s")
    for w in WATCHDOGS:
        d = [reach(s, c, w) for s, c in states]
        print(f"watchdog {1e3 * w:5.0f} ms: distance to rest max {1e3 * max(d):6.1f} mm, "
              f"median {1e3 * statistics.median(d):5.1f} mm")


if __name__ == "__main__":
    main()
