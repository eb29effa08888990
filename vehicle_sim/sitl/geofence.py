"""PX4's geofence over the scenario's area: a reaction, not a refusal.

A real PX4 takes any offboard setpoint; what keeps a vehicle in bounds is its geofence, a
separate and configurable reaction (PX4 geofence parameters, src/modules/navigator/
geofence_params.c: GF_ACTION default 1 = warning; GF_MAX_HOR_DIST / GF_MAX_VER_DIST, 0 =
disabled).  Here the fence is the area ``[0, W] x [0, H]`` (the polygon a ground station would
upload), or the fence a ground station uploaded in its place (mission_type 1: inside every
inclusion area, outside every exclusion area; ``sitl.fence_areas``), plus the optional distance
limits from home.  On a breach (armed and in the air; once
per breach, as PX4 reports it) the vehicle does GF_ACTION: 0 none, 1 warning STATUSTEXT, 2 Hold,
3 Return, 4 Terminate (motors off: the vehicle drops), 5 Land.
"""
from __future__ import annotations

import math

from vehicle_sim.sitl import modes
from vehicle_sim.sitl.vehicle import MODE_HOLD, MODE_LAND, MODE_RTL

__all__ = ["check", "breached"]

GF_NONE, GF_WARN, GF_HOLD, GF_RETURN, GF_TERMINATE, GF_LAND = 0, 1, 2, 3, 4, 5


def breached(sim, v) -> str | None:
    """Why the vehicle is outside the fence, or None."""
    p = sim.position(v)
    areas = v.mission.areas
    if areas is not None:
        if areas.breached(float(p[0]), float(p[1])):
            return "outside the uploaded fence"
    elif not sim.inside_area(float(p[0]), float(p[1])):
        return "outside the area"
    hor = v.params["GF_MAX_HOR_DIST"]
    if hor > 0 and math.hypot(*(p - v.home_xy)) > hor:
        return "max horizontal distance"
    ver = v.params["GF_MAX_VER_DIST"]
    if ver > 0 and v.alt_m > ver:
        return "max vertical distance"
    return None


def check(sim, v) -> None:
    why = breached(sim, v) if v.armed and v.in_air else None
    if not v.new_breach(why):
        return
    action = int(v.params["GF_ACTION"])
    if action == GF_NONE:
        return
    v.statustext(3, f"Geofence violated: {why}")
    mode = {GF_HOLD: MODE_HOLD, GF_RETURN: MODE_RTL, GF_LAND: MODE_LAND}.get(action)
    if mode is not None:
        modes.enter(sim, v, mode)
    elif action == GF_TERMINATE:
        v.statustext(0, "Flight termination active")
        sim.disarm(v, "geofence termination")
