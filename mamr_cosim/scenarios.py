"""The paper's experiments as named scenarios, and poses given on the command line."""

import math
from dataclasses import dataclass

from .errors import ConfigError


@dataclass(frozen=True)
class ScenarioRun:
    """One manoeuvre: start pose and waypoints (metres, degrees; direction +1, -1 or 0 = auto)."""

    name: str
    start: tuple
    waypoints: tuple

    @property
    def target(self):
        """The final waypoint (x, y, deg)."""
        return self.waypoints[-1][:3]

    def waypoint_string(self):
        """The SmcController ``waypoints`` parameter for this run."""
        names = {0: "", 1: ",fwd", -1: ",back"}
        return ";".join(f"{x:.17g},{y:.17g},{d:.17g}{names[w[3] if len(w) > 3 else 0]}"
                        for w in self.waypoints for x, y, d in [w[:3]])


@dataclass(frozen=True)
class Scenario:
    """A named set of runs, as in one of the paper's figures."""

    name: str
    title: str
    runs: tuple


def _run(name, start, *waypoints):
    return ScenarioRun(name, tuple(float(v) for v in start),
                       tuple(tuple(float(v) for v in w[:3]) + (int(w[3]) if len(w) > 3 else 0,)
                             for w in waypoints))


SCENARIOS = {s.name: s for s in (
    Scenario("exp1", "park A -> B: C0=[0,1,30] to Cf=[2,0,0] (paper Figs. 9-10)",
             (_run("exp1", (0, 1, 30), (2, 0, 0)),)),
    Scenario("exp2", "initial heading set: C0=[0,1,theta0], theta0 in {30,0,-60}, to Cf=[2,0,0] (Fig. 11)",
             tuple(_run(f"exp2_theta0_{d}", (0, 1, d), (2, 0, 0)) for d in (30, 0, -60))),
    Scenario("exp3", "arbitrary target: C0=[0,0,-50] to Cf=[2,1,0] (Fig. 12)",
             (_run("exp3", (0, 0, -50), (2, 1, 0)),)),
    Scenario("exp4", "final heading set: C0=[0,0,-50] to Cf=[2,1,theta_f], theta_f in {0,45,75} (Fig. 12b)",
             tuple(_run(f"exp4_thetaf_{d}", (0, 0, -50), (2, 1, d)) for d in (0, 45, 75))),
    Scenario("exp5", "three-point parking: A=[0,1,30] via B=[2,0,0] (forward) to C=[0,0,0] (backward) "
                     "(Figs. 13-14)",
             (_run("exp5", (0, 1, 30), (2, 0, 0, 1), (0, 0, 0, -1)),)),
)}
DEFAULT_SCENARIO = "exp1"


def parse_pose(text, option="pose"):
    """Parse ``"x,y,deg"`` (metres, degrees) into a tuple of floats."""
    parts = str(text).replace(" ", "").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{option} '{text}' must be x,y,deg (metres, metres, degrees), e.g. 0,1,30")
    return values


#: the direction word of a waypoint -> the controller's direction (+1 forward, -1 backward)
DIRECTIONS = {"fwd": 1, "back": -1}


def parse_waypoint(text, option="waypoint"):
    """Parse ``"x,y,deg[,fwd|back]"`` into ``(x, y, deg, direction)`` (0: the controller chooses)."""
    parts = str(text).replace(" ", "").split(",")
    direction = 0
    if len(parts) == 4 and parts[3] in DIRECTIONS:
        direction = DIRECTIONS[parts.pop()]
    elif len(parts) == 4:
        raise ConfigError(f"{option} '{text}': the fourth entry must be {' or '.join(DIRECTIONS)} "
                          f"(got '{parts[3]}')")
    try:
        return parse_pose(",".join(parts), option) + (direction,)
    except ConfigError:
        raise ConfigError(f"{option} '{text}' must be x,y,deg[,fwd|back] (metres, metres, degrees), "
                          "e.g. 2,0,0,fwd") from None


def get_scenario(name):
    """A scenario by name, or a ConfigError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ConfigError(f"unknown scenario '{name}'; known: {', '.join(SCENARIOS)}") from None


def custom_run(base, start=None, target=None, via=()):
    """A run from ``base`` (a ScenarioRun) with the start, target or via points replaced."""
    start = parse_pose(start, "--start") if start is not None else base.start
    final = parse_waypoint(target, "--target") if target is not None else base.waypoints[-1]
    middle = tuple(parse_waypoint(v, "--via") for v in via) if via else base.waypoints[:-1]
    return ScenarioRun("custom", start, middle + (final,))
