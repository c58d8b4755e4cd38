"""The exceptions a user of mamr-cosim can meet, in one place.

- :class:`ConfigError` (a ``ValueError``): a system description, a scenario, a parameter
  file or a command-line value is not usable.  The command line prints it as one line
  and exits with status 2.
- :class:`CosimError` (a ``RuntimeError``): a co-simulation could not be set up, or a unit
  failed while it ran (an FMU call, a serial link, a pose stream).
- :class:`OptimalError` (a ``ConfigError``): the minimum-time parking problem
  (``mamr_cosim.optimal``) has no solver installed, is infeasible or did not converge.
- :class:`CompileError` (a ``CosimError``): ``mamr-cosim compile`` (``mamr_cosim.compiled``)
  has no Cython, or Cython or the C compiler failed.
"""


class CosimError(RuntimeError):
    """A co-simulation could not be set up or a unit failed while it ran."""


class CompileError(CosimError):
    """Compiling the model needs Cython and a C compiler; one of them is missing or failed."""


class ConfigError(ValueError):
    """A system description, a scenario or a command-line value is not usable."""


class OptimalError(ConfigError):
    """The minimum-time parking problem could not be solved (no solver, infeasible, no convergence)."""
