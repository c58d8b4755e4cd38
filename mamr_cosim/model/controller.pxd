# Types for the optional compiled build of controller.py (Cython reads this beside the .py;
# the pure-Python build ignores it): the controller is an extension type whose state parts
# are typed, so the parts' functions that take it typed read them as C fields; it calls the
# parts' functions, and they its methods, as C functions.

from .state cimport Adaptation, Command, ControllerState, Estimates, LawMemory, Leg, Mode
from .fault_monitor cimport FaultMonitor
from .params cimport ControllerFields, MonitorFields
from . cimport planner, primitives, supervisor, tracker

cdef class SmcController:
    cdef public ControllerFields params, nominal_params
    cdef public MonitorFields monitor_params
    cdef public object stuck
    cdef public list waypoints, known_movers, tracked, movers, transitions
    cdef public ControllerState state
    cdef public Estimates est
    cdef public LawMemory laws
    cdef public Adaptation adapt
    cdef public Leg leg
    cdef public Mode mode
    cdef public Command cmd
    cdef public FaultMonitor monitor

    cpdef update(self, t, x, y, theta, dt, movers=*)
    cpdef go(self, event)
    cpdef begin_leg(self, event, x, y, th)
    cpdef set(self, F, left, right, S, theta_d)
    cpdef hold(self, S, theta_d)
    cpdef stopped(self)
    cpdef at_rest(self)
    cpdef usable(self, side)
