"""Couplings as algorithm objects: how one communication step steps the units (libcosim's algorithm).

An :class:`~mamr_cosim.cosim.execution.Execution` holds one coupling and calls its
:meth:`Coupling.step` once per communication step with the units' plan: for each unit in
the stepping order, the unit, the positions of its inputs' sources in the output table, the
slice of the table its outputs fill, and the inputs an override forces.  Gauss-Seidel steps
each unit on the newest outputs of those before it; Jacobi steps every unit on the outputs of
the previous communication point.  A coupling is named by its :attr:`Coupling.name`.
"""

from ..defaults import COUPLINGS as NAMES
from ..errors import ConfigError

__all__ = ["Coupling", "GaussSeidel", "Jacobi", "coupling"]


class Coupling:
    """One communication step over the units, in their stepping order (Gauss-Seidel)."""

    name = "gauss-seidel"

    def inputs_table(self, values):
        """The output table the units read their inputs from during a step.

        Parameters
        ----------
        values : list
            The output table at the start of the step (updated in place as units step).

        Returns
        -------
        list
            ``values`` itself: each unit sees the newest outputs.
        """
        return values

    def step(self, plan, values, t, h):
        """Step every unit of ``plan`` from ``t`` to ``t + h``; the new outputs go into ``values``.

        Parameters
        ----------
        plan : list of tuple
            ``(unit, sources, (a, b), forced)`` per unit in stepping order: its input sources
            (positions in ``values``), the slice ``values[a:b]`` of its outputs and the inputs
            an override forces (position -> a value or a callable of the time), or None.
        values : list
            The output table, updated in place.
        t : float
            Current communication point [s].
        h : float
            Communication step [s].
        """
        table = self.inputs_table(values)
        for unit, sources, (a, b), forced in plan:
            if sources:
                inputs = [table[i] for i in sources]
                if forced:
                    for j, source in forced.items():
                        inputs[j] = source(t) if callable(source) else source
                unit.set_inputs(inputs)
            unit.do_step(t, h)
            values[a:b] = unit.get_outputs()


class GaussSeidel(Coupling):
    """Each unit on the newest outputs of the units stepped before it."""

    name = "gauss-seidel"


class Jacobi(Coupling):
    """Every unit on the outputs of the previous communication point."""

    name = "jacobi"

    def inputs_table(self, values):
        """A copy of the table at the start of the step (no unit sees another's new outputs).

        Parameters
        ----------
        values : list
            The output table at the start of the step.

        Returns
        -------
        list
        """
        return values[:]


_BY_NAME = {c.name: c for c in (GaussSeidel, Jacobi)}


def coupling(spec):
    """The coupling ``spec`` names (``"gauss-seidel"``, ``"jacobi"``) or ``spec`` itself if it is one.

    Parameters
    ----------
    spec : str or Coupling

    Returns
    -------
    Coupling

    Raises
    ------
    ConfigError
        For a name that is no coupling.
    """
    if isinstance(spec, Coupling):
        return spec
    if spec not in _BY_NAME:
        raise ConfigError(f"coupling must be one of {', '.join(NAMES)} (got {spec!r})")
    return _BY_NAME[spec]()
