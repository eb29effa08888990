"""An uploaded geofence (mission_type 1) as areas in the scenario frame, and the rally points
(mission_type 2) an RTL may return to (docs/sitl.md, "Fence and rally lists").

Fence items, as both autopilots store them: polygon vertices (NAV_FENCE_POLYGON_VERTEX_INCLUSION
5001 / _EXCLUSION 5002, param1 = the polygon's vertex count, its vertices consecutive), circles
(NAV_FENCE_CIRCLE_INCLUSION 5003 / _EXCLUSION 5004, param1 = radius m) and a return point (5000,
kept, not flown).  The rule both apply by default is the same: the vehicle must be inside every
inclusion area and outside every exclusion area (PX4 ``Geofence::isInsidePolygonOrCircle`` ANDs
them; ArduPilot's ``AC_PolyFence_loader::breached`` without FENCE_OPTIONS' union bit).  The item
altitudes are not used by either.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehicle_sim.protocol import geodetic_to_ned, ned_to_scenario

__all__ = ["FENCE", "RALLY", "RETURN_POINT", "POLYGON_INCLUSION", "POLYGON_EXCLUSION",
           "CIRCLE_INCLUSION", "CIRCLE_EXCLUSION", "RALLY_POINT", "Areas", "areas_of",
           "rally_points", "scenario_xy", "rtl_destination", "RALLY_LIMIT_M"]

FENCE, RALLY = 1, 2                                   # MAV_MISSION_TYPE
RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION = 5000, 5001, 5002
CIRCLE_INCLUSION, CIRCLE_EXCLUSION, RALLY_POINT = 5003, 5004, 5100
POLYGONS = (POLYGON_INCLUSION, POLYGON_EXCLUSION)
CIRCLES = (CIRCLE_INCLUSION, CIRCLE_EXCLUSION)
# how far a rally point may be for an RTL to choose it: ArduCopter's RALLY_LIMIT_KM default 0.3
# (AP_Rally::calc_best_rally_or_home_location); PX4's RTL_TYPE 0 has no limit
RALLY_LIMIT_M = {"px4": math.inf, "ardupilot": 300.0}


@dataclass
class Areas:
    """The fence's areas, (east, north) metres in the scenario frame."""
    inclusion: list = field(default_factory=list)     # polygons: (k, 2) arrays
    exclusion: list = field(default_factory=list)
    inclusion_circles: list = field(default_factory=list)   # (x, y, r)
    exclusion_circles: list = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not (self.inclusion or self.exclusion or self.inclusion_circles
                    or self.exclusion_circles)

    def breached(self, x: float, y: float) -> bool:
        """Outside an inclusion area or inside an exclusion area (an empty fence: never)."""
        if any(not _in_polygon(poly, x, y) for poly in self.inclusion):
            return True
        if any(math.hypot(x - cx, y - cy) > r for cx, cy, r in self.inclusion_circles):
            return True
        if any(_in_polygon(poly, x, y) for poly in self.exclusion):
            return True
        return any(math.hypot(x - cx, y - cy) < r for cx, cy, r in self.exclusion_circles)


def scenario_xy(sim, item) -> tuple[float, float]:
    """An item's latitude / longitude (degE7) as (east, north) metres in the scenario frame."""
    h = sim.home
    n, e, _ = geodetic_to_ned(item.x / 1e7, item.y / 1e7, h[2], h[0], h[1], h[2])
    x, y, _ = ned_to_scenario(n, e)
    return float(x), float(y)


def areas_of(sim, items: list) -> Areas:
    """The areas of a fence list that validated (polygons' vertices consecutive)."""
    out, k = Areas(), 0
    while k < len(items):
        it = items[k]
        if it.command in POLYGONS:
            n = max(int(round(it[1])), 1)
            poly = np.array([scenario_xy(sim, v) for v in items[k:k + n]])
            (out.inclusion if it.command == POLYGON_INCLUSION else out.exclusion).append(poly)
            k += n
            continue
        if it.command in CIRCLES:
            circle = (*scenario_xy(sim, it), float(it[1]))
            (out.inclusion_circles if it.command == CIRCLE_INCLUSION
             else out.exclusion_circles).append(circle)
        k += 1
    return out


def rally_points(sim, items: list) -> list[tuple[float, float]]:
    """The rally points' (east, north) in the scenario frame."""
    return [scenario_xy(sim, it) for it in items if it.command == RALLY_POINT]


def rtl_destination(sim, v) -> np.ndarray:
    """Where an RTL returns to: the nearest of home and the rally points (PX4 RTL_TYPE 0,
    "closest safe point"; ArduCopter with RALLY_INCL_HOME 1), home when the nearest rally point
    is farther than the flavour's RALLY_LIMIT_M."""
    p = sim.position(v)
    home = v.home_xy.copy()
    points = rally_points(sim, v.mission.other[RALLY].items) if v.mission is not None else []
    if not points:
        return home
    best = np.array(min(points, key=lambda q: math.hypot(q[0] - p[0], q[1] - p[1])))
    d_best = float(np.hypot(*(best - p)))
    if d_best > RALLY_LIMIT_M[v.flavour.name] or d_best >= float(np.hypot(*(home - p))):
        return home
    return best


def _in_polygon(poly: np.ndarray, x: float, y: float) -> bool:
    """Even-odd ray casting (a point on an edge may count either way, as in both autopilots)."""
    inside = False
    n = poly.shape[0]
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside
