"""What the controller does once its fault monitor has named an actuator fault (issue 14).

docs/faults.md gives the strategies and why:

* a drive fault (``drive_off``, ``drive_stuck``): both brakes on, no force, until the
  robot is at rest; then ``stop_reason`` "drive fault" and the run ends
  (``stopped_by: drive fault``).
* one brake off (``brake_1_off``, ``brake_2_off``): halt, plan the leg again, pivot only
  on the remaining brake (a forward pivot on it turns one way, a backward pivot the
  other), and slide with both brakes off where the sliding law would call on the dead one.
"""

import dataclasses
import math

from .params import CONTROLLER, Fault

#: faults after which the robot can only be braked to a stop
DRIVE_FAULTS = (int(Fault.DRIVE_OFF), int(Fault.DRIVE_STUCK))
#: faults that leave one working brake
BRAKE_OFF_FAULTS = (int(Fault.BRAKE_1_OFF), int(Fault.BRAKE_2_OFF))
#: faults that leave one brake engaged for good (docs/faults.md, "A brake stuck on")
BRAKE_ON_FAULTS = (int(Fault.BRAKE_1_ON), int(Fault.BRAKE_2_ON))


def usable_brakes(fault):
    """``(Brake 1, Brake 2)``: whether each brake may be called on with the fault ``fault``.

    Parameters
    ----------
    fault : int
        A :class:`~mamr_cosim.model.params.Fault` code.

    Returns
    -------
    tuple of bool
    """
    return fault != BRAKE_OFF_FAULTS[0], fault != BRAKE_OFF_FAULTS[1]


def usable(fault, side):
    """Whether the brake on ``side`` (+1 left = Brake 1, -1 right = Brake 2) can act alone.

    A dead brake cannot; with a brake stuck on only that one can (the other's wheel is
    never the only one held: a pivot is about the stuck wheel).
    """
    if fault in BRAKE_ON_FAULTS:
        return (side > 0.0) == (fault == BRAKE_ON_FAULTS[0])
    return usable_brakes(fault)[0 if side > 0.0 else 1]


#: below this speed the good brake holds in a one-brake halt (faster, the drive alone brakes
#: a straight roll: the brake would yaw the robot) [m/s]
HOLD_SPEED = 0.03
#: ... and once the robot turns: the wheels' speed from the yaw (b omega) above this fraction of u
TURNING = 0.5


def one_brake_halt(fault, u, omega, params):
    """The halt (both brakes on, no force, in the healthy robot) with one brake dead.

    A braked wheel at rest is a frictionless pivot: one brake alone cannot stop the robot
    turning about it, and on a straight slide it yaws the robot toward itself.  So the drive
    brakes instead, ``F = -K2 u``; both brakes stay off while the robot rolls straight
    (it then stops straight, at up to ``F_max / m``), and the good brake comes on once it
    turns or is slow, so that the drive's force stops the pivot and the brake holds at rest.

    Parameters
    ----------
    fault : int
        ``brake_1_off`` or ``brake_2_off``.
    u, omega : float
        Estimated forward speed [m/s] and yaw rate [rad/s].
    params : ControllerParams
        ``K2``, ``v_stop``, ``b``.

    Returns
    -------
    tuple
        ``(F_d demand, brake_left, brake_right)`` (0 N at rest).
    """
    ok_1, ok_2 = usable_brakes(fault)
    hold = abs(u) < HOLD_SPEED or abs(params.b * omega) > TURNING * abs(u)
    F = 0.0 if abs(u) < params.v_stop else -params.K2 * u
    return F, hold and ok_1, hold and ok_2


#: a pivot on one brake ends below this yaw rate (the monitor's estimate) [rad/s]
ONE_BRAKE_REST_RATE = 0.01

#: with one brake the approach on S2 takes more corrections (each halt on one brake turns the
#: robot a little): more attempts and re-plans before "no progress", and 1.5 deg accepted
ONE_BRAKE_LIMITS = CONTROLLER.values(max_attempts=3.0, max_replans=2.0)
ONE_BRAKE_HEADING_TOL = math.radians(1.5)


def degraded_params(fault, params):
    """The controller's parameters with the fault ``fault`` concluded.

    Parameters
    ----------
    fault : int
        A :class:`~mamr_cosim.model.params.Fault` code.
    params : ControllerParams
        The nominal parameters.

    Returns
    -------
    ControllerParams
        ``params`` itself unless a brake is dead; then the limits of :data:`ONE_BRAKE_LIMITS`
        scaled and ``park_heading_tol`` at least :data:`ONE_BRAKE_HEADING_TOL`.
    """
    if fault not in BRAKE_OFF_FAULTS:
        return params
    changes = {k: getattr(params, k) * f for k, f in ONE_BRAKE_LIMITS.items()}
    changes[CONTROLLER.park_heading_tol.name] = max(params.park_heading_tol, ONE_BRAKE_HEADING_TOL)
    return dataclasses.replace(params, **changes)
