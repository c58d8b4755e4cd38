"""A logged run's commands replayed through the plant: segment by segment in the model, or through a unit."""

import math

from ..model import Plant
from ..model.params import POSE


def wrap(a):
    """An angle (or angle difference) wrapped to [-pi, pi) [rad].

    Parameters
    ----------
    a : float

    Returns
    -------
    float
    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _hold_stuck_wheels(plant, b):
    """Put the velocity on the constraint of the wheels the plant holds stuck.

    A segment's free velocity that violated it would break a stuck wheel loose in the
    first substep (an event the data did not show): a stuck wheel's contact is at rest.
    """
    if plant.stuck_left and plant.stuck_right:
        plant.u = plant.omega = 0.0
    elif plant.stuck_left:
        plant.u = b * plant.omega
    elif plant.stuck_right:
        plant.u = -b * plant.omega


def simulate_segment(run, params, state, a, c, hidden=None, carry=False):
    """Poses of samples ``a`` .. ``c - 1`` simulated from ``state`` at sample ``a``.

    Parameters
    ----------
    run : LoggedRun
        Commands and sample times.
    params : PlantParams
        The plant.
    state : sequence of float
        (x, y, theta, u, omega) at sample ``a``.
    a, c : int
        First sample and one past the last.
    hidden : tuple, optional
        A ``Plant.get_state()`` to start from (which wheels stick, and any other internal
        state of the model); its pose and velocity are replaced by ``state``.  Default:
        at rest, no wheel stuck.
    carry : bool, optional
        Also simulate on to sample ``c`` and return the plant's state there.

    Returns
    -------
    list of tuple, or (list of tuple, tuple)
        (x, y, theta) per sample; with ``carry`` also ``Plant.get_state()`` at sample ``c``
        (None when ``c`` is past the end of the run).
    """
    plant = Plant(params)
    if hidden is not None:
        plant.set_state(hidden)
    plant.x, plant.y, plant.theta = float(state[0]), float(state[1]), float(state[2])
    plant.u, plant.omega = float(state[3]), float(state[4])
    if hidden is None and a == 0:
        # a run starts at rest; a brake on at the start holds its wheel
        plant.stuck_left, plant.stuck_right = bool(run.brake_1[0]), bool(run.brake_2[0])
    _hold_stuck_wheels(plant, params.b)
    out = [(plant.x, plant.y, plant.theta)]
    t, F, b1, b2, at = run.t, run.F_d, run.brake_1, run.brake_2, run.sample_at
    i = at[a]
    step = plant.step
    end = min(c + 1, len(at)) if carry else c
    for s in range(a + 1, end):
        target = at[s]
        while i < target:
            step(F[i], b1[i], b2[i], t[i + 1] - t[i])
            i += 1
        if s < c:
            out.append((plant.x, plant.y, plant.theta))
    if carry:
        return out, (plant.get_state() if c < len(at) else None)
    return out


def simulate_free(run, params):
    """The whole run simulated from its first measured pose at rest (no restarts).

    Parameters
    ----------
    run : LoggedRun
    params : PlantParams

    Returns
    -------
    list of tuple
        (x, y, theta) per sample.
    """
    x, y, th = run.pose[0]
    return simulate_segment(run, params, (x, y, th, 0.0, 0.0), 0, len(run.pose))


def replay(run, unit, parameters=None):
    """Drive a plant unit (an FMU, the model) with a run's logged commands; poses at its samples.

    The unit starts at the run's first measured pose, at rest, and steps over each
    interval of constant command (variable steps on a device-timed run).

    Parameters
    ----------
    run : LoggedRun
    unit : Unit
        With inputs ``F_d``, ``brake_1``, ``brake_2`` and outputs ``x``, ``y``, ``theta``
        (:class:`~mamr_cosim.cosim.fmi.FmuUnit` of MamrPlant.fmu,
        :class:`~mamr_cosim.cosim.units.ModelPlantUnit`).
    parameters : dict, optional
        Plant parameters to start the unit with.

    Returns
    -------
    list of tuple
        (x, y, theta) per sample.
    """
    x0, y0, th0 = run.pose[0]
    unit.start(run.t[0], {**(parameters or {}), **dict(zip(POSE.names, (x0, y0, th0), strict=True))})
    try:
        unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
        out = [tuple(unit.get_outputs())]
        i = run.sample_at[0]
        for target in run.sample_at[1:]:
            while i < target:
                unit.set_inputs([run.F_d[i], int(run.brake_1[i]), int(run.brake_2[i])])
                unit.do_step(run.t[i], run.t[i + 1] - run.t[i])
                i += 1
            out.append(tuple(unit.get_outputs()))
    finally:
        unit.stop()
    return out


def pose_rms(run, sim):
    """(position RMS [m], heading RMS [rad]) of simulated against measured poses.

    Parameters
    ----------
    run : LoggedRun
    sim : sequence of (x, y, theta)

    Returns
    -------
    tuple of float
    """
    n = len(sim)
    ep = sum((s[0] - m[0]) ** 2 + (s[1] - m[1]) ** 2 for s, m in zip(sim, run.pose, strict=False))
    eh = sum(wrap(s[2] - m[2]) ** 2 for s, m in zip(sim, run.pose, strict=False))
    return math.sqrt(ep / n), math.sqrt(eh / n)
