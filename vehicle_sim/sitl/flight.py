"""The vehicle layer over the 2-D world: vertical state and what each mode flies.

The world (eqs 5-7) moves vehicles horizontally at whatever altitude; this layer adds the
vertical axis as a first-order climb, ``vz_cmd = clip(k_z (alt_target - alt), -MPC_Z_VEL_MAX_DN,
MPC_Z_VEL_MAX_UP)`` with ``k_z = 1/s`` and the velocity following ``vz_cmd`` with the same pole
lambda as the horizontal axes.  A vehicle below ``MIN_XY_ALT_M`` holds its horizontal position
(``p_ref = p``): only flying vehicles feed the world their setpoints.
"""
from __future__ import annotations

import math

import numpy as np

from vehicle_sim.sitl import auto
from vehicle_sim.sitl.fence_areas import rtl_destination
from vehicle_sim.sitl.vehicle import (
    LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, MODE_LAND,
    MODE_MISSION, MODE_OFFBOARD, MODE_RTL, MODE_TAKEOFF,
)

__all__ = ["reference", "rtl_reference", "update_heading", "vertical_step", "MIN_XY_ALT_M", "YAW_DIST_MIN_M"]

MIN_XY_ALT_M = 1.0
K_Z = 1.0
ARRIVE_M = 2.0


def rtl_reference(sim, v, p: np.ndarray):
    """RTL (the mode, and ArduCopter's RTL item in AUTO): climb to the return altitude, fly
    home or to the nearest rally point (``fence_areas.rtl_destination``, chosen when the climb
    ends), land there."""
    zero = np.zeros(2)
    spray = v.spray_on
    if v.rtl_phase == 0:                        # climb to the return altitude
        v.alt_target_m = max(v.alt_m, v.params["RTL_RETURN_ALT"])
        if v.alt_m >= v.alt_target_m - 0.5:
            v.rtl_phase = 1
            v.rtl_xy = rtl_destination(sim, v)
        return v.hold_xy.copy(), zero, spray
    if v.rtl_phase == 1:                        # fly back
        if float(np.hypot(*(p - v.rtl_xy))) < ARRIVE_M:
            v.rtl_phase = 2
            v.hold_xy = v.rtl_xy.copy()
        return v.rtl_xy.copy(), zero, spray
    v.alt_target_m = 0.0                        # land there
    return v.rtl_xy.copy(), zero, False


# Heading (ATTITUDE.yaw, GLOBAL_POSITION_INT.hdg, VFR_HUD.heading): a multirotor faces where it
# is going, as ArduCopter's "face next waypoint" (WP_YAW_BEHAVIOR) and PX4's MPC_YAW_MODE 0 turn
# it towards the position target -- and holds its heading once the target is closer than
# YAW_DIST_MIN_M (AC_WPNav's WPNAV_YAW_DIST_MIN, 2 m), so arriving, braking or overshooting
# never flips it.  A velocity command faces along the commanded velocity; a setpoint's own yaw
# (OFFBOARD / GUIDED with yaw) wins.
YAW_DIST_MIN_M = 2.0
YAW_MIN_SPEED_MPS = 1.0


def update_heading(v, p: np.ndarray, p_ref: np.ndarray, v_ff: np.ndarray) -> None:
    sp = v.setpoint
    if v.mode == MODE_OFFBOARD and sp is not None and sp.yaw_rad is not None:
        return                              # the setpoint's yaw (set in reference)
    to_ref = p_ref - p
    if float(np.hypot(*to_ref)) > YAW_DIST_MIN_M:
        v.yaw_rad = math.atan2(to_ref[0], to_ref[1])        # scenario x east, y north
    elif float(np.hypot(*v_ff)) > YAW_MIN_SPEED_MPS:
        v.yaw_rad = math.atan2(v_ff[0], v_ff[1])


def reference(sim, v, p: np.ndarray, dt: float):
    """(p_ref, v_ff, spray) for the next ``dt`` of this vehicle (scenario frame); the heading
    follows (``update_heading``)."""
    p_ref, v_ff, spray = _reference(sim, v, p, dt)
    if v.armed and v.alt_m >= MIN_XY_ALT_M:
        update_heading(v, p, p_ref, v_ff)
    return p_ref, v_ff, spray


def _reference(sim, v, p: np.ndarray, dt: float):
    zero = np.zeros(2)
    w = sim.world
    if w.resources_on and w.docked[v.instance] >= 3:
        # taken by the battery failsafe, or down: the world flies it (its rules,
        # vehicle_sim.world.core), and sitl.resources.after_step drives the vertical axis.  (A swap
        # keeps the mission's setpoint: the world ignores it while swapping, and a swap that
        # ends within a tick flies it for the rest of the tick, as in-process.)
        return p.copy(), zero, False
    if v.mode == MODE_MISSION:                      # AUTO / Mission mode: the executor's
        return auto.reference(sim, v, p, dt)
    if not v.armed or v.alt_m < MIN_XY_ALT_M:
        v.hold_xy = p.copy()
        if v.mode == MODE_OFFBOARD and v.armed and v.setpoint is not None \
                and v.setpoint.alt_m is not None:
            v.alt_target_m = v.setpoint.alt_m
        return p.copy(), zero, False
    spray = v.spray_on
    if v.mode == MODE_OFFBOARD and v.setpoint is not None:
        sp = v.setpoint
        if sp.alt_m is not None:
            v.alt_target_m = sp.alt_m
        if sp.yaw_rad is not None:
            v.yaw_rad = sp.yaw_rad
        if sp.p_ref is not None:
            return sp.p_ref.copy(), sp.v_ff.copy(), spray
        # velocity only: the reference point moves with the commanded velocity
        if v.vel_ref_xy is None:
            v.vel_ref_xy = p.copy()
        ref = v.vel_ref_xy.copy()
        v.vel_ref_xy = ref + sp.v_ff * dt
        return ref, sp.v_ff.copy(), spray
    if v.mode == MODE_RTL:
        return rtl_reference(sim, v, p)
    if v.mode == MODE_LAND:
        v.alt_target_m = 0.0
        return v.hold_xy.copy(), zero, False
    return v.hold_xy.copy(), zero, spray           # HOLD, TAKEOFF


def vertical_step(sim, v, dt: float, lam: float) -> None:
    """Integrate the vertical axis over ``dt`` and update the landed state."""
    if not v.armed:
        v.alt_m, v.vz_mps = 0.0, 0.0
        v.landed_state = LANDED_ON_GROUND
        return
    up, dn = v.params["MPC_Z_VEL_MAX_UP"], v.params["MPC_Z_VEL_MAX_DN"]
    vz_cmd = min(max(K_Z * (v.alt_target_m - v.alt_m), -dn), up)
    k = math.exp(-lam * dt)
    v.vz_mps = vz_cmd + (v.vz_mps - vz_cmd) * k
    v.alt_m = max(0.0, v.alt_m + v.vz_mps * dt)
    if v.alt_m <= 0.0:
        v.vz_mps = max(v.vz_mps, 0.0)
    v.flight_time_s += dt
    # landed state
    if v.alt_m <= 0.05 and v.alt_target_m <= 0.05:
        touched_down(sim, v)
    elif v.mode == MODE_MISSION:
        v.landed_state = auto.landed_state(v)
    elif v.mode in (MODE_LAND,) or (v.mode == MODE_RTL and v.rtl_phase == 2):
        v.landed_state = LANDED_LANDING
    elif v.mode == MODE_TAKEOFF:
        v.landed_state = LANDED_TAKEOFF if v.alt_m > 0.05 else v.landed_state
        if v.alt_m >= v.alt_target_m - 0.5:
            v.landed_state = LANDED_IN_AIR
            v.flavour.takeoff_complete(sim, v)     # PX4: Hold; ArduCopter: stays GUIDED
    elif v.alt_m > 0.3:
        v.landed_state = LANDED_IN_AIR
    # auto-disarm after landing (COM_DISARM_LAND)
    if v.landed_state == LANDED_ON_GROUND and v.landed_since_s is not None:
        delay = v.params["COM_DISARM_LAND"]
        if delay >= 0 and sim.t - v.landed_since_s >= delay:
            sim.disarm(v, "landed")


def touched_down(sim, v) -> None:
    """On the ground from now (once: the time kept for the auto-disarm, "Landing detected")."""
    if v.landed_state != LANDED_ON_GROUND:
        v.landed_state = LANDED_ON_GROUND
        v.landed_since_s = sim.t
        v.statustext(6, "Landing detected")
