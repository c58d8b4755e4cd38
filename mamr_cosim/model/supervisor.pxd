# Types for the optional compiled build of supervisor.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the functions take the controller's typed parts, so they read
# and write the state's fields as C fields; the numbers they are given stay Python objects.

from .controller cimport SmcController
from .geometry cimport body_point, sign, wrap_angle
from . cimport _libm as math      # math.sin and the like as libm's C functions (_libm.pxd)

cpdef give_up(SmcController c, reason)
cpdef supervise(SmcController c, x, y, th)
cpdef _guard(SmcController c, th)
cpdef slipped(SmcController c, x, y, th)
cpdef probe(SmcController c)
cpdef watch_faults(SmcController c, t, x, y, th)
