# Types for the optional compiled build of monitor_rules.py (Cython reads this beside the .py;
# the pure-Python build ignores it): an Observation is an extension type of C doubles and flags.

cimport cython
from .monitor_windows cimport CommandWindow
from .params cimport MonitorFields

cdef class Observation:
    cdef public MonitorFields p
    cdef public object pattern, patterns, mean
    cdef public CommandWindow commands
    cdef public double lo, hi, small, on, sign, t, t0, u, om, u0, om0, v1, v2, a, along
    cdef public bint pushing, idle, quiet, at_rest, moving, straight, spinning

    @cython.locals(b=double, om=double, om0=double, v1=double, v2=double, a=double)
    cpdef Observation see(self, double t, double u, double omega, double t0, double u0, double omega0)


# The rules as extension types reading the observation's C fields.
cdef class Rule:
    cdef public MonitorFields params
    cpdef check(self, Observation obs, dict found)

cdef class IdleOneBrake(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class DrivenOneBrake(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class BothBrakesOn(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class BothBrakesOff(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class StallEvidence(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class AgainstTheMotion(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class UncommandedAcceleration(Rule):
    cpdef check(self, Observation obs, dict found)

cdef class LostDrive(Rule):
    cdef public object cruise
    cpdef check(self, Observation obs, dict found)
    cpdef recent_force(self, Observation obs)
    cpdef lost(self, Observation obs)

cpdef against(MonitorFields p, Observation obs)
