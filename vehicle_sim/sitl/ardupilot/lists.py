"""ArduCopter's fence and rally lists over the mission protocol (libraries/GCS_MAVLink/
MissionItemProtocol.cpp with MissionItemProtocol_Fence.cpp and MissionItemProtocol_Rally.cpp;
libraries/AC_Fence/AC_PolyFence_loader.cpp), docs/sitl.md "Fence and rally lists".

Each list is a protocol object of its own (``MissionStore.other[type]``: its own partner and
transfer), so a fence can be uploaded while a mission is.  The items are asked for with the
legacy MISSION_REQUEST, as the mission's.  A fence is buffered and stored whole when its last
item arrives and the list validates (``fence_problem``: the loader's ``validate_fence``); rally
points are written in place (``truncate`` at MISSION_COUNT).  Read back: fence items in
MAV_FRAME_GLOBAL with param1 and z 0, rally points in GLOBAL_RELATIVE_ALT.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

from vehicle_sim.sitl import fence_areas as fa
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl.fence_areas import FENCE, RALLY
from vehicle_sim.sitl.mission_items import Item, item_of
from vehicle_sim.sitl.missions import GETLIST, IDLE, MissionStore, _ack, _src, store_fence

__all__ = ["HANDLERS", "handle_item", "update", "validate_fence", "validate_rally",
           "fence_problem", "by_type"]

# AC_PolyFence_loader::max_items ("84 items on PixHawk"); rally: ours, a round limit
# (AP_Rally's is its storage area over the 15-byte RallyLocation, at most 255)
MAX_ITEMS = {FENCE: 84, RALLY: 50}
RETRY_S, TIMEOUT_S = 1.0, 8.0    # wp_recv_timeout_ms (1000 + stream slowdown), upload_timeout_ms
FENCE_FRAMES = (0, 5, 3, 6, 10, 11)     # GLOBAL(_INT), RELATIVE_ALT(_INT), TERRAIN_ALT(_INT)
RALLY_FRAMES = (3, 6)                   # GLOBAL_RELATIVE_ALT(_INT)
FENCE_COMMANDS = (fa.RETURN_POINT, *fa.POLYGONS, *fa.CIRCLES)


def _mt(msg) -> int:
    return int(getattr(msg, "mission_type", 0) or 0)


def _store(v, msg) -> MissionStore:
    return v.mission.other[_mt(msg)]


def by_type(mission_handler, list_handler):
    """``GCS::get_prot_for_mission_type``: the mission list's handler or the fence and rally
    lists' (each its own protocol object); another type (MAV_MISSION_TYPE_ALL included) has
    none: MAV_MISSION_UNSUPPORTED."""
    def handle(sim, v, msg) -> None:
        mt = _mt(msg)
        if mt == 0:
            mission_handler(sim, v, msg)
        elif mt in v.mission.other:
            list_handler(sim, v, msg)
        else:
            _ack(v, _src(msg), mi.UNSUPPORTED, mt)
    return handle


def validate_fence(item: Item) -> int:
    """``convert_MISSION_ITEM_INT_to_AC_PolyFenceItem``."""
    if item.frame not in FENCE_FRAMES:
        return mi.UNSUPPORTED_FRAME
    if item.command not in FENCE_COMMANDS:
        return mi.UNSUPPORTED
    if not math.isfinite(item[1]) or (item.command in fa.POLYGONS and not 0 <= item[1] <= 255):
        return mi.INVALID_PARAM1
    return mi.ACCEPTED if math.isfinite(item.x + item.y) else mi.INVALID_PARAM5_X   # (ours: NaN)


def validate_rally(item: Item) -> int:
    """``convert_MISSION_ITEM_INT_to_RallyLocation``."""
    if item.command != fa.RALLY_POINT:
        return mi.UNSUPPORTED
    if item.frame not in RALLY_FRAMES:
        return mi.UNSUPPORTED_FRAME
    if not abs(item.x) <= 90e7:                 # (a legacy item's NaN too)
        return mi.INVALID_PARAM5_X
    if not abs(item.y) <= 180e7:
        return mi.INVALID_PARAM6_Y
    return mi.ACCEPTED if -32768 <= item.z <= 32767 else mi.INVALID_PARAM7


def fence_problem(items: list) -> str | None:
    """``AC_PolyFence_loader::validate_fence``: what is wrong with a whole fence list (its text),
    or None."""
    k, returns = 0, 0
    while k < len(items):
        it = items[k]
        if abs(it.x) > 90e7 or abs(it.y) > 180e7:
            return "Bad lat or lon"
        if it.command in fa.POLYGONS:
            n = int(it[1])
            if n < 3:
                return f"Invalid vertex count ({n})"
            if k + n > len(items):
                return "Incorrect item count"
            for other in items[k + 1:k + n]:
                if other.command != it.command:
                    return f"Received incorrect vertex type (want={it.command} got={other.command})"
                if int(other[1]) != n:
                    return f"Unexpected vertex count want={n} got={int(other[1])}"
            k += n
            continue
        if it.command in fa.CIRCLES and not it[1] > 0:
            return "Non-positive circle radius"
        returns += it.command == fa.RETURN_POINT
        if returns > 1:
            return "Multiple return points"
        k += 1
    return None


# -- upload ----------------------------------------------------------------------------------------
def request(v, p: MissionStore) -> None:
    """``queued_request_send``: the next item asked for with the legacy MISSION_REQUEST (every
    list, the mission's too)."""
    v.send(v.mav.mission_request_encode(p.partner[0], p.partner[1], p.seq, p.mission_type))
    p.wall_sent = time.monotonic()


_request = request


def handle_count(sim, v, msg) -> None:
    p, src, mt = _store(v, msg), _src(msg), _mt(msg)
    if p.state == GETLIST and src != p.partner:
        _ack(v, src, mi.DENIED, mt)
        return
    if msg.count > MAX_ITEMS[mt]:
        _ack(v, src, mi.NO_SPACE, mt)
        v.statustext(4, f"Only {MAX_ITEMS[mt]} items are supported")
        return
    if mt == RALLY:
        del p.items[msg.count:]                 # truncate: rally points are written in place
    p.upload = []
    p.state, p.partner, p.seq, p.last = GETLIST, src, 0, msg.count - 1
    p.wall_recv = time.monotonic()
    if msg.count == 0:
        _complete(sim, v, p)
    else:
        _request(v, p)


def handle_item(sim, v, msg) -> None:
    p, src, mt = _store(v, msg), _src(msg), _mt(msg)
    if p.state != GETLIST:
        _ack(v, src, mi.ERROR, mt)
        return
    item = item_of(msg)
    if item.seq != p.seq:
        _ack(v, src, mi.INVALID_SEQUENCE, mt)
        return
    if src != p.partner:
        _ack(v, src, mi.DENIED, mt)
        return
    result = (validate_fence if mt == FENCE else validate_rally)(item)
    if result != mi.ACCEPTED:
        _ack(v, src, result, mt)
        p.state = IDLE
        return
    if mt == FENCE:
        p.upload.append(item)
    elif item.seq < len(p.items):
        p.items[item.seq] = item
    else:
        p.items.append(item)
    p.wall_recv = time.monotonic()
    p.seq += 1
    if p.seq > p.last:
        _complete(sim, v, p)
    else:
        _request(v, p)


def _complete(sim, v, p: MissionStore) -> None:
    """The last item in: a fence is checked whole and stored (or refused, the old one kept)."""
    p.state = IDLE
    if p.mission_type == FENCE:
        why = fence_problem(p.upload)
        if why is not None:
            v.statustext(4, why)
            v.statustext(4, "Fence validation failed")
            _ack(v, p.partner, mi.ERROR, FENCE)
            return
        store_fence(sim, v, p.upload, need_home=False)
    _ack(v, p.partner, mi.ACCEPTED, p.mission_type)


# -- download, clear -------------------------------------------------------------------------------
def handle_request_list(sim, v, msg) -> None:
    p, src = _store(v, msg), _src(msg)
    if p.state == GETLIST:
        _ack(v, src, mi.DENIED, p.mission_type)
        return
    v.send(v.mav.mission_count_encode(src[0], src[1], len(p.items), p.mission_type))


def handle_request_item(sim, v, msg) -> None:
    p, src = _store(v, msg), _src(msg)
    if p.state == GETLIST:
        _ack(v, src, mi.DENIED, p.mission_type)
        return
    if msg.seq >= len(p.items):
        v.send(v.mav.mission_count_encode(src[0], src[1], len(p.items), p.mission_type))
        _ack(v, src, mi.ERROR, p.mission_type)
        return
    legacy = msg.get_type() == "MISSION_REQUEST"
    if legacy and "request" not in p.warned:
        p.warned.add("request")
        v.statustext(4, "got MISSION_REQUEST; use MISSION_REQUEST_INT!")
    v.send(mi.encode(v, _as_read_back(p.items[msg.seq]), src[0], src[1], as_int=not legacy,
                     current=0))


def _as_read_back(item: Item) -> Item:
    """``get_item``: only what the storage keeps (the fence: command, param1 and the vertex's
    position; a rally point: its position and altitude above home)."""
    if item.mission_type == FENCE:
        return replace(item, frame=mi.FRAME_GLOBAL, params=(item[1], 0.0, 0.0, 0.0), z=0.0,
                       current=0, autocontinue=0)
    return replace(item, frame=mi.FRAME_GLOBAL_RELATIVE_ALT, params=(0.0, 0.0, 0.0, 0.0),
                   current=0, autocontinue=0)


def handle_clear_all(sim, v, msg) -> None:
    p, src = _store(v, msg), _src(msg)
    if p.state == GETLIST:
        _ack(v, src, mi.ERROR, p.mission_type)
        return
    if p.mission_type == FENCE:
        store_fence(sim, v, [], need_home=False)
    else:
        p.items = []
    _ack(v, src, mi.ACCEPTED, p.mission_type)


def update(sim, v) -> None:
    """``MissionItemProtocol::update`` for each of the three lists (the mission's included): the
    request again after RETRY_S, the upload cancelled after TIMEOUT_S without an item ("Mission
    upload timeout": the waypoints' ``timeout`` text, ours for the fence and rally)."""
    now = time.monotonic()
    for p in (v.mission, *v.mission.other.values()):
        if p.state != GETLIST:
            continue
        if now - p.wall_recv > TIMEOUT_S:
            p.state = IDLE
            v.statustext(4, "Mission upload timeout")
            _ack(v, p.partner, mi.OPERATION_CANCELLED, p.mission_type)
        elif now - p.wall_sent > RETRY_S:
            _request(v, p)


HANDLERS = {
    "MISSION_REQUEST_LIST": handle_request_list,
    "MISSION_COUNT": handle_count,
    "MISSION_CLEAR_ALL": handle_clear_all,
    "MISSION_REQUEST_INT": handle_request_item,
    "MISSION_REQUEST": handle_request_item,
}
