cimport cython
from . cimport _libm as math      # math.sin and the like as libm's C functions (_libm.pxd)

# Types for the optional compiled build of monitor_windows.py (Cython reads this beside the
# .py; the pure-Python build ignores it): the windows become extension types whose numbers
# are C doubles and integers.


cdef class CommandWindow:
    cdef public double span
    cdef object _entries, _lo, _hi, _small
    cdef Py_ssize_t _pushed
    cdef list _counts
    cdef public int mask

    @cython.locals(seq=Py_ssize_t, a=double, cutoff=double)
    cpdef push(self, double t, double F, int pattern)
    @cython.locals(head=Py_ssize_t, pattern=int)
    cdef _drop(self)
    @cython.locals(mask=int, last=int)
    cpdef tuple statistics(self)
    cpdef bint covers(self, double t)
    @cython.locals(total=double, F=double)
    cpdef double mean(self)
    @cython.locals(least=double, tk=double, F=double)
    cpdef double recent_least(self, double t, double sign, double span)


cdef class PoseWindow:
    cdef public double window
    cdef object _poses
    cdef public object theta
    cdef public double theta_raw
    cdef object _ref
    cdef double _St, _Sx, _Sy, _Sth, _Stt, _Stx, _Sty, _Stth
    cdef Py_ssize_t _left

    @cython.locals(th=double, d=double, rt=double, rx=double, ry=double, rth=double,
                   St=double, Sx=double, Sy=double, Sth=double, Stt=double, Stx=double,
                   Sty=double, Stth=double, tau=double, xi=double, eta=double, phi=double,
                   cutoff=double, tk=double, xk=double, yk=double, thk=double)
    cpdef add(self, double t, double x, double y, double theta)
    @cython.locals(rt=double, rx=double, ry=double, rth=double,
                   St=double, Sx=double, Sy=double, Sth=double, Stt=double, Stx=double,
                   Sty=double, Stth=double, tau=double, xi=double, eta=double, phi=double,
                   tk=double, xk=double, yk=double, thk=double)
    cdef _rebuild(self)
    cdef _store(self, double St, double Sx, double Sy, double Sth, double Stt, double Stx, double Sty,
                double Stth)
    @cython.locals(n=Py_ssize_t, St=double, Sx=double, Sy=double, Sth=double, Stt=double,
                   Stx=double, Sty=double, Stth=double, tm=double, stt=double, vx=double,
                   vy=double, om=double, thm=double)
    cpdef rates(self)


cdef class RateHistory:
    cdef public double span
    cdef object _estimates

    cpdef bint push(self, double t, double u, double omega)
