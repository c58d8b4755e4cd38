# Types for the optional compiled build of state.py (Cython reads this beside the .py; the
# pure-Python build ignores it): the parts of the controller's state are extension types
# (Cython dataclasses: the same fields, asdict and fields() as the stdlib's) whose numbers and
# flags are C doubles and ints, read and written as C fields by the typed controller parts.

cdef class Estimates:
    cdef public double t, dt, u, om, held, span, v_w, om_w
    cdef public object prev_pose
    cdef public bint fresh
    cdef public list window, rest

cdef class LawMemory:
    cdef public object e_prev, edot, plan, corr
    cdef public double e_int, s_int, v_ref, impulse, switched
    cdef public bint coast

cdef class Adaptation:
    cdef public double F_hat, F_hat0, a_hat
    cdef public list F_pivot
    cdef public bint free
    cdef public object weak_since, halt_start

cdef class Leg:
    cdef public double sigma, pivot, s_pivot, cot, turning, turn_goal
    cdef public object anchor, line, approach
    cdef public bint staged, no_back, landing, landed

cdef class Mode:
    cdef public object phase, fault
    cdef public int waypoint, stop_reason, stopping, replans, attempts, slips
    cdef public bint parked, arriving
    cdef public double hold_until, fault_time, probe_sign, yield_since

cdef class Command:
    cdef public double F_d, S, theta_d
    cdef public bint brake_left, brake_right
    cdef public object hold_since

cdef class ControllerState:
    cdef public Estimates estimates
    cdef public LawMemory laws
    cdef public Adaptation adaptation
    cdef public Leg leg
    cdef public Mode mode
    cdef public Command command
