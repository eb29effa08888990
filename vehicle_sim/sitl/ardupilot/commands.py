"""COMMAND_LONG / COMMAND_INT -> COMMAND_ACK, ArduCopter flavour.

Each command gets one COMMAND_ACK.  Arming and takeoff: ``arming``; DO_REPOSITION: ``guided``;
mode changes (DO_SET_MODE; NAV_LAND and NAV_RETURN_TO_LAUNCH as mode changes to LAND / RTL, as
GCS_MAVLINK_Copter handles them): ``modes``.  The rest (streams, REQUEST_MESSAGE, DO_SET_HOME,
DO_SET_ACTUATOR = the sprayer, MISSION_START = the world clock of ``--wait-mission-start``) is
shared with the PX4 flavour (``vehicle_sim.sitl.commands``).
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import SPRAY_SERVO_CHANNEL, SPRAY_SERVO_PWM_ON, CopterMode
from vehicle_sim.sitl import auto
from vehicle_sim.sitl import commands as shared
from vehicle_sim.sitl import missions, reboot
from vehicle_sim.sitl.ardupilot import arming, guided, mission, modes
from vehicle_sim.sitl.modes import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED

__all__ = ["COMMANDS", "HANDLERS"]


def _set_mode(sim, v, c) -> int:
    custom = c[2] if math.isfinite(c[2]) else -1
    return modes.set_mode_common(sim, v, int(c[1]) if math.isfinite(c[1]) else 0, int(custom))


def _to_mode(ap_mode: int):
    return lambda sim, v, c: modes.request_mode(sim, v, ap_mode)


def _mission_start(sim, v, c) -> int:
    """GCS_MAVLINK_Copter::handle_MAV_CMD_MISSION_START: a first or last item (param1, param2)
    DENIED; AUTO entered -> auto_armed, the mission started or resumed, ACCEPTED; else FAILED.
    Without a mission beyond home, the world-clock start of ``--wait-mission-start`` (shared)."""
    if mission.count(v) <= 1:
        return shared.start_world_clock(sim, v)
    if any(math.isfinite(p) and p != 0 for p in (c[1], c[2])):
        return MAV_RESULT_DENIED
    if modes.request_mode(sim, v, CopterMode.AUTO) != MAV_RESULT_ACCEPTED:
        return MAV_RESULT_FAILED
    v.auto_armed = True
    if v.mission.run is None or v.mission.run.done:
        auto.start(sim, v, max(1, v.mission.current))
    if v.armed:
        sim.request_mission_start(v)
    return MAV_RESULT_ACCEPTED


def _set_mission_current(sim, v, c) -> int:
    """DO_SET_MISSION_CURRENT: FAILED when AP_Mission::set_current_cmd refuses."""
    ok = math.isfinite(c[1]) and mission.set_current(sim, v, int(c[1]))
    missions.send_current(sim, v)
    return MAV_RESULT_ACCEPTED if ok else MAV_RESULT_FAILED


def _set_servo(sim, v, c) -> int:
    """DO_SET_SERVO (ServoRelayEvents::do_set_servo): param1 the output, param2 the PWM; output
    SPRAY_SERVO_CHANNEL is the sprayer's pump (on at >= SPRAY_SERVO_PWM_ON us)."""
    if not (math.isfinite(c[1]) and math.isfinite(c[2])) or not 1 <= int(c[1]) <= 32:
        return MAV_RESULT_FAILED
    if int(c[1]) == SPRAY_SERVO_CHANNEL:
        return shared.set_sprayer(sim, v, c[2] >= SPRAY_SERVO_PWM_ON)
    return MAV_RESULT_ACCEPTED


COMMANDS = dict(shared.COMMANDS)
COMMANDS.update({
    shared.MAV_CMD_COMPONENT_ARM_DISARM: arming.arm_disarm,
    shared.MAV_CMD_NAV_TAKEOFF: arming.takeoff,
    shared.MAV_CMD_NAV_LAND: _to_mode(CopterMode.LAND),
    shared.MAV_CMD_NAV_RETURN_TO_LAUNCH: _to_mode(CopterMode.RTL),
    shared.MAV_CMD_DO_SET_MODE: _set_mode,
    shared.MAV_CMD_DO_REPOSITION: guided.reposition,
    shared.MAV_CMD_MISSION_START: _mission_start,
    shared.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    shared.MAV_CMD_DO_SET_SERVO: _set_servo,
    reboot.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: reboot.ardupilot_reboot,
})


def _handler(command_of):
    return lambda sim, v, msg: shared._run(sim, v, command_of(msg), COMMANDS)


HANDLERS = {"COMMAND_LONG": _handler(shared.command_of_long),
            "COMMAND_INT": _handler(shared.command_of_int)}
