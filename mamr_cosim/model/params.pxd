# Types for the optional compiled build of params.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the controller's and the fault monitor's parameter sets
# (frozen dataclasses) derive from these bases, whose slots hold their fields, so that the
# typed control laws and rules read a parameter as a C field, not through a dict lookup.
# Every field of the set has its slot here (tests/test_compiled.py checks).

cdef class ControllerFields:
    cdef public object lambda1, lambda2, Kp, Kd, K1, K2, F_slide, F_min, F_max, F_reach_max
    cdef public object v_max, a_halt, lookahead, approach_distance, pivot_error_max, alpha, b
    cdef public object heading_tol, park_heading_tol, via_heading_tol, rate_tol, position_tol
    cdef public object halt_margin, v_stop, line_tol, hold_time, rate_filter, v_guard, slip_dist
    cdef public object slip_geometry_tol, slip_factor, F_pivot_min, adapt_time, free_band
    cdef public object lateral_tol, max_replans, stop_window, a_ramp, brake_dwell, v_coast
    cdef public object pivot_shift_max, pivot_integral_time, pivot_band, v_band, omega_guard
    cdef public object heading_lost, max_attempts, slide_integral_time, slide_integral_max


cdef class MonitorFields:
    cdef public object alpha, b, F_deadzone, F_margin, window, accel_span, settle, persist
    cdef public object stall_persist, resolve_time, v_move, v_rest, pivot_ratio, yaw_min
    cdef public object yaw_gain_min, a_stuck, straight_ratio, a_brake, a_roll, a_brake_idle
    cdef public object m_max, c_roll_max, F_max, v_noload, g, spin_max, pivot_spin_max, F_against
    cdef public object a_against, v_cruise, a_steady, cruise_age, F_rise, a_lost, m_min
    cdef public object lost_persist, hold_rest
