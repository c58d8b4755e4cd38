# The libm functions the compiled build calls in place of Python's math module, for the modules
# whose .pxd cimports this as ``math`` (Cython reads ``math.sin`` as the C call; a name not
# declared here, such as hypot, sqrt, radians or inf, stays the Python module's).
#
# Only functions that Python's math calls straight through to libm for every finite argument
# are here, so both builds get the same bits: sin, cos, tan, atan, atan2 and fmod (with a
# non-zero divisor). Left out on purpose: hypot (Python's own correctly rounded algorithm, not
# libm's), sqrt and exp (Python raises where libm returns nan or inf). On a non-finite argument
# Python raises where libm returns nan; the plant and the controller stop on a non-finite pose
# before these are reached.

cdef extern from "<math.h>" nogil:
    double sin(double x)
    double cos(double x)
    double tan(double x)
    double atan(double x)
    double atan2(double y, double x)
    double fmod(double x, double y)
