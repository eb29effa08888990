"""SET_POSITION_TARGET_LOCAL_NED and the setpoint-loss failsafe (PX4 offboard semantics).

type_mask bits mean *ignore*: 0x1/0x2/0x4 position x/y/z, 0x8/0x10/0x20 velocity, 0x40-0x100
acceleration (always ignored here: the eq 5-7 controller takes position + velocity
feed-forward), 0x400 yaw, 0x800 yaw rate.  Frames (MAVLink spec semantics): 1 LOCAL_NED, 7
LOCAL_OFFSET_NED (position offset from the current position), 8 BODY_NED (velocity in body
axes), 9 BODY_OFFSET_NED (offset and velocity in body axes).  Stored in any mode, flown only in
OFFBOARD; what is refused, and the failsafe (COM_OF_LOSS_T, sim seconds; a real-time catch-up
burst does not count: ``fresh``): docs/sitl.md, "Setpoints".
"""
from __future__ import annotations

import math
import time

import numpy as np

from vehicle_sim.sitl import modes
from vehicle_sim.sitl.vehicle import MODE_HOLD, MODE_OFFBOARD, Setpoint

__all__ = ["HANDLERS", "check_failsafe", "fresh"]

FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
IGNORE_X, IGNORE_Y, IGNORE_Z = 0x1, 0x2, 0x4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 0x8, 0x10, 0x20
IGNORE_YAW = 0x400


def fresh(sim, v) -> bool:
    """A setpoint younger than COM_OF_LOSS_T sim seconds.  With a real-time clock (speed-up K),
    its age is at most K times its wall age: when the simulator catches up a backlog of physics
    steps (a stalled process on a loaded machine), sim time runs ahead in a burst that no client
    could have answered, and that burst does not count against the client's setpoint stream."""
    sp = v.setpoint
    if sp is None:
        return False
    limit = v.params["COM_OF_LOSS_T"] + 1e-9
    age = sim.t - sp.t_s
    if age > limit and not sim.lockstep:
        age = min(age, (time.monotonic() - sp.wall_s) * sim.speedup)
    return age <= limit


def _refuse(v, why: str) -> None:
    v.statustext(4, f"Setpoint refused: {why}", key=why, min_interval_s=1.0)


def handle_set_position_target_local_ned(sim, v, m) -> None:
    frame, mask = m.coordinate_frame, m.type_mask
    if frame not in (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
        _refuse(v, f"frame {frame}")
        return
    use_x, use_y = not mask & IGNORE_X, not mask & IGNORE_Y
    if use_x != use_y:
        _refuse(v, "x and y not both set")
        return
    use_pos, use_z = use_x, not mask & IGNORE_Z
    use_vx, use_vy = not mask & IGNORE_VX, not mask & IGNORE_VY
    use_yaw = not mask & IGNORE_YAW
    used = ([m.x, m.y] if use_pos else []) + ([m.z] if use_z else []) + \
        ([m.vx] if use_vx else []) + ([m.vy] if use_vy else []) + ([m.yaw] if use_yaw else [])
    if not all(math.isfinite(f) for f in used):
        _refuse(v, "not finite")
        return
    body = frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
    offset = frame in (FRAME_LOCAL_OFFSET_NED, FRAME_BODY_OFFSET_NED)
    c, s = math.cos(v.yaw_rad), math.sin(v.yaw_rad)
    p_ref = None
    if use_pos:
        n, e = m.x, m.y
        if frame == FRAME_BODY_OFFSET_NED:
            n, e = c * m.x - s * m.y, s * m.x + c * m.y
        p_ref = np.array([e, n])                  # NED -> scenario (x east, y north)
        if offset:
            p_ref += sim.position(v)
    alt = None
    if use_z:
        alt = (v.alt_m - m.z) if offset else -m.z
        if alt < -1e-6:
            _refuse(v, "below the ground")
            return
        alt = max(alt, 0.0)
    vn = m.vx if use_vx else 0.0
    ve = m.vy if use_vy else 0.0
    if body:
        vn, ve = c * vn - s * ve, s * vn + c * ve
    store(sim, v, p_ref, np.array([ve, vn]), alt, m.yaw if use_yaw else None)


def store(sim, v, p_ref, v_ff, alt_m, yaw_rad) -> None:
    """Keep a setpoint (scenario frame) for the flight model; a velocity-only one flies from a
    position reference integrated from where the vehicle is when it starts."""
    if p_ref is None and v.vel_ref_xy is None:
        v.vel_ref_xy = sim.position(v).copy()
    elif p_ref is not None:
        v.vel_ref_xy = None
    v.setpoint = Setpoint(p_ref=p_ref, v_ff=v_ff, alt_m=alt_m, yaw_rad=yaw_rad, t_s=sim.t,
                          wall_s=time.monotonic())


def check_failsafe(sim, v) -> None:
    if v.mode == MODE_OFFBOARD and v.armed and not fresh(sim, v):
        t_out = v.params["COM_OF_LOSS_T"]
        modes.enter(sim, v, MODE_HOLD)
        v.failsafe = True
        v.statustext(2, f"Failsafe: offboard lost >{t_out:g}s, Hold")


HANDLERS = {"SET_POSITION_TARGET_LOCAL_NED": handle_set_position_target_local_ned}
