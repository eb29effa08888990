"""The PX4 flavour: the capability modules ``modes``, ``commands``, ``params``, ``missions``,
``setpoints``, ``telemetry`` and ``geofence`` put together (docs/sitl.md, the table of
behaviours per autopilot)."""
from __future__ import annotations

from vehicle_sim.sitl import (
    commands, ftp, geofence, missions, modes, params, px4_mission, resources, setpoints, telemetry,
)
from vehicle_sim.sitl.flavour import Flavour
from vehicle_sim.sitl.vehicle import LANDED_IN_AIR, MODE_HOLD, MODE_LAND, MODE_RTL

__all__ = ["FLAVOUR"]


def boot(sim, v, airborne: bool) -> None:
    v.params = params.Params(sim.mission_physics, v.sysid, 0.0 if sim.lockstep else sim.speedup)
    resources.install(v.params, resources.px4_rows(sim.scenario, sim.mission_physics),
                      drop=resources.old_rows(sim.scenario))
    telemetry.init_streams(v)
    v.mission = px4_mission.new_store()
    if sim.world.battery_spec is not None:
        v.default_intervals[147] = v.intervals[147] = 2.0   # PX4: BATTERY_STATUS at 0.5 Hz
    v.mode = MODE_HOLD                  # PX4 boots in Hold (AUTO.LOITER)
    if airborne:
        v.armed, v.alt_m = True, sim.physics.altitude_m
        v.alt_target_m, v.landed_state = v.alt_m, LANDED_IN_AIR


def step_checks(sim, v) -> None:
    setpoints.check_failsafe(sim, v)
    geofence.check(sim, v)
    missions.update(sim, v)


def takeoff_complete(sim, v) -> None:
    v.statustext(6, "Takeoff complete, Hold")
    modes.enter(sim, v, MODE_HOLD)


_handlers: dict = {}
for _mod in (modes, commands, params, missions, setpoints, telemetry, ftp):
    _handlers.update(_mod.HANDLERS)

def battery_failsafe(sim, v, rtl: bool) -> None:
    """PX4's low-battery failsafe action: RTL or Land, announced as commander does."""
    v.statustext(2, "Failsafe: battery, " + ("returning to launch" if rtl else "landing"))
    modes.enter(sim, v, MODE_RTL if rtl else MODE_LAND)


FLAVOUR = Flavour(name="px4", handlers=_handlers, heartbeat=modes.heartbeat, boot=boot,
                  step_checks=step_checks, takeoff_complete=takeoff_complete,
                  armed_text="Armed", disarmed_text="Disarmed ({why})",
                  battery_failsafe=battery_failsafe, mission=px4_mission.RULES, answers_mavlink1=True)
