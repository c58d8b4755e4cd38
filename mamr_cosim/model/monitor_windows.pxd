cimport cython
# math.atan2, sin and cos as the C functions (Python's call them for the finite poses the
# controller lets through; math.inf, not in libc.math, stays the Python module's)
from libc cimport math

# Types for the optional compiled build of monitor_windows.py (Cython reads this beside the
# .py; the pure-Python build ignores it): the windows and their queues become extension types
# whose numbers are C doubles and integers, the queues' rows a C array (a typed memory view).


cdef Py_ssize_t _WIDTH, _FIRST_CAPACITY


cdef class Fifo:
    cdef double[::1] _data
    cdef Py_ssize_t _mask, _head
    cdef public Py_ssize_t count

    cpdef clear(self)
    @cython.locals(k=Py_ssize_t, data="double[::1]")
    cpdef push(self, double a, double b, double c, double d)
    @cython.locals(rows=Py_ssize_t, first=Py_ssize_t, old="double[::1]", data="double[::1]")
    cdef _grow(self)
    cpdef pop(self)
    cpdef popleft(self)
    cpdef double at(self, Py_ssize_t i, Py_ssize_t j)
    cpdef double first(self, Py_ssize_t j)
    cpdef double last(self, Py_ssize_t j)


cdef class CommandWindow:
    cdef public double span
    cdef Fifo _entries, _lo, _hi, _small
    cdef Py_ssize_t _pushed
    cdef list _counts
    cdef public int mask

    @cython.locals(seq=Py_ssize_t, a=double, cutoff=double, q=Fifo, entries=Fifo)
    cpdef push(self, double t, double F, int pattern)
    @cython.locals(head=Py_ssize_t, pattern=int, entries=Fifo)
    cdef _drop(self)
    @cython.locals(mask=int, last=int)
    cpdef tuple statistics(self)
    cpdef bint covers(self, double t)
    @cython.locals(total=double, i=Py_ssize_t, entries=Fifo)
    cpdef double mean(self)
    @cython.locals(least=double, i=Py_ssize_t, entries=Fifo)
    cpdef double recent_least(self, double t, double sign, double span)


cdef class PoseWindow:
    cdef public double window
    cdef Fifo _poses
    cdef double[::1] _sums
    cdef public object theta
    cdef public double theta_raw
    cdef bint _has_ref
    cdef double _rt, _rx, _ry, _rth
    cdef Py_ssize_t _left

    @cython.locals(th=double, d=double, cutoff=double, poses=Fifo)
    cpdef add(self, double t, double x, double y, double theta)
    @cython.locals(tau=double, xi=double, eta=double, phi=double, s="double[::1]")
    cdef _accumulate(self, double tk, double xk, double yk, double thk, double way)
    @cython.locals(poses=Fifo, i=Py_ssize_t)
    cdef _rebuild(self)
    @cython.locals(n=Py_ssize_t, t0=double, St=double, Sx=double, Sy=double, Sth=double, Stt=double,
                   Stx=double, Sty=double, Stth=double, tm=double, stt=double, vx=double,
                   vy=double, om=double, thm=double, s="double[::1]", poses=Fifo)
    cpdef rates(self)


cdef class RateHistory:
    cdef public double span
    cdef Fifo _estimates

    @cython.locals(est=Fifo)
    cpdef bint push(self, double t, double u, double omega)
