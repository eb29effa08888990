"""The PX4 flavour: the capability modules ``modes``, ``commands``, ``params``, ``missions``,
``setpoints``, ``telemetry`` and ``geofence`` put together (docs/sitl.md, the table of
behaviours per autopilot)."""
from __future__ import annotations

from vehicle_sim.sitl import (
    commands, ftp, geofence, gps, missions, modes, params, px4_mission, resources, setpoints,
    telemetry,
)
from vehicle_sim.sitl.flavour import Flavour
from vehicle_sim.sitl.vehicle import (
    LANDED_IN_AIR, LANDED_ON_GROUND, MODE_HOLD, MODE_LAND, MODE_OFFBOARD, MODE_RTL,
)

__all__ = ["FLAVOUR"]


def boot(sim, v, airborne: bool) -> None:
    v.params = params.Params(sim.mission_physics, v.sysid, 0.0 if sim.lockstep else sim.speedup)
    resources.install(v.params, resources.px4_rows(sim.scenario, sim.mission_physics),
                      drop=resources.old_rows(sim.scenario))
    telemetry.init_streams(v)
    v.mission = missions.new_store()
    if sim.world.battery_spec is not None:
        v.default_intervals[147] = v.intervals[147] = 2.0   # PX4: BATTERY_STATUS at 0.5 Hz
    v.mode = MODE_HOLD                  # PX4 boots in Hold (AUTO.LOITER)
    if airborne:
        v.armed, v.alt_m = True, sim.physics.altitude_m
        v.alt_target_m, v.landed_state = v.alt_m, LANDED_IN_AIR


def gps_fallback(sim, v) -> None:
    """PX4's mode fallback without a position (commander's Failsafe::checkModeFallback, for a
    lost GPS, sitl.gps): flying in a mode that needs one, Descend (shown as AUTO.LAND), again
    at every check while the position is invalid; the fix back: the fallback ends and the
    mode it replaced resumes if the vehicle still flies (Offboard only with fresh setpoints)."""
    g = v.gps_loss
    if g is None:
        return
    flying = v.armed and v.landed_state != LANDED_ON_GROUND
    if v.gps_fix_back:
        if g.intended_mode is not None and flying:
            back = g.intended_mode
            if back == MODE_OFFBOARD and not sim.setpoint_fresh(v):
                back = MODE_HOLD
            modes.enter(sim, v, back)
        gps.clear(v)
        return
    if not gps.position_lost(sim, v) or not flying or v.mode == MODE_LAND:
        return
    g.intended_mode = v.mode
    if not g.reacted:
        v.statustext(2, "Failsafe: no position estimate, descending")
    g.reacted = True
    modes.enter(sim, v, MODE_LAND)


def step_checks(sim, v) -> None:
    setpoints.check_failsafe(sim, v)
    geofence.check(sim, v)
    gps_fallback(sim, v)
    missions.update(sim, v)


def takeoff_complete(sim, v) -> None:
    v.statustext(6, "Takeoff complete, Hold")
    modes.enter(sim, v, MODE_HOLD)


def battery_failsafe(sim, v, rtl: bool) -> None:
    """PX4's low-battery failsafe action: RTL or Land, announced as commander does."""
    v.statustext(2, "Failsafe: battery, " + ("returning to launch" if rtl else "landing"))
    modes.enter(sim, v, MODE_RTL if rtl else MODE_LAND)


_handlers = {name: handler for mod in (modes, commands, params, missions, setpoints, telemetry, ftp)
             for name, handler in mod.HANDLERS.items()}
FLAVOUR = Flavour(name="px4", handlers=_handlers, heartbeat=modes.heartbeat, boot=boot,
                  step_checks=step_checks, takeoff_complete=takeoff_complete,
                  armed_text="Armed", disarmed_text="Disarmed ({why})",
                  autopilot_version=telemetry.px4_autopilot_version,
                  ekf_status_report=lambda sim, v: [], sensor_bits=telemetry.px4_sensor_bits,
                  battery_failsafe=battery_failsafe, mission=px4_mission.RULES, answers_mavlink1=True)
