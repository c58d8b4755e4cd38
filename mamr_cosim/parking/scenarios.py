"""The paper's experiments as named scenarios: sets of :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre`."""

from dataclasses import dataclass

from ..errors import ConfigError
from .manoeuvre import Manoeuvre

__all__ = ["DEFAULT_SCENARIO", "SCENARIOS", "Scenario", "get_scenario"]


@dataclass(frozen=True)
class Scenario:
    """A named set of runs, as in one of the paper's figures."""

    name: str
    title: str
    runs: tuple


def _run(name, start, *waypoints):
    return Manoeuvre(name, tuple(float(v) for v in start),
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


def get_scenario(name):
    """A scenario by name, or a ConfigError suggesting the nearest name and listing the known ones.

    The list names ``identify`` too (the identification schedule, run by ``mamr-cosim run
    identify`` or ``mamr-cosim identify``, not a scenario of this table).
    """
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        import difflib

        from ..model.schedule import SCHEDULES

        known = [*SCENARIOS, *SCHEDULES]
        close = difflib.get_close_matches(str(name), known, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(f"unknown scenario '{name}'{hint}; known: {', '.join(known)}") from None
