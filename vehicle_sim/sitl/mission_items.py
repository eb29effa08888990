"""A mission item as both autopilots store it, and the MAVLink numbers the mission layer uses.

``Item`` holds MISSION_ITEM_INT's fields: for the global frames ``x``/``y`` are latitude and
longitude in degE7 (a legacy MISSION_ITEM's degrees are multiplied by 1e7 on the way in, as
``AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT`` and PX4's ``parse_mavlink_mission_item``
do), for MAV_FRAME_MISSION they are params 5 and 6 as given.  ``item_of(msg)`` reads either
message; ``encode(v, item, ...)`` writes the one a request asked for.  ``target(sim, v, item)``
resolves an item's position to the scenario frame (east, north) and an altitude above home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vehicle_sim.protocol import geodetic_to_ned, ned_to_scenario

__all__ = ["Item", "item_of", "encode", "target", "is_nav", "GLOBAL_FRAMES", "RELATIVE_FRAMES"]

# MAV_CMD
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME = 16, 17, 18, 19
NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF = 20, 21, 22
NAV_LAST = 95                       # MAV_CMD_NAV_LAST: every id at or below is a navigation command
DO_CHANGE_SPEED, DO_SET_SERVO, DO_SET_ACTUATOR = 178, 183, 187
# MAV_FRAME
FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT = 5, 6
FRAME_GLOBAL_TERRAIN_ALT, FRAME_GLOBAL_TERRAIN_ALT_INT = 10, 11
GLOBAL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_INT)                       # altitude AMSL
RELATIVE_FRAMES = (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT,
                   FRAME_GLOBAL_TERRAIN_ALT, FRAME_GLOBAL_TERRAIN_ALT_INT)  # above home (flat)
# MAV_MISSION_RESULT
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE, INVALID = 0, 1, 2, 3, 4, 5
INVALID_PARAM1, INVALID_PARAM5_X, INVALID_PARAM6_Y, INVALID_PARAM7 = 6, 10, 11, 12
INVALID_SEQUENCE, DENIED, OPERATION_CANCELLED = 13, 14, 15


@dataclass(frozen=True)
class Item:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple               # param1..param4
    x: float                    # degE7 (global frames) or param5
    y: float                    # degE7 (global frames) or param6
    z: float                    # altitude [m] (frame's reference) or param7
    mission_type: int = 0

    def __getitem__(self, i: int) -> float:     # 1-based, as the MAVLink spec numbers params
        return self.params[i - 1]


def is_nav(command: int) -> bool:
    """AP_Mission::is_nav_cmd (PX4 calls the same ids position items)."""
    return command <= NAV_LAST


def _positional(item_frame: int) -> bool:
    return item_frame in GLOBAL_FRAMES + RELATIVE_FRAMES


def item_of(msg) -> Item:
    """MISSION_ITEM_INT, or a legacy MISSION_ITEM converted (degrees -> degE7 in the global
    frames, as both autopilots convert it)."""
    legacy = msg.get_type() == "MISSION_ITEM"
    x, y = float(msg.x), float(msg.y)
    if legacy and _positional(msg.frame):
        x, y = x * 1e7, y * 1e7
    return Item(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current),
                int(msg.autocontinue), (float(msg.param1), float(msg.param2), float(msg.param3),
                                        float(msg.param4)), x, y, float(msg.z),
                int(getattr(msg, "mission_type", 0) or 0))


def encode(v, item: Item, target_system: int, target_component: int, *, as_int: bool,
           current: int):
    """The MISSION_ITEM_INT (``as_int``) or legacy MISSION_ITEM that carries ``item``."""
    if as_int:
        make, x, y = v.mav.mission_item_int_encode, int(round(item.x)), int(round(item.y))
    else:
        scale = 1e-7 if _positional(item.frame) else 1.0
        make, x, y = v.mav.mission_item_encode, item.x * scale, item.y * scale
    return make(target_system, target_component, item.seq, item.frame, item.command, current,
                item.autocontinue, *item.params, x, y, item.z, item.mission_type)


def target(sim, v, item: Item) -> tuple[np.ndarray, float]:
    """(xy in the scenario frame, altitude above home [m]) of a positional item.  Latitude and
    longitude both 0 mean "here" (the convention of both autopilots for a takeoff or land item
    without a position); a NaN altitude keeps the current one."""
    xy = sim.position(v).copy()
    if item.x != 0 or item.y != 0:
        h = sim.home
        n, e, _ = geodetic_to_ned(item.x / 1e7, item.y / 1e7, h[2], h[0], h[1], h[2])
        xy = np.array(ned_to_scenario(n, e)[:2])
    alt = float(item.z) - (sim.home[2] if item.frame in GLOBAL_FRAMES else 0.0)
    if not math.isfinite(alt):
        alt = v.alt_m
    return xy, alt
