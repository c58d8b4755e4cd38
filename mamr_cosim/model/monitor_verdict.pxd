# Types for the optional compiled build of monitor_verdict.py (Cython reads this beside the
# .py; the pure-Python build ignores it): the verdict and the persistence as extension types.

from .params cimport MonitorFields

cdef class Verdict:
    cdef public object fault, evidence, suspects
    cdef public double fault_time
    cdef public bint revisable

    cpdef conclude(self, code, t, text, revisable=*)

cdef class Persistence:
    cdef public MonitorFields params
    cdef public dict since

    cpdef update(self, t, found, Verdict verdict)
