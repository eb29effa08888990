"""ArduCopter's parameters: its names, units (cm, cm/s!) and types, values sent C-cast.

ArduPilot sends every parameter's value as a float (an integer converted, not its bytes:
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST's meaning) with the MAV_PARAM_TYPE of its AP_Param
(AP_Int8 -> INT8, AP_Int16 -> INT16, AP_Int32 -> INT32, AP_Float -> REAL32).  Defaults as
ArduCopter ships them (ArduCopter/Parameters.cpp, libraries/AC_WPNav/AC_WPNav.cpp,
libraries/AC_Fence/AC_Fence.cpp; see the table in docs/sitl.md).

The shared vehicle layer reads PX4 names (``flight``: MPC_Z_VEL_MAX_UP/DN, RTL_RETURN_ALT,
COM_DISARM_LAND); ``ALIASES`` maps them onto ArduCopter's parameter and unit.
"""
from __future__ import annotations

from vehicle_sim.sitl.params import INT8, INT16, INT32, REAL32, Params, world_rows
from vehicle_sim.sitl.vehicle import LANDED_LANDING

__all__ = ["ardupilot_params"]


def _rows(physics, sysid: int, speedup: float) -> list:
    p = physics
    return [
        ("SYSID_THISMAV", sysid, INT16, False),
        ("SYSID_MYGCS", 255, INT16, True),           # the GCS whose HEARTBEAT counts (failsafe)
        ("FRAME_CLASS", 1, INT8, False),             # 1 = quad
        ("ARMING_CHECK", 1, INT32, True),            # 1 = all checks
        ("DISARM_DELAY", 10, INT8, True),            # s on the ground armed before disarming, 0 = never
        ("GUID_TIMEOUT", 3.0, REAL32, True),         # s: velocity targets in GUIDED time out
        ("AUTO_OPTIONS", 0, INT32, True),            # bits: 1 arming in AUTO, 2 AUTO takeoff without throttle
        ("FS_GCS_ENABLE", 0, INT8, True),            # GCS failsafe: 0 off, 1 RTL, 5 LAND, ...
        ("FS_GCS_TIMEOUT", 5.0, REAL32, True),       # s without SYSID_MYGCS's HEARTBEAT
        ("FS_EKF_ACTION", 1, INT8, True),            # EKF failsafe: 1 LAND, 2 AltHold, 3 LAND even in STABILIZE
        ("FS_EKF_THRESH", 0.8, REAL32, True),        # EKF check threshold; 0 disables it (sitl.gps)
        ("RTL_ALT", 1500, INT32, True),              # cm: return altitude (min)
        ("WPNAV_SPEED", p.cruise_speed_mps * 100.0, REAL32, False),   # cm/s: V0 of eq 6 (shared)
        ("WPNAV_SPEED_UP", 250.0, REAL32, True),     # cm/s climb
        ("WPNAV_SPEED_DN", 150.0, REAL32, True),     # cm/s descent
        ("WPNAV_RADIUS", 200.0, REAL32, True),       # cm: waypoint radius (AC_WPNav default)
        ("LAND_SPEED", 50, INT16, True),             # cm/s: final descent
        ("LAND_ALT_LOW", 1000, INT16, True),         # cm: below this LAND descends at LAND_SPEED
        ("FENCE_ENABLE", 0, INT8, True),             # the fence is off unless enabled
        ("FENCE_TYPE", 7, INT8, True),               # bits: 1 max alt, 2 circle, 4 polygon (the area)
        ("FENCE_ACTION", 1, INT8, True),             # 0 report, 1 RTL or land, 2 land, 4 brake ...
        ("FENCE_ALT_MAX", 100.0, REAL32, True),      # m
        ("FENCE_RADIUS", 300.0, REAL32, True),       # m, circle around home
        ("FENCE_MARGIN", 2.0, REAL32, True),         # m
        ("SIM_SPEEDUP", speedup, REAL32, False),
        # the shared world's model (read-only mirrors, as the PX4 flavour's)
        ("SIM_LAMBDA", p.lam, REAL32, False),
        ("SIM_TAU_M", p.tau_m, REAL32, False),
        *world_rows(p),
    ]


def _descent_mps(prm) -> float:
    """WPNAV_SPEED_DN, or LAND_SPEED in the last LAND_ALT_LOW of a landing (ArduCopter's
    land_run_vertical_control)."""
    v = prm.owner
    if v is not None and v.landed_state == LANDED_LANDING and v.alt_m * 100.0 < prm["LAND_ALT_LOW"]:
        return prm["LAND_SPEED"] / 100.0
    return prm["WPNAV_SPEED_DN"] / 100.0


ALIASES = {
    "MPC_Z_VEL_MAX_UP": lambda prm: prm["WPNAV_SPEED_UP"] / 100.0,
    "MPC_Z_VEL_MAX_DN": _descent_mps,
    "RTL_RETURN_ALT": lambda prm: prm["RTL_ALT"] / 100.0,
    "COM_DISARM_LAND": lambda prm: prm["DISARM_DELAY"] if prm["DISARM_DELAY"] > 0 else -1.0,
}


def ardupilot_params(sim, v) -> Params:
    prm = Params(sim.mission_physics, v.sysid, 0.0, encoding="c_cast", aliases=ALIASES,
                 rows=_rows(sim.mission_physics, v.sysid, 0.0 if sim.lockstep else sim.speedup))
    prm.owner = v
    return prm
