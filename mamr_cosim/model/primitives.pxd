# Types for the optional compiled build of primitives.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the functions take the controller's typed parts, so they read
# and write the state's fields as C fields; the numbers they are given stay Python objects.

from .controller cimport SmcController
from . cimport planner, tracker
from .geometry cimport body_point, line_offsets, sign, wrap_angle

cpdef pivot_done(SmcController c)
cpdef pivot_force(SmcController c, e, edot)
cpdef pivot(SmcController c, e, edot, S, theta_d)
cpdef settle(SmcController c, e)
cpdef reach_s1(SmcController c, t, x, y, th)
cpdef settle_s1(SmcController c, t, x, y, th)
cpdef reach_s2(SmcController c, t, x, y, th)
cpdef settle_s2(SmcController c, t, x, y, th)
cpdef turn_pivot(SmcController c, t, x, y, th)
cpdef turn_settle(SmcController c, t, x, y, th)
cpdef turn_wait(SmcController c, t, x, y, th)
cpdef slide_rate(SmcController c, e)
cpdef slide_law(SmcController c, dist, S, theta_d)
cpdef halted(SmcController c, dist, S, theta_d)
cpdef slide_s1(SmcController c, t, x, y, th)
cpdef stop_s2(SmcController c, t, x, y, th)
cpdef arrive(SmcController c, t)
cpdef parked(SmcController c, t, x, y, th)
cpdef stuck_leg(SmcController c, t, x, y, th)
cpdef stuck_drive(SmcController c, th, F, heading, side)
