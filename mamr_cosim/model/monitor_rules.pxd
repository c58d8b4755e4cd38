# Types for the optional compiled build of monitor_rules.py (Cython reads this beside the .py;
# the pure-Python build ignores it): an Observation is an extension type of C doubles and flags.

cimport cython
from .monitor_windows cimport CommandWindow

cdef class Observation:
    cdef public object p, pattern, patterns, mean
    cdef public CommandWindow commands
    cdef public double lo, hi, small, on, sign, t, t0, u, om, u0, om0, v1, v2, a, along
    cdef public bint pushing, idle, quiet, at_rest, moving, straight, spinning

    @cython.locals(b=double, om=double, om0=double, v1=double, v2=double, a=double)
    cpdef Observation see(self, double t, double u, double omega, double t0, double u0, double omega0)
