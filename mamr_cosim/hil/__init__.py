"""Hardware in the loop: the robot behind a serial link as the plant unit.

- :mod:`.protocol`: framing, CRC and messages (docs/protocol.md)
- :mod:`.device`: the device logic the firmware runs (handshake, fail-safe)
- :mod:`.virtual`: the device emulator on a pseudo-terminal
- :mod:`.link`, :mod:`.adapter`: the host side, a master unit paced to the wall clock
- :mod:`.port_lock`: one run per robot, a port in use refused before a byte is sent
- :mod:`.replay`: a logged run as a plant unit
- :mod:`.natnet`, :mod:`.natnet_pose`, :mod:`.natnet_server`: the pose from OptiTrack
  Motive over NatNet, and a Motive emulator (docs/rig.md); the pose source's parts in
  :mod:`.natnet_url`, :mod:`.natnet_client`, :mod:`.natnet_tracker`, :mod:`.motive_frame`
  and :mod:`.mocap_check`
"""

from .adapter import PoseSource, SerialPlantUnit, TelemetryPose
from .natnet_pose import NatNetPose, plant_with_pose, pose_source_from_url
from .natnet_server import NatNetServer
from .replay import ReplayPlantUnit

__all__ = ["NatNetPose", "NatNetServer", "PoseSource", "ReplayPlantUnit", "SerialPlantUnit", "TelemetryPose",
           "plant_with_pose", "pose_source_from_url"]
