"""Arming, disarming and the GUIDED takeoff, ArduCopter flavour (docs/sitl.md, rows "arming" to
"takeoff").

COMPONENT_ARM_DISARM (400): arm in a mode that allows arming (Mode::allows_arming), pre-arm checks
with ARMING_CHECK != 0, param2 = 2989 forces it (magic_force_arm_value); disarm FAILED in the air
unless param2 = 21196 (magic_force_disarm_value).  NAV_TAKEOFF (22): only in GUIDED, armed, on the
ground, param7 metres above home and above the current altitude
(GCS_MAVLINK_Copter::handle_MAV_CMD_NAV_TAKEOFF, Mode::do_user_takeoff); the vehicle climbs at
WPNAV_SPEED_UP and then holds there, still in GUIDED.
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import CopterMode
from vehicle_sim.sitl.ardupilot import failsafe
from vehicle_sim.sitl.ardupilot.modes import ARMABLE
from vehicle_sim.sitl.modes import MAV_RESULT_ACCEPTED, MAV_RESULT_FAILED
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND, MODE_TAKEOFF

__all__ = ["arm_disarm", "takeoff", "FORCE_ARM", "FORCE_DISARM"]

FORCE_ARM, FORCE_DISARM = 2989, 21196


def _arm_refusal(sim, v) -> str | None:
    """Why ArduCopter would refuse to arm (the mode, then the pre-arm checks, which ARMING_CHECK
    = 0 skips), or None."""
    if v.ap_mode not in ARMABLE and not (v.ap_mode == CopterMode.AUTO and
                                         int(v.params["AUTO_OPTIONS"]) & 1):
        return "Arm: Mode not armable"
    if v.failsafe:                      # AP_Arming_Copter::gcs_failsafe_check (even without checks)
        return "PreArm: GCS failsafe on"
    if int(v.params["ARMING_CHECK"]) == 0:
        return None
    if failsafe.fence_enabled(v) and failsafe.fence_breach(sim, v) is not None:
        return "PreArm: vehicle outside fence"
    if sim.battery_fraction(v) <= 0.0:
        return "PreArm: Battery below minimum arming capacity"
    return None


def arm_disarm(sim, v, c) -> int:
    forced = math.isfinite(c[2]) and int(round(c[2])) in (FORCE_ARM, FORCE_DISARM)
    if c[1] >= 0.5:
        if v.armed:
            return MAV_RESULT_ACCEPTED
        why = None if forced else _arm_refusal(sim, v)
        if why is not None:
            v.statustext(2, why)        # check_failed: CRITICAL
            return MAV_RESULT_FAILED
        sim.arm(v)
        v.auto_armed = False            # set_auto_armed(false) on disarm: a new arming starts low
        v.landed_since_s = sim.t        # DISARM_DELAY counts from arming while on the ground
        return MAV_RESULT_ACCEPTED
    if not v.armed:
        return MAV_RESULT_ACCEPTED
    if v.landed_state != LANDED_ON_GROUND and not forced:
        return MAV_RESULT_FAILED        # AP_Arming_Copter::disarm: not landed
    sim.disarm(v, "commanded")
    return MAV_RESULT_ACCEPTED


def takeoff(sim, v, c) -> int:
    alt = c[7]
    if v.ap_mode != CopterMode.GUIDED or not v.armed or v.landed_state != LANDED_ON_GROUND or \
            not math.isfinite(alt) or alt <= v.alt_m:
        return MAV_RESULT_FAILED
    v.hold_xy = sim.position(v).copy()
    v.setpoint = None
    v.mode = MODE_TAKEOFF               # the shared climb; ap_mode stays GUIDED
    v.alt_target_m = float(alt)
    v.landed_since_s = None
    v.auto_armed = True                 # Mode::do_user_takeoff: copter.set_auto_armed(true)
    return MAV_RESULT_ACCEPTED
