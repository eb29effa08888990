"""The mission protocol as ArduCopter speaks it (libraries/GCS_MAVLink/MissionItemProtocol.cpp,
MissionItemProtocol_Waypoints.cpp; libraries/AP_Mission/AP_Mission.cpp, read at commit
018d33dc / 000acc46); docs/sitl.md, "The protocol, per autopilot", gives it message by message.

Item 0 is home: MISSION_REQUEST_LIST answers MISSION_COUNT = items + 1 (1 with no mission), and
item 0 is always read back as the home position (NAV_WAYPOINT, frame GLOBAL, AMSL), whatever was
uploaded there ("always allow HOME to be read", ``get_item``).  The store keeps an uploaded list
including its item 0.  An upload asks for its items with the legacy MISSION_REQUEST
(``queued_request_send``); an item ``AP_Mission::mavlink_int_to_mission_cmd`` refuses ends it
with that result, the items stored so far kept (ArduPilot writes in place).  MISSION_ITEM(_INT)
with current 2 or 3 is not an upload but GUIDED's "fly to" (``guided``; ``ardupilot/__init__``
sends each kind to its handler, as GCS_MAVLINK::handle_mission_item).
"""
from __future__ import annotations

import math
import time

from vehicle_sim.protocol import ned_to_geodetic
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl import missions
from vehicle_sim.sitl.ardupilot import lists
from vehicle_sim.sitl.mission_items import Item, item_of
from vehicle_sim.sitl.missions import GETLIST, IDLE, MissionStore, _ack, _src

__all__ = ["HANDLERS", "new_store", "update", "set_current", "validate", "home_item"]

MISSION = 0
MAX_ITEMS = 724                      # ours: a round limit (ArduPilot's num_commands_max() is its
#                                      storage size over the 15-byte command)
LOCATION_ALT_MAX_M = 83000
# the commands mavlink_int_to_mission_cmd converts (the others: MAV_MISSION_UNSUPPORTED)
KNOWN = frozenset({16, 17, 18, 19, 20, 21, 22, 30, 31, 82, 83, 84, 85, 92, 93, 94, 112, 114, 115,
                   176, 177, 178, 179, 181, 182, 183, 184, 189, 191, 194, 201, 202, 203, 205, 206,
                   207, 208, 210, 211, 212, 213, 215, 222, 223, 3000, 42600})
# stored_in_location: the positional commands (the navigation ones but the delays, and these DOs)
NOT_LOCATED = frozenset({92, 93, 83, 213})
LOCATED_DO = frozenset({179, 189, 191, 201})
FRAMES = (0, 2, 5, 3, 6, 10, 11)     # GLOBAL, MISSION, GLOBAL_INT, RELATIVE(_INT), TERRAIN(_INT)


def new_store() -> MissionStore:
    return missions.new_store()


def count(v) -> int:
    return max(1, len(v.mission.items))


def home_item(sim, v) -> Item:
    lat, lon, alt = ned_to_geodetic(float(v.home_xy[1]), float(v.home_xy[0]), 0.0, *sim.home)
    return Item(0, mi.FRAME_GLOBAL, mi.NAV_WAYPOINT, 0, 1, (0.0, 0.0, 0.0, 0.0),
                float(round(lat * 1e7)), float(round(lon * 1e7)), float(alt))


def validate(item: Item) -> int:
    """``AP_Mission::mavlink_int_to_mission_cmd`` (and ``sanity_check_params``'s inf check)."""
    for i, p in enumerate(item.params):
        if math.isinf(p):
            return mi.INVALID_PARAM1 + i
    if item.command == 0:
        return mi.INVALID
    if item.command not in KNOWN:
        return mi.UNSUPPORTED
    located = (mi.is_nav(item.command) and item.command not in NOT_LOCATED) or \
        item.command in LOCATED_DO
    if not located:
        return mi.ACCEPTED
    if abs(item.x) > 90e7:
        return mi.INVALID_PARAM5_X
    if abs(item.y) > 180e7:
        return mi.INVALID_PARAM6_Y
    if math.isnan(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
        return mi.INVALID_PARAM7
    return mi.ACCEPTED if item.frame in FRAMES else mi.UNSUPPORTED_FRAME


_request = lists.request


def _start_receiving(v, s, src, first: int, last: int) -> None:
    s.state, s.partner, s.seq, s.last = GETLIST, src, first, last
    s.wall_recv = time.monotonic()
    s.warned = set()
    _request(v, s)


def _complete(sim, v, src) -> None:
    v.mission.state = IDLE
    v.statustext(6, "Flight plan received")
    _ack(v, src, mi.ACCEPTED)
    missions.send_current(sim, v)


def handle_count(sim, v, msg) -> None:
    s, src = v.mission, _src(msg)
    if s.state == GETLIST and src != s.partner:
        _ack(v, src, mi.DENIED)
        return
    if msg.count > MAX_ITEMS:
        _ack(v, src, mi.NO_SPACE)
        v.statustext(4, f"Only {MAX_ITEMS} items are supported")
        return
    del s.items[msg.count:]                  # truncate(): the new mission's length
    if msg.count == 0:
        _complete(sim, v, src)
        return
    _start_receiving(v, s, src, 0, msg.count - 1)


def handle_partial(sim, v, msg) -> None:
    if max(msg.start_index, msg.end_index) > count(v) or msg.end_index < msg.start_index:
        v.statustext(4, "Flight plan update rejected")
        _ack(v, _src(msg), mi.ERROR)
        return
    _start_receiving(v, v.mission, _src(msg), msg.start_index, msg.end_index)


def handle_item(sim, v, msg) -> None:
    """An upload's item (current 2 / 3, GUIDED's "fly to", goes to ``guided``: the flavour's
    handler table, ``ardupilot/__init__``, sorts them)."""
    s, src = v.mission, _src(msg)
    if s.state != GETLIST:
        return                          # no upload: ArduPilot has no link to answer on
    item = item_of(msg)
    if item.seq != s.seq:
        _ack(v, src, mi.INVALID_SEQUENCE)
        return
    if src != s.partner:
        _ack(v, src, mi.DENIED)
        return
    if msg.get_type() == "MISSION_ITEM" and "item" not in s.warned:
        s.warned.add("item")
        v.statustext(4, "got MISSION_ITEM; GCS should send MISSION_ITEM_INT")
    result = validate(item) if item.seq <= len(s.items) else mi.ERROR
    if result != mi.ACCEPTED:
        _ack(v, src, result)
        s.state = IDLE
        return
    if item.seq < len(s.items):
        s.items[item.seq] = item        # replace_item
    else:
        s.items.append(item)            # append_item
    s.wall_recv = time.monotonic()
    s.seq += 1
    if s.seq > s.last:
        _complete(sim, v, src)
    else:
        _request(v, s)


def handle_request_list(sim, v, msg) -> None:
    if v.mission.state == GETLIST:
        _ack(v, _src(msg), mi.DENIED)
        return
    v.send(v.mav.mission_count_encode(*_src(msg), count(v), MISSION))


def handle_request_item(sim, v, msg) -> None:
    s, src = v.mission, _src(msg)
    if s.state == GETLIST:
        _ack(v, src, mi.DENIED)
        return
    if msg.seq != 0 and msg.seq >= count(v):
        v.send(v.mav.mission_count_encode(src[0], src[1], count(v), MISSION))
        _ack(v, src, mi.ERROR)
        return
    item = home_item(sim, v) if msg.seq == 0 else s.items[msg.seq]
    legacy = msg.get_type() == "MISSION_REQUEST"
    if legacy and "request" not in s.warned:
        s.warned.add("request")
        v.statustext(4, "got MISSION_REQUEST; use MISSION_REQUEST_INT!")
    current = int(msg.seq != 0 and msg.seq == s.current)
    v.send(mi.encode(v, item, src[0], src[1], as_int=not legacy, current=current))


def handle_clear_all(sim, v, msg) -> None:
    s = v.mission
    running = s.run is not None and not s.run.done and v.flavour.mission.in_mission(v)
    if s.state == GETLIST or running:
        _ack(v, _src(msg), mi.ERROR)
        return
    s.items, s.current, s.run, s.reached = [], 0, None, -1
    _ack(v, _src(msg), mi.ACCEPTED)


def set_current(sim, v, seq: int) -> bool:
    """``AP_Mission::set_current_cmd``: refused past the end or with only home; 0 restarts the
    mission at item 1; flying AUTO, the vehicle turns to the new item at once."""
    s = v.mission
    if not 0 <= seq < count(v) or count(v) == 1:
        return False
    s.current = max(1, seq)
    if s.run is not None:
        s.run = None
        v.flavour.mission.changed(sim, v)
    return True


def handle_set_current(sim, v, msg) -> None:
    set_current(sim, v, int(msg.seq))
    missions.send_current(sim, v)


update = lists.update          # MissionItemProtocol::update, for the mission and the two lists


def _no_partial(sim, v, msg) -> None:
    _ack(v, _src(msg), mi.UNSUPPORTED, msg.mission_type)     # ours: fence and rally whole only


HANDLERS = {
    "MISSION_REQUEST_LIST": lists.by_type(handle_request_list, lists.handle_request_list),
    "MISSION_COUNT": lists.by_type(handle_count, lists.handle_count),
    "MISSION_WRITE_PARTIAL_LIST": lists.by_type(handle_partial, _no_partial),
    "MISSION_CLEAR_ALL": lists.by_type(handle_clear_all, lists.handle_clear_all),
    "MISSION_REQUEST_INT": lists.by_type(handle_request_item, lists.handle_request_item),
    "MISSION_REQUEST": lists.by_type(handle_request_item, lists.handle_request_item),
    "MISSION_ITEM_INT": handle_item,
    "MISSION_ITEM": handle_item,
    "MISSION_ACK": lambda sim, v, msg: None,      # a download's end: ArduPilot keeps no state
    "MISSION_SET_CURRENT": handle_set_current,
}
