"""HEARTBEAT and flight modes, PX4 flavour.

HEARTBEAT: type 2 (quadrotor), autopilot 12 (PX4), base_mode = CUSTOM_MODE_ENABLED (1) |
STABILIZE (16) | GUIDED (8) and AUTO (4) in the auto and offboard modes | SAFETY_ARMED (128);
custom_mode = (main << 16) | (sub << 24).  Modes a vehicle takes: AUTO.LOITER ("Hold",
50593792), OFFBOARD (393216), AUTO.TAKEOFF, AUTO.LAND, AUTO.RTL, AUTO.MISSION (the uploaded
mission, flown by ``vehicle_sim.sitl.auto``; refused without one).  Manual modes are refused
(no RC)."""
from __future__ import annotations

from vehicle_sim.protocol import Px4Mode, px4_mode_name
from vehicle_sim.sitl import auto
from vehicle_sim.sitl.vehicle import (
    LANDED_ON_GROUND, MODE_HOLD, MODE_LAND, MODE_MISSION, MODE_OFFBOARD, MODE_RTL, MODE_TAKEOFF,
)

__all__ = ["heartbeat", "system_status", "request_mode", "enter_if", "enter_mission", "HANDLERS",
           "MAV_RESULT_ACCEPTED", "MAV_RESULT_DENIED", "MAV_RESULT_UNSUPPORTED", "MAV_RESULT_FAILED"]

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 3, 4, 5
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 0, 2, 3, 4
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_TYPE_ONBOARD_CONTROLLER = 18


def base_mode(v) -> int:
    bm = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | 16
    main = (v.mode >> 16) & 0xFF
    if main in (Px4Mode.MAIN_AUTO, Px4Mode.MAIN_OFFBOARD):
        bm |= 8 | 4
    if v.armed:
        bm |= 128
    return bm


def system_status(v) -> int:
    """HEARTBEAT.system_status as both autopilots set it: CRITICAL in a failsafe, else ACTIVE
    when armed, STANDBY when not."""
    return MAV_STATE_CRITICAL if v.failsafe else MAV_STATE_ACTIVE if v.armed else MAV_STATE_STANDBY


def heartbeat(v):
    return v.mav.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base_mode(v), v.mode,
                                  system_status(v))


def enter(sim, v, mode: int) -> None:
    """Switch mode and set up what the mode flies (hold point, targets)."""
    p = sim.position(v)
    if mode != MODE_OFFBOARD:
        v.vel_ref_xy = None
    if mode == MODE_HOLD:
        v.hold_xy = p.copy()
        v.alt_target_m = v.alt_m
    elif mode == MODE_TAKEOFF:
        v.hold_xy = p.copy()
        v.alt_target_m = max(v.alt_target_m, v.alt_m)
    elif mode in (MODE_LAND, MODE_RTL):
        v.hold_xy = p.copy()
        v.rtl_phase = 0
    if mode != v.mode:
        v.failsafe = False if mode == MODE_OFFBOARD else v.failsafe
        v.mode = mode
        v.statustext(6, f"Mode: {px4_mode_name(mode)}")
        sim.send_heartbeat(v)


def enter_if(sim, v, mode: int, ok: bool, why: str | None = None) -> int:
    """``mode`` entered when ``ok`` (ACCEPTED), else DENIED with the STATUSTEXT ``why``."""
    if not ok:
        if why is not None:
            v.statustext(4, why)
        return MAV_RESULT_DENIED
    enter(sim, v, mode)
    return MAV_RESULT_ACCEPTED


def request_mode(sim, v, main: int, sub: int) -> int:
    """A mode change asked by DO_SET_MODE / SET_MODE; returns the MAV_RESULT."""
    if main == Px4Mode.MAIN_OFFBOARD:
        return enter_if(sim, v, MODE_OFFBOARD, sim.setpoint_fresh(v),
                        "Offboard denied: no setpoints streaming")
    if main == Px4Mode.MAIN_AUTO:
        if sub == Px4Mode.SUB_LOITER:
            return enter_if(sim, v, MODE_HOLD, True)
        if sub == Px4Mode.SUB_TAKEOFF:
            return sim.takeoff(v, None)
        if sub == Px4Mode.SUB_LAND:
            return enter_if(sim, v, MODE_LAND, v.armed)
        if sub == Px4Mode.SUB_RTL:
            return enter_if(sim, v, MODE_RTL, v.armed and v.landed_state != LANDED_ON_GROUND,
                            "RTL denied: not flying")
        if sub == Px4Mode.SUB_MISSION:
            return enter_mission(sim, v)
    elif main in (Px4Mode.MAIN_MANUAL, Px4Mode.MAIN_ALTCTL, Px4Mode.MAIN_POSCTL,
                  Px4Mode.MAIN_ACRO, Px4Mode.MAIN_STABILIZED):
        v.statustext(4, "Mode denied: no manual control input")
    return MAV_RESULT_DENIED


def enter_mission(sim, v, first: int | None = None) -> int:
    """Mission mode asked (DO_SET_MODE AUTO.MISSION, MISSION_START with param1 = ``first``): it
    needs an uploaded mission; it resumes at the current item (a valid ``first`` sets it)."""
    s = v.mission
    if not s.items:
        v.statustext(4, "Mission denied: no mission")
        return MAV_RESULT_DENIED
    if first is not None and 0 <= first < len(s.items) and first != s.current:
        s.current, s.run = first, None
    resume = v.mode == MODE_MISSION and s.run is not None and not s.run.done
    enter(sim, v, MODE_MISSION)
    if not resume:
        auto.start(sim, v)
    return MAV_RESULT_ACCEPTED


def handle_set_mode(sim, v, msg) -> None:
    """Legacy SET_MODE (no ACK, as in PX4): custom_mode carries main/sub."""
    if not (msg.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
        return
    request_mode(sim, v, (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF)


def handle_heartbeat(sim, v, msg) -> None:
    """A client's heartbeat tells us where it is (already recorded as the peer) and what it is:
    a companion computer (MAV_TYPE_ONBOARD_CONTROLLER) gets PX4's onboard-link treatment, the
    lockstep tick observation without the GCS streams (server.Sim._lockstep_tick)."""
    p = v.peers.get(v.reply_to)
    if p is not None:
        p.onboard = msg.type == MAV_TYPE_ONBOARD_CONTROLLER


HANDLERS = {"SET_MODE": handle_set_mode, "HEARTBEAT": handle_heartbeat}
