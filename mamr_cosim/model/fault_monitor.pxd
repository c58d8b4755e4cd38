# Types for the optional compiled build of fault_monitor.py (Cython reads this beside the .py;
# the pure-Python build ignores it): the monitor's windows are called as C methods.

cimport cython
from .monitor_windows cimport CommandWindow, PoseWindow, RateHistory
from .monitor_rules cimport Observation, Rule
from .monitor_stall cimport StallRule
from .monitor_verdict cimport Persistence, Verdict
from .params cimport MonitorFields

cdef class FaultMonitor:
    cdef public MonitorFields params
    cdef public double u, omega
    cdef public bint estimate_ready
    cdef object _lost, _table, _last_pose
    cdef Verdict _verdict
    cdef Persistence _persistence
    cdef StallRule _stall
    cdef double _new_since
    cdef CommandWindow _commands
    cdef PoseWindow _poses
    cdef RateHistory _rates

    cpdef update(self, double t, double x, double y, double theta, double F_d, bint brake_1, bint brake_2)
    @cython.locals(obs=Observation, rule=Rule)
    cdef _judge(self, double t)
