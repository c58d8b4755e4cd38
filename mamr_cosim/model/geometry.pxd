# Types for the optional compiled build of geometry.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the sensor calls wrap_angle_outside as a C function.

cdef double _PI

cpdef double wrap_angle_outside(double a)
