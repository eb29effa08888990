"""The MAVLink link of the mission layer: the same planner as the in-process runner, flying
vehicles over MAVLink 2 / UDP (swarmfire's SITL, or PX4-flavoured autopilots).

    fleet     one UDP socket, encoder and parser per vehicle; telemetry state per vehicle
    mission   set-up (heartbeats, health, arm, takeoff, offboard, mission start), the planner
              loop in lockstep or real time, liveness, metrics
    announce  swarm phases and the mission's start to the ground station (NAMED_VALUE_INT
              SF_PHASE / SF_SWARM / SF_START)
    planning  real time: the planner in a worker thread, warmed during the set-up
    safe_stop the end of every mission: sprayers off (ACK-confirmed), then Hold

See docs/mission_layer.md.
"""
from mission.link.mavlink.mission import LinkConfig, LinkError, MavlinkMission, fly

__all__ = ["LinkConfig", "LinkError", "MavlinkMission", "fly"]
