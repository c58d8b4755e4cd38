# Types for the optional compiled build of planner.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the functions take the controller's typed parts, so they read
# and write the state's fields as C fields; the numbers they are given stay Python objects.

from .controller cimport SmcController
from .geometry cimport clamp, line_offsets, sign, wrap_angle
from . cimport _libm as math      # math.sin and the like as libm's C functions (_libm.pxd)

cpdef plan_leg(SmcController c, x, y, th)
cpdef _on_final_line(SmcController c, heading_off, along, direction, thf)
cpdef start_turn(SmcController c, x, y, th)
cpdef next_turn_pivot(SmcController c, x, y, th)
cpdef final_wheel(SmcController c, psi)
cpdef landing_point(SmcController c, psi)
cpdef s1_aim(SmcController c, x, y)
cpdef freeze_s1(SmcController c, psi)
cpdef s1_stop_distance(SmcController c, x, y)
cpdef s2_heading(SmcController c, e_c, lateral)
