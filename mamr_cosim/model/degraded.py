"""What the controller does once its fault monitor has named an actuator fault (issue 14).

docs/faults.md gives the strategies and why:

* a drive fault (``drive_off``, ``drive_stuck``): both brakes on, no force, until the
  robot is at rest; then ``stop_reason`` "drive fault" and the run ends
  (``stopped_by: drive fault``).
* one brake off (``brake_1_off``, ``brake_2_off``): halt, plan the leg again, pivot only
  on the remaining brake (a forward pivot on it turns one way, a backward pivot the
  other), and slide with both brakes off where the sliding law would call on the dead one.
"""

from .params import Fault

#: faults after which the robot can only be braked to a stop
DRIVE_FAULTS = (int(Fault.DRIVE_OFF), int(Fault.DRIVE_STUCK))
#: faults that leave one working brake
BRAKE_OFF_FAULTS = (int(Fault.BRAKE_1_OFF), int(Fault.BRAKE_2_OFF))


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
    return fault != Fault.BRAKE_1_OFF, fault != Fault.BRAKE_2_OFF


def at_rest(monitor):
    """Whether the monitor's least-squares rate estimates say the robot stands still.

    Parameters
    ----------
    monitor : FaultMonitor
        Its estimates ``u``, ``omega`` average the motion-capture noise over a window.

    Returns
    -------
    bool
        ``|u|`` and ``|b omega|`` both below the monitor's ``v_rest``.
    """
    p = monitor.params
    return monitor.estimate_ready and abs(monitor.u) < p.v_rest and abs(p.b * monitor.omega) < p.v_rest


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
        ``K2``, ``v_stop``, ``v_coast``, ``rate_tol``, ``b``.

    Returns
    -------
    tuple
        ``(F_d demand, brake_left, brake_right)`` (0 N at rest).
    """
    ok_1, ok_2 = usable_brakes(fault)
    hold = abs(u) < params.v_coast or abs(params.b * omega) > 0.5 * abs(u)
    F = 0.0 if abs(u) < params.v_stop else -params.K2 * u
    return F, hold and ok_1, hold and ok_2
