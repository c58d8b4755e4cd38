# Types for the optional compiled build of sensor.py (Cython reads this beside the .py; the
# pure-Python build ignores it).  MocapSensor becomes an extension type with C doubles for
# the held value, the frame loop a C loop, and the three Gaussian draws of a frame the C
# libm calls Random.gauss makes through math: the same IEEE operations in the same order as
# in Python (compile with -ffp-contract=off), the same calls of rng.random().

cimport cython

cdef double _FRAME_TOL, _TIME_TOL, _TWOPI

@cython.locals(a=cython.double, b=cython.double, c=cython.double)
cpdef (double, double, double) normal_triple(object rng, object draw)

@cython.locals(u1=cython.double, u2=cython.double, x2pi=cython.double, g2rad=cython.double)
cdef (double, double) _normal_pair(object draw)

from .geometry cimport body_point, wrap_angle_outside


cdef class MocapSensor:
    cdef object _params                           # (the property params sets the copies)
    cdef double _rate, _latency, _drop, _noise_xy, _noise_theta, _body_x, _body_y
    cdef public double x, y, theta
    cdef public object frame, frame_time          # None before the first frame
    cdef public long frames_dropped
    cdef list _history
    cdef object _rng, _draw

    @cython.locals(i=cython.Py_ssize_t, t0=cython.double, x0=cython.double, y0=cython.double,
                   th0=cython.double, t1=cython.double, x1=cython.double, y1=cython.double,
                   th1=cython.double, s=cython.double, dth=cython.double)
    cpdef (double, double, double) pose_at(self, double t)

    @cython.locals(h=list, t_last=cython.double, rate=cython.double, last=cython.long,
                   first=cython.long, k=cython.long, keep_from=cython.double, t_next=cython.double)
    cpdef tuple update(self, double t, double x, double y, double theta)

    @cython.locals(u=cython.double, lost=cython.bint, nx=cython.double, ny=cython.double,
                   nth=cython.double, x=cython.double, y=cython.double, th=cython.double)
    cdef _take(self, double t_frame)
