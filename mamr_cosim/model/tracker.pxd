# Types for the optional compiled build of tracker.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the functions take the controller's typed parts, so they read
# and write the state's fields as C fields; the numbers they are given stay Python objects.

from .state cimport Adaptation, Estimates, LawMemory
from .geometry cimport clamp, wrap_angle

cpdef estimate_rates(Estimates est, LawMemory laws, x, y, th, dt, rate_filter)
cpdef windowed_rates(Estimates est, t, x, y, th, stop_window)
cpdef rest_window(Estimates est, t, x, y, th)
cpdef at_rest(Estimates est, hold_since)
cpdef stopped(Estimates est, p)
cpdef error_rate(LawMemory laws, Estimates est, e, rate_filter)
cpdef modulated(LawMemory laws, dt, F, lo, hi)
cpdef pivot_pd(LawMemory laws, dt, p, pivot, cap, e, edot)
cpdef surface(LawMemory laws, dt, p, e, edot, lam, frozen)
cpdef speed_reference(LawMemory laws, p, t, h, dist, v_top, planned)
cpdef brake_dwell(LawMemory laws, t, p, left, right, was_left, was_right, free)
cpdef drive_force(Adaptation adapt, p, h, K2, v_ref, v, one)
cpdef watch_drive(Adaptation adapt, t, p, v, v_ref)
cpdef learn_halt(Adaptation adapt, pose, p)
