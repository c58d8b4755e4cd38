# Types for the optional compiled build of geometry.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the sensor and the control laws (tracker, planner,
# supervisor, primitives) call the angle and number helpers as C functions.

cdef double _PI

cpdef double wrap_angle(double a)
cpdef double wrap_angle_outside(double a)
cpdef double sign(double v)
cpdef double clamp(double v, double lo, double hi)
