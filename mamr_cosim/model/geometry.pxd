# Types for the optional compiled build of geometry.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the sensor and the control laws (tracker, planner,
# supervisor, primitives) call the angle and number helpers as C functions.

from . cimport _libm as math      # math.sin and the like as libm's C functions (_libm.pxd)

cimport cython

cdef double _PI

cpdef double wrap_angle(double a)
cpdef double wrap_angle_outside(double a)
cpdef double sign(double v)
cpdef double clamp(double v, double lo, double hi)
@cython.locals(c=double, s=double)
cpdef tuple body_point(double x, double y, double th, double bx, double by)
@cython.locals(dx=double, dy=double, c=double, s=double)
cpdef tuple line_offsets(double x, double y, double xf, double yf, double thf)
