"""The run defaults, declared once: communication step, time limit, coupling.

Every module that needs one of these (the execution, a system, the sweep file, the SSP
reader, the envelope and fault studies, the FMUs' default experiment, the command line's
help) reads it from here.  The standard library only, so every layer may import it.
"""

#: communication step h [s] (the controller is tuned for 5-50 ms)
STEP = 0.01
#: simulated-time limit of a run [s]
STOP_TIME = 60.0
#: how the units are coupled at a communication point
COUPLING = "gauss-seidel"
#: the couplings the execution knows
COUPLINGS = ("gauss-seidel", "jacobi")
