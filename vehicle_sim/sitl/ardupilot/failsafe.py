"""ArduCopter's GCS failsafe and fence (docs/sitl.md, rows "GCS failsafe" and "geofence").

GCS failsafe (ArduCopter/events.cpp failsafe_gcs_check; FS_GCS_ENABLE default 0 = off): armed,
once SYSID_MYGCS's HEARTBEAT has been seen, FS_GCS_TIMEOUT sim seconds without one -> a landed
vehicle disarms, a flying one does FS_GCS_ENABLE: 1 RTL, 2 RTL (continue in AUTO: we have no
AUTO), 3 SmartRTL or RTL -> RTL, 4 SmartRTL or LAND -> LAND, 5 LAND, 6 DO_LAND_START or RTL ->
RTL.  "GCS Failsafe Cleared" when the heartbeat is back (the mode is not restored).

Fence (libraries/AC_Fence; FENCE_ENABLE default 0): FENCE_TYPE bits 1 max altitude, 2 circle
around home, 4 polygon (the inclusion and exclusion areas uploaded as mission_type 1, or the area
as if uploaded).  On a breach, armed: landed -> disarm, flying
-> FENCE_ACTION: 0 report only, 1 RTL (or LAND), 2 LAND, 3 SmartRTL -> RTL, 4 BRAKE, 5 SmartRTL
or LAND -> LAND.
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import CopterMode
from vehicle_sim.sitl import gps
from vehicle_sim.sitl.ardupilot import modes
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND

__all__ = ["check", "fence_enabled", "fence_breach"]

_FS_GCS_MODE = {1: CopterMode.RTL, 2: CopterMode.RTL, 3: CopterMode.RTL, 4: CopterMode.LAND,
                5: CopterMode.LAND, 6: CopterMode.RTL}
_FENCE_MODE = {1: CopterMode.RTL, 2: CopterMode.LAND, 3: CopterMode.RTL, 4: CopterMode.BRAKE,
               5: CopterMode.LAND}


def fence_enabled(v) -> bool:
    return int(v.params["FENCE_ENABLE"]) != 0


def fence_breach(sim, v) -> str | None:
    kinds = int(v.params["FENCE_TYPE"])
    p = sim.position(v)
    if kinds & 1 and v.alt_m > v.params["FENCE_ALT_MAX"]:
        return "Alt"
    if kinds & 2 and math.hypot(*(p - v.home_xy)) > v.params["FENCE_RADIUS"]:
        return "Circle"
    if kinds & 4 and _outside_polygons(sim, v, float(p[0]), float(p[1])):
        return "Polygon"
    return None


def _outside_polygons(sim, v, x: float, y: float) -> bool:
    """FENCE_TYPE's polygon bit: the uploaded inclusion / exclusion areas (mission_type 1), or,
    with none uploaded, the scenario's area as the polygon a ground station would upload."""
    areas = v.mission.areas
    return areas.breached(x, y) if areas is not None else not sim.inside_area(x, y)


def _react(sim, v, ap_mode: int) -> None:
    if v.landed_state == LANDED_ON_GROUND:   # landed: ArduCopter disarms instead
        sim.disarm(v, "failsafe")
    else:
        modes.enter(sim, v, ap_mode)


def _gcs(sim, v) -> None:
    """failsafe_gcs_on_event: disarmed, it only says so; landed, it disarms; flying, the
    action.  Texts as Copter::announce_failsafe and failsafe_gcs_off_event word them."""
    action = int(v.params["FS_GCS_ENABLE"])
    if action == 0 or v.gcs_heartbeat_s is None:
        return
    lost = sim.t - v.gcs_heartbeat_s > v.params["FS_GCS_TIMEOUT"]
    if lost and not v.failsafe:
        v.failsafe = True
        if not v.armed:
            v.statustext(4, "GCS Failsafe")
        elif v.landed_state == LANDED_ON_GROUND:
            v.statustext(4, "GCS Failsafe - Disarming")
            sim.disarm(v, "GCS failsafe")
        else:
            v.statustext(4, "GCS Failsafe")
            _react(sim, v, _FS_GCS_MODE.get(action, CopterMode.RTL))
    elif not lost and v.failsafe:
        v.failsafe = False
        v.statustext(4, "GCS Failsafe Cleared")


def _fence(sim, v) -> None:
    why = fence_breach(sim, v) if fence_enabled(v) and v.armed else None
    if not v.new_breach(why):
        return
    v.statustext(2, f"Fence Breached: {why}")
    action = int(v.params["FENCE_ACTION"])
    if action != 0:
        _react(sim, v, _FENCE_MODE.get(action, CopterMode.RTL))


def ekf_check(sim, v) -> None:
    """Copter::ekf_check and failsafe_ekf_event (ArduCopter/ekf_check.cpp) for a lost GPS
    (sitl.gps): EKF_CHECK_S of failed checks once the EKF has given the position up -> "EKF
    variance", then, armed in a mode that needs a position (or FS_EKF_ACTION 3), LAND
    (FS_EKF_ACTION 2: AltHold, which without a pilot is refused here, so LAND as the source falls
    back); the fix back: as long again of passing checks, then "EKF Failsafe Cleared"."""
    g = v.gps_loss
    if g is None:
        return
    if v.gps_fix_back:
        if not g.reacted or sim.t - g.good_since_s >= gps.EKF_CHECK_S - 1e-9:
            if g.reacted:
                v.statustext(2, "EKF Failsafe Cleared")
            gps.clear(v)
        return
    if g.reacted or v.params["FS_EKF_THRESH"] <= 0:
        return
    if sim.t - g.since_s < gps.DEAD_RECKON_S["ardupilot"] + gps.EKF_CHECK_S - 1e-9:
        return
    g.reacted = True
    v.statustext(2, "EKF variance")
    action = int(v.params["FS_EKF_ACTION"])
    if not v.armed or (v.ap_mode not in gps.COPTER_NEEDS_POSITION and action != 3):
        return
    if v.ap_mode != CopterMode.LAND and \
            (action != 2 or modes.request_mode(sim, v, CopterMode.ALT_HOLD) != 0):
        modes.enter(sim, v, CopterMode.LAND)
    name = "LAND" if v.ap_mode == CopterMode.LAND else "ALT_HOLD"
    v.statustext(2, f"EKF Failsafe: changed to {name} Mode")


def check(sim, v) -> None:
    _gcs(sim, v)
    _fence(sim, v)
    ekf_check(sim, v)


def battery_failsafe(sim, v, rtl: bool) -> None:
    """ArduCopter's battery failsafe action (BATT_FS_LOW_ACT / BATT_FS_CRT_ACT): RTL or LAND."""
    v.statustext(2, "Battery Failsafe: " + ("RTL" if rtl else "LAND"))
    modes.enter(sim, v, CopterMode.RTL if rtl else CopterMode.LAND)
