"""Hardware in the loop: the robot behind a serial link as the plant unit.

- :mod:`.protocol`: framing, CRC and messages (docs/protocol.md)
- :mod:`.device`: the device logic the firmware runs (handshake, fail-safe)
- :mod:`.virtual`: the device emulator on a pseudo-terminal
- :mod:`.link`, :mod:`.adapter`: the host side, a master unit paced to the wall clock
- :mod:`.replay`: a logged run as a plant unit
"""

from .adapter import PoseSource, SerialPlantUnit, TelemetryPose
from .replay import ReplayPlantUnit

__all__ = ["PoseSource", "ReplayPlantUnit", "SerialPlantUnit", "TelemetryPose"]
