"""The ArduCopter flavour: a simulated multirotor that behaves as ArduCopter does towards its
ground stations and companion computers (docs/sitl.md, the table of behaviours per autopilot).

One module per capability, as MAVSDK splits plugins: ``modes`` (HEARTBEAT, mode numbers,
SET_MODE / DO_SET_MODE), ``arming`` (arm, disarm, GUIDED takeoff), ``guided`` (position and
velocity targets, GUID_TIMEOUT, DO_REPOSITION, guided mission items), ``failsafe`` (GCS failsafe,
fence), ``mission`` (the mission protocol, home as item 0), ``auto`` (how AUTO flies it), ``params`` (ArduCopter's names, units and encoding), ``streams`` (nothing until asked,
AUTOPILOT_VERSION), ``commands`` (the COMMAND_ACK table).  The flight model underneath (eqs 5-7,
the vertical axis, sensing) is the shared one.
"""
from __future__ import annotations

from vehicle_sim.protocol import CopterMode
from vehicle_sim.sitl import ftp, missions, params as shared_params, resources, telemetry
from vehicle_sim.sitl.ardupilot import (
    auto, commands, failsafe, guided, lists, mission, modes, params, streams,
)
from vehicle_sim.sitl.flavour import Flavour
from vehicle_sim.sitl.vehicle import LANDED_IN_AIR, MODE_HOLD, MODE_OFFBOARD

__all__ = ["FLAVOUR"]


def boot(sim, v, airborne: bool) -> None:
    v.params = params.ardupilot_params(sim, v)
    resources.install(v.params, resources.ardupilot_rows(sim.scenario, sim.mission_physics),
                      drop=resources.old_rows(sim.scenario))
    telemetry.init_streams(v, streams.DEFAULT_INTERVALS_S)
    v.mission = mission.new_store()
    v.ap_mode, v.mode = CopterMode.STABILIZE, MODE_HOLD     # ArduCopter boots in STABILIZE
    if airborne:            # the SITL shortcut: armed, hovering in LOITER at the flight altitude
        v.armed, v.alt_m = True, sim.physics.altitude_m
        v.alt_target_m, v.landed_state = v.alt_m, LANDED_IN_AIR
        v.ap_mode, v.auto_armed = CopterMode.LOITER, True


def step_checks(sim, v) -> None:
    guided.check_timeout(sim, v)
    failsafe.check(sim, v)
    mission.update(sim, v)


def takeoff_complete(sim, v) -> None:
    """The GUIDED takeoff reached its altitude: hold there, still in GUIDED."""
    v.mode = MODE_OFFBOARD
    v.setpoint = None
    v.hold_xy = sim.position(v).copy()


def handle_mission_item(sim, v, msg) -> None:
    """GCS_MAVLINK::handle_mission_item: current 2 is a GUIDED "fly to", 3 an altitude change;
    anything else an upload's item."""
    mt = int(getattr(msg, "mission_type", 0) or 0)
    if msg.current in (2, 3):
        guided.handle_mission_item(sim, v, msg)
    elif mt in v.mission.other:
        lists.handle_item(sim, v, msg)      # a fence or rally upload's item
    elif mt == 0:
        mission.handle_item(sim, v, msg)
    # another type: no protocol object (get_prot_for_mission_type), nothing done


_handlers: dict = {}
for _mod in (shared_params, missions, mission, telemetry, modes, commands, guided, ftp):
    _handlers.update(_mod.HANDLERS)
_handlers.update(MISSION_ITEM=handle_mission_item, MISSION_ITEM_INT=handle_mission_item)

FLAVOUR = Flavour(name="ardupilot", handlers=_handlers, heartbeat=modes.heartbeat, boot=boot,
                  step_checks=step_checks, takeoff_complete=takeoff_complete,
                  armed_text="Arming motors", disarmed_text="Disarming motors",
                  autopilot_version=streams.autopilot_version,
                  ekf_status_report=streams.ekf_status_report,
                  battery_failsafe=failsafe.battery_failsafe, mission=auto.RULES,
                  sensor_bits=streams.sensor_bits)
