"""``--plant pil``: the firmware in simavr with the rig emulator around it, as the plant unit.

:class:`PilPlantUnit` is the serial adapter (:class:`~mamr_cosim.hil.adapter.SerialPlantUnit`)
on the pseudo-terminal of a :class:`~mamr_cosim.hil.pil.RigEmulator` it starts itself, with the
pose taken from the emulated rig (the firmware, as the paper's robot, reports none): what
``mamr-cosim pil`` and ``--plant PORT --pose natnet://...`` do in two processes, in one unit.
The plant parameters of the run that are physics (``mu_k``, ``m``, ...) set the emulated rig's
model; the link settings go to the adapter as for any robot.
"""

from dataclasses import fields

from ..errors import ConfigError
from ..model import ParameterError, PlantParams
from ..model.params import POSE
from .adapter import PoseSource, SerialPlantUnit

__all__ = ["PilPlantUnit", "RigPose"]

_PHYSICS = {f.name for f in fields(PlantParams)}


class RigPose(PoseSource):
    """The emulated rig's model pose at a communication point (an ideal motion capture).

    Parameters
    ----------
    rig : RigEmulator
        The running emulator.
    """

    name = "PIL rig model"

    def __init__(self, rig):
        self.rig = rig

    def pose(self, telemetry):
        """(x, y, theta) of the rig's model now.

        Parameters
        ----------
        telemetry : Message
            The newest TELEMETRY (not used).

        Returns
        -------
        tuple of float
        """
        return self.rig.pose()[1:]


class PilPlantUnit(SerialPlantUnit):
    """The firmware binary on a simulated ATmega328P, in real time, as the plant unit.

    Parameters
    ----------
    name : str, optional
        Unit name (default ``"plant"``).
    realtime : bool, optional
        Throttle the MCU to the wall clock (default True: the master paces itself by the device).
    """

    def __init__(self, name="plant", realtime=True):
        super().__init__("pil", name)
        self.realtime = realtime
        self.rig = None

    def start(self, start_time, parameters):
        """Build the firmware if stale, start the emulated rig, then connect as to any robot.

        Parameters
        ----------
        start_time : float
            Time of the first communication point [s].
        parameters : dict
            Plant parameters: the physics set the rig's model, the link settings the adapter's.
        """
        from .pil import RigEmulator, build

        physics = {k: float(v) for k, v in parameters.items()
                   if k in _PHYSICS and k not in POSE.names and not isinstance(v, str)}
        try:
            params = PlantParams(**physics)
        except (ParameterError, TypeError) as exc:
            raise ConfigError(f"unit '{self.name}' (pil): {exc}") from None
        elf, harness = build()
        self.rig = RigEmulator(elf, harness, params, realtime=self.realtime)
        self.url = self.rig.port
        self.pose_source = RigPose(self.rig)
        try:
            super().start(start_time, parameters)
        except BaseException:
            self._close_rig()
            raise

    def stop(self):
        """Stop the adapter (safe state, counters), then the emulated rig; safe to call twice."""
        try:
            super().stop()
        finally:
            self._close_rig()

    def _close_rig(self):
        rig, self.rig = self.rig, None
        if rig is not None:
            rig.close()

    def metadata(self):
        """The adapter's metadata, of kind ``"PIL (firmware in simavr)"``.

        Returns
        -------
        dict
        """
        return {**super().metadata(), "kind": "PIL (firmware in simavr)"}
