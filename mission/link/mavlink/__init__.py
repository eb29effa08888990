"""The MAVLink link of the mission layer: the in-process runner's planner flying vehicles over
MAVLink 2 / UDP (swarmfire's SITL, PX4 or ArduCopter autopilots).  ``MavlinkMission`` is one
class written across one module per concern (docs/mission_layer.md, "Code", lists them)."""
from mission.link.mavlink.mission import LinkConfig, LinkError, MavlinkMission, fly

__all__ = ["LinkConfig", "LinkError", "MavlinkMission", "fly"]
