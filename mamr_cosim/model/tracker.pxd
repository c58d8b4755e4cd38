# Types for the optional compiled build of tracker.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the functions take the controller's typed parts, so they read
# and write the state's fields as C fields; the numbers they are given stay Python objects.

from .state cimport Adaptation, Estimates, LawMemory
from .geometry cimport clamp, wrap_angle
from .params cimport ControllerFields
from . cimport _libm as math      # math.sin and the like as libm's C functions (_libm.pxd)

cpdef estimate_rates(Estimates est, LawMemory laws, x, y, th, dt, rate_filter)
cpdef windowed_rates(Estimates est, t, x, y, th, stop_window)
cpdef rest_window(Estimates est, t, x, y, th)
cpdef at_rest(Estimates est, hold_since)
cpdef stopped(Estimates est, ControllerFields p)
cpdef error_rate(LawMemory laws, Estimates est, e, rate_filter)
cpdef modulated(LawMemory laws, dt, F, lo, hi)
cpdef pivot_pd(LawMemory laws, dt, ControllerFields p, pivot, cap, e, edot)
cpdef surface(LawMemory laws, dt, ControllerFields p, e, edot, lam, frozen)
cpdef speed_reference(LawMemory laws, ControllerFields p, t, h, dist, v_top, planned)
cpdef slide_brakes(ControllerFields p, S, sigma, v, v_ref, rolling_free, one_brake)
cpdef brake_dwell(LawMemory laws, t, ControllerFields p, left, right, was_left, was_right, free)
cpdef drive_force(Adaptation adapt, ControllerFields p, h, K2, v_ref, v, one)
cpdef loop_gain(ControllerFields p, h)
cpdef watch_drive(Adaptation adapt, t, ControllerFields p, v, v_ref)
cpdef learn_halt(Adaptation adapt, pose, ControllerFields p)
