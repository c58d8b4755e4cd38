# Types for the optional compiled build of monitor_stall.py (Cython reads this beside the .py;
# the pure-Python build ignores it): the stall rule as an extension type.

from .monitor_verdict cimport Verdict
from .params cimport MonitorFields

cdef class StallRule:
    cdef public MonitorFields params
    cdef public object since, stall, run_pattern, text
    cdef public set patterns, moved
    cdef public double run_start

    cpdef observe(self, t, obs)
    cpdef update(self, t, stall, Verdict verdict)
