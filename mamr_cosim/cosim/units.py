"""The small interface every unit of a co-simulation offers the master.

An FMU loaded through fmpy is one kind of unit (:class:`mamr_cosim.cosim.fmi.FmuUnit`);
a unit written in Python (an in-process model, a hardware adapter, a command player) is
another, a subclass of :class:`Unit` in a layer above this one.  The master only calls:

``variables()``, ``start(start_time, parameters)``, ``bind(inputs, outputs)``,
``set_inputs(values)``, ``do_step(t, h)``, ``get_outputs()``, ``stop()`` and
``metadata()``.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass

from ..errors import ConfigError, CosimError

__all__ = ["Unit", "Variable", "input_positions"]


@dataclass(frozen=True)
class Variable:
    """A unit's variable as the master sees it (an FMU's model description entry, or a
    Python unit's own).

    Parameters
    ----------
    name : str
        Variable name, as in the FMU's model description.
    type : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
    causality : str
        ``"input"``, ``"output"`` or ``"parameter"``.
    unit : str, optional
        Unit of a Real (``"m"``, ``"rad"``, ...).
    description : str, optional
        One line of what it is.
    tunable : bool, optional
        A parameter that may change between steps.
    """

    name: str
    type: str
    causality: str
    unit: str = ""
    description: str = ""
    tunable: bool = False


class Unit(ABC):
    """Base class of the units an :class:`~mamr_cosim.execution.Execution` steps.

    What a unit can do beyond stepping is declared by class (or instance) attributes,
    never discovered: ``can_reset`` (:meth:`reset` instead of stop and start),
    ``can_save_state`` (:meth:`get_state`, :meth:`set_state` and tunable
    :meth:`set_parameters`), ``uses_run_dir`` (:meth:`attach_run_dir` keeps its own
    files, such as a HIL frame log, in the run folder) and ``has_link_stats``
    (:meth:`link_stats` adds a link's figures to the run summary).
    """

    name = "unit"
    can_reset = False
    can_save_state = False
    uses_run_dir = False
    has_link_stats = False

    @abstractmethod
    def variables(self):
        """All variables by name (:class:`Variable`).

        Returns
        -------
        dict of str to Variable
            Every input, output and parameter the unit has.
        """

    @abstractmethod
    def start(self, start_time, parameters):
        """Instantiate, apply ``parameters`` and initialise; called once before the first step.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            Parameter name -> value to set before initialisation; names the unit does
            not have should raise :class:`ConfigError`.
        """

    def bind(self, inputs, outputs):
        """Fix the inputs ``set_inputs`` takes and the outputs ``get_outputs`` returns, in order.

        Called once after :meth:`start` and before the first step.  The base class
        stores the names; a subclass that overrides it should call ``super().bind``.

        Parameters
        ----------
        inputs : sequence of str
            Names of the inputs the master sets, in the order of ``set_inputs``'s values.
        outputs : sequence of str
            Names of the outputs the master reads, in the order ``get_outputs`` returns them.
        """
        self._bound_inputs = list(inputs)
        self._bound_outputs = list(outputs)

    @abstractmethod
    def set_inputs(self, values):
        """Set the bound inputs to ``values`` (same order as in :meth:`bind`).

        Parameters
        ----------
        values : sequence
            One value per bound input, in the order of ``inputs`` in :meth:`bind`.
        """

    @abstractmethod
    def do_step(self, t, h):
        """Advance from ``t`` to ``t + h``.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step size [s].
        """

    @abstractmethod
    def get_outputs(self):
        """Values of the bound outputs (same order as in :meth:`bind`).

        Returns
        -------
        list
            One value per bound output, in the order of ``outputs`` in :meth:`bind`.
        """

    def stop(self):  # noqa: B027 - optional hook
        """Terminate and release everything; safe to call twice."""

    def reset(self, start_time, parameters):
        """Back to the start with new ``parameters``, without releasing (``can_reset``).

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            As in :meth:`start`.
        """
        raise CosimError(f"unit '{self.name}' cannot be reset")

    def get_state(self):
        """The whole state as bytes (``can_save_state``).

        Returns
        -------
        bytes
        """
        raise ConfigError(f"unit '{self.name}' cannot save its state")

    def set_state(self, data):
        """Restore a state from :meth:`get_state` (``can_save_state``).

        Parameters
        ----------
        data : bytes
            From :meth:`get_state` of the same unit.
        """
        raise ConfigError(f"unit '{self.name}' cannot restore a state")

    def set_parameters(self, parameters):
        """Set tunable parameters between steps (``can_save_state``).

        Parameters
        ----------
        parameters : dict
            Tunable parameter name -> value.
        """
        raise ConfigError(f"unit '{self.name}' has no tunable parameters")

    def attach_run_dir(self, run_dir):  # noqa: B027 - optional hook
        """Keep the unit's own files in ``run_dir`` (``uses_run_dir``).

        Parameters
        ----------
        run_dir : Path
            The run folder.
        """

    def link_stats(self):
        """Figures of the unit's link for the run summary (``has_link_stats``).

        Returns
        -------
        dict or None
        """
        return None

    def check_names(self, names, causality, where=""):
        """Raise :class:`ConfigError` naming the first of ``names`` that is not a ``causality`` variable.

        Parameters
        ----------
        names : sequence of str
            Variable names to check.
        causality : str
            ``"input"``, ``"output"`` or ``"parameter"``.
        where : str, optional
            Added after the unit's name in the message (e.g. the FMU file).
        """
        known = self.variables()
        for n in names:
            if n not in known or known[n].causality != causality:
                raise ConfigError(f"unit '{self.name}'{where} has no {causality} named '{n}'")

    def metadata(self):
        """What produced this unit's results (kind, version, model hash).

        Returns
        -------
        dict
            At least ``"kind"``; the base class returns the class name.
        """
        return {"kind": type(self).__name__}


def input_positions(inputs, names):
    """Position of each of ``names`` among the bound ``inputs`` (None when unbound).

    Parameters
    ----------
    inputs : sequence of str
        The bound input names.
    names : sequence of str
        The names a unit reads, in its own order.

    Returns
    -------
    list of int or None
    """
    return [inputs.index(n) if n in inputs else None for n in names]
