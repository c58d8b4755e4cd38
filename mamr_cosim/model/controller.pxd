# Types for the optional compiled build of controller.py (Cython reads this beside the .py;
# the pure-Python build ignores it): the controller is an extension type whose state parts
# are typed, so the parts' functions that take it typed read them as C fields.

from .state cimport Adaptation, Command, ControllerState, Estimates, LawMemory, Leg, Mode
from .fault_monitor cimport FaultMonitor

cdef class SmcController:
    cdef public object params, nominal_params, monitor_params, stuck
    cdef public list waypoints, known_movers, tracked, movers, transitions
    cdef public ControllerState state
    cdef public Estimates est
    cdef public LawMemory laws
    cdef public Adaptation adapt
    cdef public Leg leg
    cdef public Mode mode
    cdef public Command cmd
    cdef public FaultMonitor monitor
