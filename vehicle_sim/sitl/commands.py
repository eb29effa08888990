"""COMMAND_LONG / COMMAND_INT -> COMMAND_ACK, PX4 flavour.

Every command addressed to this vehicle (target_system = its sysid or 0, target_component 1 or
0) gets exactly one COMMAND_ACK: ACCEPTED, DENIED (understood but not now, with a STATUSTEXT
saying why), FAILED (tried and could not), or UNSUPPORTED (unknown command).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle_sim.protocol import SPRAY_ACTUATOR_INDEX, Px4Mode, geodetic_to_ned, ned_to_scenario
from vehicle_sim.sitl import missions, modes, reboot, telemetry
from vehicle_sim.sitl.modes import (
    MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, MAV_RESULT_UNSUPPORTED,
)
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND, MODE_HOLD, MODE_LAND, MODE_MISSION

__all__ = ["Command", "COMMANDS", "HANDLERS", "set_sprayer"]

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_HOME = 179
MAV_CMD_DO_SET_ACTUATOR = 187
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_SERVO = 183
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_GET_MESSAGE_INTERVAL = 510
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
FORCE_MAGIC = 21196


@dataclass(frozen=True)
class Command:
    """COMMAND_LONG and COMMAND_INT in one shape (COMMAND_INT's x/y as degE7 integers)."""
    command: int
    params: tuple          # param1..param7
    is_int: bool
    src_system: int
    src_component: int
    frame: int = 0         # COMMAND_INT's frame (COMMAND_LONG: 0)

    def __getitem__(self, i: int) -> float:   # 1-based, as the MAVLink spec numbers them
        return self.params[i - 1]


def _arm(sim, v, c: Command) -> int:
    force = int(round(c[2])) == FORCE_MAGIC if math.isfinite(c[2]) else False
    if c[1] >= 0.5:
        if v.armed:
            return MAV_RESULT_ACCEPTED
        if v.mode not in (MODE_HOLD, modes.MODE_OFFBOARD, MODE_MISSION) and not force:
            v.statustext(4, "Arming denied: not in Hold, Offboard or Mission")
            return MAV_RESULT_DENIED
        if v.mode == modes.MODE_OFFBOARD and not sim.setpoint_fresh(v) and not force:
            v.statustext(4, "Arming denied: offboard not streaming")
            return MAV_RESULT_DENIED
        sim.arm(v)
        return MAV_RESULT_ACCEPTED
    if not v.armed:
        return MAV_RESULT_ACCEPTED
    if v.landed_state != LANDED_ON_GROUND and not force:
        v.statustext(4, "Disarming denied: not landed")
        return MAV_RESULT_DENIED
    sim.disarm(v, "commanded")
    return MAV_RESULT_ACCEPTED


def _takeoff(sim, v, c: Command) -> int:
    return sim.takeoff(v, c[7] if math.isfinite(c[7]) else None)


def _land(sim, v, c: Command) -> int:
    return modes.enter_if(sim, v, MODE_LAND, v.armed, "Land denied: disarmed")


def _rtl(sim, v, c: Command) -> int:
    return modes.request_mode(sim, v, Px4Mode.MAIN_AUTO, Px4Mode.SUB_RTL)


def _set_mode(sim, v, c: Command) -> int:
    if not (int(c[1]) & modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
        return MAV_RESULT_UNSUPPORTED     # only custom (PX4) modes are meaningful here
    return modes.request_mode(sim, v, int(c[2]), int(c[3]) if math.isfinite(c[3]) else 0)


def _to_scenario(sim, c: Command, alt_amsl: float):
    """The command's latitude and longitude (params 5, 6; degE7 in COMMAND_INT) at ``alt_amsl``
    in the scenario frame, (x, y, up); None when they are not finite."""
    lat, lon = (c[5] / 1e7, c[6] / 1e7) if c.is_int else (c[5], c[6])
    if not (math.isfinite(lat) and math.isfinite(lon)):
        return None
    h = sim.home
    return ned_to_scenario(*geodetic_to_ned(lat, lon, alt_amsl, h[0], h[1], h[2]))


def _reposition(sim, v, c: Command) -> int:
    """DO_REPOSITION (MAVProxy's ``guided LAT LON ALT``): fly there and hold (PX4: Hold mode)."""
    if not v.armed or v.landed_state == LANDED_ON_GROUND:
        v.statustext(4, "Reposition denied: not flying")
        return MAV_RESULT_DENIED
    target = _to_scenario(sim, c, c[7] if math.isfinite(c[7]) else sim.home[2] + v.alt_m)
    if target is None:
        return MAV_RESULT_DENIED
    x, y, up = target
    if not sim.inside_area(x, y):
        v.statustext(4, "Reposition denied: outside the area")
        return MAV_RESULT_DENIED
    modes.enter(sim, v, MODE_HOLD)
    v.hold_xy[:] = (x, y)
    v.alt_target_m = max(up, 1.0)
    return MAV_RESULT_ACCEPTED


def _set_home(sim, v, c: Command) -> int:
    if c[1] >= 0.5:
        v.home_xy = sim.position(v).copy()
    else:
        target = _to_scenario(sim, c, sim.home[2])
        if target is None or not sim.inside_area(target[0], target[1]):
            return MAV_RESULT_DENIED
        v.home_xy[:] = target[:2]
    telemetry.send_message(sim, v, "HOME_POSITION")
    return MAV_RESULT_ACCEPTED


def set_sprayer(sim, v, on: bool) -> int:
    """Sprayer on or off (the command's and a mission item's effect): MAV_RESULT."""
    if not on:
        v.spray_on = False
        return MAV_RESULT_ACCEPTED
    if not v.armed or v.landed_state == LANDED_ON_GROUND:
        v.statustext(4, "Spray denied: not flying")
        return MAV_RESULT_DENIED
    if sim.world.water_spec is None and sim.water_left_fraction(v) <= 0.0:
        # (with a [water] table the command is taken, as a firmware takes any actuator command:
        # the world's empty tank sprays nothing, and a refilled one sprays again)
        v.statustext(3, "Spray failed: water tank empty")
        return MAV_RESULT_FAILED
    v.spray_on = True
    return MAV_RESULT_ACCEPTED


def _actuator(sim, v, c: Command) -> int:
    """DO_SET_ACTUATOR, actuator set 0 (param7), actuator 1 (param1) = sprayer: > 0.5 on, else
    off, NaN leaves it unchanged."""
    if int(c[7]) != 0 if math.isfinite(c[7]) else False:
        return MAV_RESULT_DENIED
    value = c[SPRAY_ACTUATOR_INDEX]
    if not math.isfinite(value):
        return MAV_RESULT_ACCEPTED
    return set_sprayer(sim, v, value > 0.5)


def _mission_start(sim, v, c: Command) -> int:
    """MISSION_START: with an uploaded mission, Mission mode from item param1 (commander's
    VEHICLE_CMD_MISSION_START; MAVLink: param1 = first item).  Without one (the mission layer's
    use) it only starts the world's clock of a simulator held with ``wait_mission_start``
    (ACCEPTED once armed and in the air; a no-op ACCEPTED when the clock already runs)."""
    if v.mission.items:
        first = int(c[1]) if math.isfinite(c[1]) and c[1] >= 0 else None
        result = modes.enter_mission(sim, v, first)
        if result == MAV_RESULT_ACCEPTED and v.armed:
            sim.request_mission_start(v)
        return result
    return start_world_clock(sim, v)


def start_world_clock(sim, v) -> int:
    """MISSION_START without a mission to fly: the world clock of ``wait_mission_start``."""
    if not v.armed or v.landed_state == LANDED_ON_GROUND:
        v.statustext(4, "Mission start denied: not flying")
        return MAV_RESULT_DENIED
    sim.request_mission_start(v)
    return MAV_RESULT_ACCEPTED


def _set_mission_current(sim, v, c: Command) -> int:
    """DO_SET_MISSION_CURRENT (224): param1 the item (ours: DENIED out of range)."""
    seq = int(c[1]) if math.isfinite(c[1]) else -1
    return MAV_RESULT_ACCEPTED if missions.set_current(sim, v, seq) else MAV_RESULT_DENIED


COMMANDS = {
    MAV_CMD_COMPONENT_ARM_DISARM: _arm,
    MAV_CMD_NAV_TAKEOFF: _takeoff,
    MAV_CMD_NAV_LAND: _land,
    MAV_CMD_NAV_RETURN_TO_LAUNCH: _rtl,
    MAV_CMD_DO_SET_MODE: _set_mode,
    MAV_CMD_DO_REPOSITION: _reposition,
    MAV_CMD_DO_SET_HOME: _set_home,
    MAV_CMD_DO_SET_ACTUATOR: _actuator,
    MAV_CMD_MISSION_START: _mission_start,
    MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    MAV_CMD_SET_MESSAGE_INTERVAL: lambda sim, v, c: telemetry.set_interval(sim, v, int(c[1]), c[2]),
    MAV_CMD_GET_MESSAGE_INTERVAL: lambda sim, v, c: telemetry.report_interval(sim, v, int(c[1])),
    MAV_CMD_REQUEST_MESSAGE: lambda sim, v, c: telemetry.request_message(sim, v, int(c[1])),
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:      # AUTOPILOT_VERSION
        lambda sim, v, c: telemetry.request_message(sim, v, 148),
    reboot.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: reboot.px4_reboot,
}


def _run(sim, v, c: Command, table: dict | None = None) -> None:
    handler = (COMMANDS if table is None else table).get(c.command)
    result = MAV_RESULT_UNSUPPORTED if handler is None else handler(sim, v, c)
    v.send(v.mav.command_ack_encode(c.command, result, 0, 0, c.src_system, c.src_component))
    telemetry.flush_deferred(sim, v)   # messages a command asked for go after its ACK


def command_of_long(msg) -> Command:
    params = tuple(getattr(msg, f"param{k}") for k in range(1, 8))
    return Command(msg.command, params, False, msg.get_srcSystem(), msg.get_srcComponent())


def command_of_int(msg) -> Command:
    params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
    return Command(msg.command, params, True, msg.get_srcSystem(), msg.get_srcComponent(),
                   msg.frame)


HANDLERS = {"COMMAND_LONG": lambda sim, v, msg: _run(sim, v, command_of_long(msg)),
            "COMMAND_INT": lambda sim, v, msg: _run(sim, v, command_of_int(msg))}
