"""The MAVLink link of the mission layer: the same planner as the in-process runner, flying
vehicles over MAVLink 2 / UDP (swarmfire's SITL, or PX4-flavoured autopilots).

    fleet      one UDP socket, encoder and parser per vehicle; telemetry state per vehicle
    mission    MavlinkMission (the planner loop in lockstep or real time, the end) and fly();
               the class is written across one module per concern:
      startup    set-up: heartbeats, health, arm, takeoff, mission mode, mission start, snapshot
      streams    stream rates and parameters asked at set-up
      lockstep   LOCKSTEP_TICK / LOCKSTEP_READY and lockstep liveness
      observing  the seam's Observation from telemetry and fire reports
      commanding setpoints, sprayer commands, OFFBOARD resumes, phase announcements
      detection  detection and fire-out bookkeeping (the metrics)
      result     MissionResult and the link report
      polling    one poll, bounded waits, commands retried until ACKed
    config     LinkConfig, LinkError;  ids  the MAVLink numbers used;  progress  log lines, bar
    autopilot  PX4 OFFBOARD / ArduCopter GUIDED conventions
    announce   swarm phases and the mission's start to the ground station (NAMED_VALUE_INT
               SF_PHASE / SF_SWARM / SF_START)
    planning   real time: the planner in a worker thread, warmed during the set-up
    safe_stop  the end of every mission: sprayers off (ACK-confirmed), then Hold

See docs/mission_layer.md.
"""
from mission.link.mavlink.mission import LinkConfig, LinkError, MavlinkMission, fly

__all__ = ["LinkConfig", "LinkError", "MavlinkMission", "fly"]
