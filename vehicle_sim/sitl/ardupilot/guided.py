"""GUIDED-mode targets, ArduCopter flavour (ArduCopter/GCS_Mavlink.cpp
handle_message_set_position_target_local_ned / _global_int, mode_guided.cpp; docs/sitl.md, the
rows "setpoint modes" to "goto" of the table of behaviours per autopilot).

SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT are taken only in GUIDED and in the air.  type_mask
bits mean *ignore*, read as groups: position if any of 0x7, velocity if any of 0x38,
acceleration if any of 0x1C0; FORCE_SET (0x200) with acceleration is refused.  Flown: position +
velocity (0x0DC0), velocity only (0x0DC7), position only (with acceleration ignored: 0x0DF8,
MAVSDK's 0x09F8); acceleration only is not (the eq 5-7 controller takes position + velocity
feed-forward, not acceleration); yaw (0x400) honoured.  Anything else, an unknown frame or a
non-finite velocity: the vehicle stops and holds where it is (``mode_guided.init(true)``), with
no STATUSTEXT, as ArduCopter.  Frames 7, 8 and 9 are offsets from the current position
(ArduCopter adds it for all three), 8 and 9 rotated by the heading.

Position targets are held indefinitely; velocity (and the feed-forward of a position + velocity
target) stop after GUID_TIMEOUT sim seconds without a new target (ModeGuided::get_timeout_ms).
DO_REPOSITION (192; param2 bit 0 = switch to GUIDED) and MISSION_ITEM(_INT) with current = 2 (the
guided "fly to" of Mission Planner and MAVProxy) set a position target, current = 3 only its
altitude.
"""
from __future__ import annotations

import math

import numpy as np

from vehicle_sim.protocol import CopterMode, geodetic_to_ned, ned_to_scenario
from vehicle_sim.sitl import setpoints
from vehicle_sim.sitl.ardupilot import modes
from vehicle_sim.sitl.modes import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND, MODE_OFFBOARD, MODE_TAKEOFF

__all__ = ["HANDLERS", "check_timeout", "reposition"]

POS_IGNORE, VEL_IGNORE, ACC_IGNORE, FORCE_SET, YAW_IGNORE = 0x7, 0x38, 0x1C0, 0x200, 0x400
LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED = 1, 7, 8, 9
LOCAL_FRAMES = (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED)
GLOBAL_AMSL = (0, 5)
GLOBAL_RELATIVE = (3, 6, 10, 11)        # relative alt, terrain alt (flat terrain)
MAX_SANE_MPS = 1000.0                   # sane_vel_or_acc_vector
MAV_MISSION_ACCEPTED, MAV_MISSION_ERROR = 0, 1
REPOSITION_CHANGE_MODE = 1


def _stop(sim, v) -> None:
    """``mode_guided.init(true)``: drop the target, hold where it is."""
    v.setpoint = None
    v.vel_ref_xy = None
    v.hold_xy = sim.position(v).copy()
    v.alt_target_m = v.alt_m


def _accepting(v) -> bool:
    return v.ap_mode == CopterMode.GUIDED and v.armed and v.landed_state != LANDED_ON_GROUND


def _set(sim, v, p_ref, v_ne, alt, yaw) -> None:
    """Store a target (scenario frame) and fly it: a target during the takeoff ends the takeoff,
    as a new target replaces guided's TakeOff submode."""
    if v.mode == MODE_TAKEOFF:
        v.mode = MODE_OFFBOARD
    setpoints.store(sim, v, p_ref, v_ne, None if alt is None else max(alt, 0.0), yaw)
    v.guided_sp_s = sim.t


def _mask(m):
    pos_i, vel_i = bool(m.type_mask & POS_IGNORE), bool(m.type_mask & VEL_IGNORE)
    acc_i = bool(m.type_mask & ACC_IGNORE)
    if m.type_mask & FORCE_SET and not acc_i:
        return None
    if not pos_i and not vel_i:
        kind = "posvel"
    elif pos_i and not vel_i:
        kind = "vel"
    elif not pos_i and vel_i and acc_i:
        kind = "pos"
    else:
        return None                     # accel only (not flown by eq 5-7) or nothing
    return kind, not m.type_mask & YAW_IGNORE


def _rotate(n: float, e: float, yaw: float) -> tuple[float, float]:
    """A body-frame (forward, right) pair as (north, east) at heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * n - s * e, s * n + c * e


def _velocity(m, body: bool, yaw_now: float):
    vn, ve = float(m.vx), float(m.vy)
    if not (math.isfinite(vn) and math.isfinite(ve) and math.isfinite(m.vz)) or \
            max(abs(vn), abs(ve), abs(m.vz)) > MAX_SANE_MPS:
        return None
    if body:
        vn, ve = _rotate(vn, ve, yaw_now)
    return np.array([ve, vn])


def _local_position(sim, v, m, body: bool):
    """(x, y, alt) of a LOCAL_NED target; None if not finite."""
    n, e, d = float(m.x), float(m.y), float(m.z)
    if not all(math.isfinite(f) for f in (n, e, d)):
        return None
    if body:
        n, e = _rotate(n, e, v.yaw_rad)
    if m.coordinate_frame == LOCAL_NED:
        return e, n, -d
    p = sim.position(v)                 # the three offset frames: from the current position
    return e + float(p[0]), n + float(p[1]), -d + v.alt_m


def _global_position(sim, v, m, body: bool):
    """(x, y, alt) of a GLOBAL_INT target; None if out of range."""
    lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
    if not (abs(lat) <= 90 and abs(lon) <= 180 and math.isfinite(m.alt)):
        return None
    return _global_to_scenario(sim, lat, lon, float(m.alt), m.coordinate_frame)


def _global_to_scenario(sim, lat_deg: float, lon_deg: float, alt_m: float, frame: int):
    h = sim.home
    amsl = alt_m if frame in GLOBAL_AMSL else h[2] + alt_m
    n, e, dn = geodetic_to_ned(lat_deg, lon_deg, amsl, h[0], h[1], h[2])
    return ned_to_scenario(n, e, dn)


# each message's frames and position decoder
_TARGETS = {"SET_POSITION_TARGET_LOCAL_NED": (LOCAL_FRAMES, _local_position),
            "SET_POSITION_TARGET_GLOBAL_INT": (GLOBAL_AMSL + GLOBAL_RELATIVE, _global_position)}


def handle_target(sim, v, m) -> None:
    """SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT; anything refused: stop and hold."""
    if not _accepting(v):
        return
    frames, position = _TARGETS[m.get_type()]
    got = _mask(m) if m.coordinate_frame in frames else None
    if got is None:
        _stop(sim, v)
        return
    kind, use_yaw = got
    body = m.coordinate_frame in (BODY_NED, BODY_OFFSET_NED)
    xyz = None if kind == "vel" else position(sim, v, m, body)
    v_ne = np.zeros(2) if kind == "pos" else _velocity(m, body, v.yaw_rad)
    if v_ne is None or (xyz is None and kind != "vel"):
        _stop(sim, v)
        return
    yaw = float(m.yaw) + (v.yaw_rad if body else 0.0) if use_yaw and math.isfinite(m.yaw) else None
    p_ref, alt = (None, None) if xyz is None else (np.array(xyz[:2]), xyz[2])
    _set(sim, v, p_ref, v_ne, alt, yaw)


def _goto(sim, v, lat: float, lon: float, alt: float, frame: int) -> bool:
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
        return False
    finite = math.isfinite(alt)         # NaN: the altitude kept (x, y do not depend on it)
    x, y, z = _global_to_scenario(sim, lat, lon, alt if finite else 0.0, frame)
    _set(sim, v, np.array([x, y]), np.zeros(2), z if finite else v.alt_m, None)
    return True


def reposition(sim, v, c) -> int:
    """DO_REPOSITION (GCS_MAVLINK_Copter::handle_command_int_do_reposition)."""
    change = math.isfinite(c[2]) and int(c[2]) & REPOSITION_CHANGE_MODE
    if v.ap_mode != CopterMode.GUIDED and not change:
        return MAV_RESULT_DENIED
    if not v.armed or v.landed_state == LANDED_ON_GROUND:
        return MAV_RESULT_FAILED
    if v.ap_mode != CopterMode.GUIDED:
        modes.enter(sim, v, CopterMode.GUIDED)
    lat, lon = (c[5] / 1e7, c[6] / 1e7) if c.is_int else (c[5], c[6])
    frame = c.frame if c.is_int else 0  # COMMAND_LONG: altitude AMSL
    return MAV_RESULT_ACCEPTED if _goto(sim, v, lat, lon, c[7], frame) else MAV_RESULT_FAILED


def handle_mission_item(sim, v, m) -> None:
    """MISSION_ITEM(_INT) with current 2 (fly to) or 3 (change altitude): GUIDED only."""
    if m.get_type() == "MISSION_ITEM_INT":
        lat, lon = m.x / 1e7, m.y / 1e7
    else:
        lat, lon = float(m.x), float(m.y)
    ok = _accepting(v)
    if ok and m.current == 2:
        ok = _goto(sim, v, lat, lon, float(m.z), m.frame)
    elif ok:                            # current 3: the altitude only
        ok = math.isfinite(m.z)
        sp = v.setpoint
        p_ref = sp.p_ref if sp is not None and sp.p_ref is not None else sim.position(v)
        amsl = sim.home[2] if m.frame in GLOBAL_AMSL else 0.0
        if ok:
            _set(sim, v, p_ref.copy(), np.zeros(2), float(m.z) - amsl, None)
    result = MAV_MISSION_ACCEPTED if ok else MAV_MISSION_ERROR
    v.send(v.mav.mission_ack_encode(m.get_srcSystem(), m.get_srcComponent(), result,
                                    int(getattr(m, "mission_type", 0) or 0)))


def check_timeout(sim, v) -> None:
    """GUID_TIMEOUT: a velocity target not renewed stops (position + velocity: its
    feed-forward is dropped, the position held)."""
    sp = v.setpoint
    if v.mode != MODE_OFFBOARD or sp is None or v.ap_mode != CopterMode.GUIDED or \
            sim.t - v.guided_sp_s <= v.params["GUID_TIMEOUT"] + 1e-9:
        return
    if sp.p_ref is None:
        _stop(sim, v)
    elif sp.v_ff.any():
        sp.v_ff = np.zeros(2)


# MISSION_ITEM(_INT) with current 2 / 3 arrive through ``mission`` (the upload's handler)
HANDLERS = dict.fromkeys(_TARGETS, handle_target)
