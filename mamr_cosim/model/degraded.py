"""What the controller does once its fault monitor has named an actuator fault (issue 14).

docs/faults.md gives the strategies and why:

* a drive fault (``drive_off``, ``drive_stuck``): both brakes on, no force, until the
  robot is at rest; then ``stop_reason`` "drive fault" and the run ends
  (``stopped_by: drive fault``).
"""

from .params import Fault

#: faults after which the robot can only be braked to a stop
DRIVE_FAULTS = (int(Fault.DRIVE_OFF), int(Fault.DRIVE_STUCK))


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
