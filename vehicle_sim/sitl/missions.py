"""The mission protocol, PX4 flavour (src/modules/mavlink/mavlink_mission.cpp,
``MavlinkMissionManager``), and the mission store both flavours keep on the vehicle.

The mission lives on the vehicle (``Vehicle.mission``, a ``MissionStore``), so a ground station
that reconnects downloads what it uploaded.  PX4's manager is a state machine, IDLE / SENDLIST
(download) / GETLIST (upload), with one transfer partner (sysid, compid) at a time:

* upload: MISSION_COUNT -> GETLIST, MISSION_REQUEST_INT (MISSION_REQUEST in legacy float mode,
  ``_int_mode``: the last request or item the partner sent decides it, and a MISSION_ACK
  UNSUPPORTED from the partner toggles it) for seq 0, 1, ... ; an item with another seq is
  ignored; an item PX4 cannot parse is answered with its MAV_MISSION_RESULT (UNSUPPORTED,
  UNSUPPORTED_FRAME, INVALID_PARAM1) and "IGN MISSION_ITEM: Invalid item", and the transfer
  ends; the last item -> MISSION_ACK ACCEPTED and the new mission replaces the old one (an
  aborted upload leaves the old mission).  A request is repeated after 250 ms without an answer,
  the transfer dropped after 5 s ("Operation timeout").  MISSION_COUNT 0 clears.
* download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_ITEM_INT (MISSION_ITEM for a
  legacy MISSION_REQUEST) for the expected seq or the previous one again; any other seq ends it
  with MISSION_ACK ERROR.  A request outside a download is ignored.
* MISSION_CLEAR_ALL -> ACCEPTED; MISSION_SET_CURRENT -> MISSION_CURRENT ("WPM: WP CURR CMD: Not
  in list" if out of range); MISSION_WRITE_PARTIAL_LIST is not handled by PX4 (no answer).
* fence and rally lists (mission_type 1, 2) go through the same manager, one transfer of one
  type at a time (``MissionStore.mission_type``; an item or ACK of another type than the
  transfer's: ERROR / ignored, a request silently ignored), up to DM_KEY_FENCE_POINTS_MAX 64 and
  DM_KEY_SAFE_POINTS_MAX 32 items; a fence polygon vertex with fewer than 3 vertices is refused
  (ERROR), and a fence whose areas leave home out is kept but ignored ("Geofence invalid, doesn't
  contain Home position", navigator's geofence).  A fence item is read back in GLOBAL(_INT) with
  params 2-4 zero (``format_mavlink_mission_item`` builds it afresh).  MISSION_CLEAR_ALL takes
  the type, 255 for all three.  What the fence and the rally points do: ``sitl.fence_areas``.

Timeouts and retries run on the wall clock (they are the link's, as PX4's hrt timers), checked
at every step (``update``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

from vehicle_sim.sitl import fence_areas as fa
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl.fence_areas import FENCE, RALLY
from vehicle_sim.sitl.mission_items import Item, item_of

__all__ = ["HANDLERS", "MissionStore", "new_store", "update", "send_current", "validate_px4",
           "list_of", "store_fence"]

MISSION, ALL_TYPES = 0, 255       # MAV_MISSION_TYPE_MISSION, MAV_MISSION_TYPE_ALL
RETRY_S, TIMEOUT_S = 0.25, 5.0    # MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT, _PROTOCOL_TIMEOUT_DEFAULT
MAX_ITEMS = 500                   # ours: a round limit (PX4's is its dataman slot size)
# mavlink_mission.h MAX_COUNT: the mission (ours, above), DM_KEY_FENCE_POINTS_MAX and
# DM_KEY_SAFE_POINTS_MAX of dataman.h
MAX_COUNT = {MISSION: MAX_ITEMS, FENCE: 64, RALLY: 32}
IDLE, SENDLIST, GETLIST = 0, 1, 2


@dataclass
class MissionStore:
    """One vehicle's mission and the state of the transfer in progress (either flavour)."""
    items: list = field(default_factory=list)
    current: int = 0                 # seq of the item flown (or to fly next)
    state: int = IDLE
    partner: tuple | None = None     # (sysid, compid) of the transfer's ground station
    upload: list | None = None       # items received so far (PX4: replaces ``items`` at the end)
    seq: int = 0                     # the next item expected / requested
    last: int = -1                   # the last item of the upload (ArduPilot: partial writes)
    int_mode: bool = True            # PX4 ``_int_mode``
    wall_sent: float = 0.0
    wall_recv: float = 0.0
    warned: set = field(default_factory=set)   # ArduPilot's once-per-transfer warnings
    run: object = None               # the executor's state (vehicle_sim.sitl.auto)
    reached: int = -1                # last MISSION_ITEM_REACHED seq
    mission_type: int = MISSION      # the transfer's list (PX4: one manager for the three)
    # the fence and rally lists, each a store of its own (ArduPilot: a protocol object of its
    # own, with its own transfer state; PX4 keeps only their items there)
    other: dict = field(default_factory=dict)
    areas: object = None             # the fence in force (fence_areas.Areas), None: no fence


def new_store() -> MissionStore:
    """A vehicle's mission store, with empty fence and rally lists."""
    return MissionStore(other={FENCE: MissionStore(mission_type=FENCE),
                               RALLY: MissionStore(mission_type=RALLY)})


def list_of(v, mission_type: int) -> list:
    """The items of one of the vehicle's lists (an unknown type: none)."""
    s = v.mission
    if mission_type == MISSION:
        return s.items
    return s.other[mission_type].items if mission_type in s.other else []


def store_fence(sim, v, items: list, *, need_home: bool) -> None:
    """The fence list and its areas; ``need_home`` (PX4): areas that leave home out, or the
    vehicle flying with a GF_ACTION, are kept but not enforced, as navigator's geofence
    discards them."""
    v.mission.other[FENCE].items = list(items)
    areas = fa.areas_of(sim, items)
    if need_home and not areas.empty:
        here = sim.position(v)
        if areas.breached(*(float(c) for c in v.home_xy)):
            v.statustext(4, "Geofence invalid, doesn't contain Home position")
            areas = None
        elif v.in_air and int(v.params["GF_ACTION"]) != 0 and \
                areas.breached(float(here[0]), float(here[1])):
            v.statustext(4, "Geofence invalid, doesn't contain current vehicle position")
            areas = None
    v.mission.areas = None if areas is None or areas.empty else areas


def _mission_type(msg) -> int:
    return int(getattr(msg, "mission_type", 0) or 0)


def _src(msg) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


def _ack(v, to: tuple, result: int, mission_type: int = MISSION) -> None:
    v.send(v.mav.mission_ack_encode(to[0], to[1], result, mission_type))


def current_message(sim, v):
    """MISSION_CURRENT: seq, total (PX4: UINT16_MAX when empty), mission_state."""
    s = v.mission
    total = len(s.items) if s.items else 0xFFFF
    return v.mav.mission_current_encode(s.current, total, _mission_state(sim, v), 0)


def send_current(sim, v) -> None:
    v.send(current_message(sim, v))


def _mission_state(sim, v) -> int:
    """MISSION_STATE: 1 NO_MISSION, 2 NOT_STARTED, 3 ACTIVE, 4 PAUSED, 5 COMPLETE."""
    s = v.mission
    if not s.items:
        return 1
    if s.run is None:
        return 2
    if s.run.done:
        return 5
    return 3 if v.flavour.mission.in_mission(v) else 4


# -- what PX4 stores: parse_mavlink_mission_item -------------------------------------------------
PX4_GLOBAL_COMMANDS = frozenset({16, 17, 19, 21, 22, 31, 80, 201, 195, 84, 85, 4501, 5000, 5001,
                                 5002, 5003, 5004, 5100})
PX4_MISSION_COMMANDS = frozenset({177, 201, 80, 42600, 211, 178, 179, 189, 2003, 203, 204, 205,
                                  1000, 532, 1001, 2000, 2001, 2500, 2501, 200, 206, 260, 214, 530,
                                  534, 3000, 93, 20, 196, 197, 112, 114, 187})
# fence and rally items in a mission upload: refused after parsing (MAV_MISSION_ERROR)
PX4_NOT_MISSION = frozenset({5001, 5002, 5003, 5004, 5100})
PX4_FRAMES = (0, 3, 5, 6)


def validate_px4(item: Item, int_mode: bool, mission_type: int = MISSION) -> int:
    """``MavlinkMissionManager::parse_mavlink_mission_item``: the command must be one PX4 takes in
    the item's frame (global frames: position items; MAV_FRAME_MISSION: DO_* and conditions);
    other frames UNSUPPORTED_FRAME (the _INT frames only in int mode); a ROI with another mode
    than LOCATION / NONE INVALID_PARAM1.  Then ``handle_mission_item_both``: a fence or rally
    item in a mission is an ERROR, a polygon vertex of fewer than 3 too ("Fence: too few
    vertices", on PX4's console only); a fence or rally list stores any item it parses."""
    if item.frame in PX4_FRAMES and (int_mode or item.frame in (0, 3)):
        if item.command in (80, 201) and int(item[1]) not in (0, 3):
            return mi.INVALID_PARAM1
        if item.command not in PX4_GLOBAL_COMMANDS:
            return mi.UNSUPPORTED
        if mission_type != MISSION and not math.isfinite(item.x + item.y):
            return mi.INVALID_PARAM5_X      # ours: a legacy item's NaN position, no area
        if item.command in fa.POLYGONS and not item[1] + 0.5 >= 3:
            return mi.ERROR
        return mi.ERROR if mission_type == MISSION and item.command in PX4_NOT_MISSION \
            else mi.ACCEPTED
    if item.frame == mi.FRAME_MISSION:
        if item.command in (80, 201) and int(item[1]) not in (0, 1, 2):
            return mi.INVALID_PARAM1
        return mi.ACCEPTED if item.command in PX4_MISSION_COMMANDS else mi.UNSUPPORTED
    return mi.UNSUPPORTED_FRAME


# -- upload ----------------------------------------------------------------------------------------
def _request(v, s: MissionStore) -> None:
    make = v.mav.mission_request_int_encode if s.int_mode else v.mav.mission_request_encode
    v.send(make(s.partner[0], s.partner[1], s.seq, s.mission_type))
    s.wall_sent = time.monotonic()


def handle_count(sim, v, msg) -> None:
    s, src, mt = v.mission, _src(msg), _mission_type(msg)
    s.wall_recv = time.monotonic()
    if s.state == GETLIST:
        if src != s.partner or s.seq != 0:
            if src == s.partner:
                v.statustext(2, "WPM: REJ. CMD: Busy")
            _ack(v, src, mi.ERROR, mt)
            return
        _request(v, s)                  # our first request was lost: ask again (its type)
        return
    if s.state != IDLE:
        v.statustext(2, "WPM: IGN MISSION_COUNT: Busy")
        _ack(v, src, mi.ERROR, mt)
        return
    if msg.count > MAX_COUNT.get(mt, 0):    # (another type: PX4's MAX_COUNT has no room)
        _ack(v, src, mi.NO_SPACE, mt)
        return
    if mt not in MAX_COUNT:
        _ack(v, src, mi.ERROR, mt)
        return
    if msg.count == 0:
        _store(sim, v, mt, [])
        _ack(v, src, mi.ACCEPTED, mt)
        return
    s.state, s.partner, s.upload, s.seq, s.last = GETLIST, src, [], 0, msg.count - 1
    s.mission_type = mt
    _request(v, s)


def _store(sim, v, mission_type: int, items: list) -> None:
    """A list uploaded (or cleared) in place of the old one."""
    if mission_type == MISSION:
        _replace(sim, v, items)
    elif mission_type == FENCE:
        store_fence(sim, v, items, need_home=True)
    else:
        v.mission.other[mission_type].items = list(items)


def _replace(sim, v, items: list) -> None:
    """The new mission in place of the old (PX4 switches its dataman slot): the current item
    goes back to the start, and a mission being flown stops at the change (navigator: a new
    mission while in AUTO.MISSION restarts from its current item)."""
    s = v.mission
    s.items = list(items)
    s.current = next((it.seq for it in items if it.current == 1), 0)
    s.run, s.reached = None, -1
    v.flavour.mission.changed(sim, v)
    send_current(sim, v)


def handle_item(sim, v, msg) -> None:
    s, src = v.mission, _src(msg)
    s.int_mode = msg.get_type() == "MISSION_ITEM_INT"
    item = item_of(msg)
    if src != s.partner:
        if s.partner is not None:
            v.statustext(2, "REJ. MIS ITEM: partner id mismatch")
        return
    if item.mission_type != s.mission_type:
        _ack(v, src, mi.ERROR, item.mission_type)       # (the transfer goes on)
        return
    mt = s.mission_type
    if s.state == IDLE:
        if s.seq == item.seq + 1:       # the partner missed our final ACK: say it again
            _ack(v, src, mi.ACCEPTED, mt)
        else:
            v.statustext(2, "IGN MISSION_ITEM: No transfer")
            _ack(v, src, mi.ERROR, mt)
        return
    if s.state != GETLIST:
        v.statustext(2, "IGN MISSION_ITEM: Busy")
        _ack(v, src, mi.ERROR, mt)
        return
    s.wall_recv = time.monotonic()
    if item.seq != s.seq:
        return                          # not the one requested: ignored (PX4)
    result = validate_px4(item, s.int_mode, mt)
    if result != mi.ACCEPTED:
        v.statustext(2, "IGN MISSION_ITEM: Invalid item")
        _ack(v, src, result, mt)
        s.state, s.upload = IDLE, None
        return
    s.upload.append(item)
    s.seq = item.seq + 1
    if s.seq <= s.last:
        _request(v, s)
        return
    s.state = IDLE
    _store(sim, v, mt, s.upload)
    s.upload = None
    _ack(v, src, mi.ACCEPTED, mt)


# -- download --------------------------------------------------------------------------------------
def handle_request_list(sim, v, msg) -> None:
    s, src, mt = v.mission, _src(msg), _mission_type(msg)
    if s.state == SENDLIST and s.seq >= len(list_of(v, s.mission_type)):
        s.state = IDLE                  # a quick reconnect: the last download was complete
    if s.state == GETLIST or (s.state == SENDLIST and (src != s.partner or mt != s.mission_type)):
        v.statustext(6, "Mission download request ignored, already active")
        return
    s.state, s.partner, s.seq, s.mission_type = SENDLIST, src, 0, mt
    s.wall_recv = time.monotonic()
    v.send(v.mav.mission_count_encode(src[0], src[1], len(list_of(v, mt)), mt))


def handle_request_item(sim, v, msg) -> None:
    s, src = v.mission, _src(msg)
    s.int_mode = msg.get_type() == "MISSION_REQUEST_INT"
    if src != s.partner or s.state != SENDLIST:
        if s.state == GETLIST:
            v.statustext(2, "WPM: REJ. CMD: Busy")
        return                          # no download: silently ignored (PX4)
    if _mission_type(msg) != s.mission_type:
        return                          # another list's request: ignored (a PX4_WARN)
    items = list_of(v, s.mission_type)
    s.wall_recv = time.monotonic()
    if msg.seq == s.seq and s.seq < len(items):
        s.seq += 1
    elif msg.seq != s.seq - 1 or msg.seq >= len(items):
        s.state = IDLE
        _ack(v, src, mi.ERROR, s.mission_type)
        v.statustext(2, "WPM: REJ. CMD: Req. WP was unexpected")
        return
    item = items[msg.seq]
    if s.mission_type == FENCE:         # format_mavlink_mission_item builds a fence item afresh
        item = replace(item, frame=mi.FRAME_GLOBAL_INT if s.int_mode else mi.FRAME_GLOBAL,
                       params=(item[1], 0.0, 0.0, 0.0))
    v.send(mi.encode(v, item, src[0], src[1], as_int=s.int_mode,
                     current=int(item.seq == s.current)))


def handle_ack(sim, v, msg) -> None:
    s, src = v.mission, _src(msg)
    if src != s.partner or _mission_type(msg) != s.mission_type:
        return
    if s.state == SENDLIST:
        s.state = IDLE
    elif s.state == GETLIST and msg.type == mi.UNSUPPORTED:
        s.int_mode = not s.int_mode     # the partner cannot do this kind of item: the other one
        _request(v, s)
    elif s.state == GETLIST and msg.type == mi.OPERATION_CANCELLED:
        s.state, s.upload = IDLE, None


# -- clear, set current ------------------------------------------------------------------------
def handle_clear_all(sim, v, msg) -> None:
    """The list of the message's type, or all three (MAV_MISSION_TYPE_ALL), cleared."""
    mt = _mission_type(msg)
    if v.mission.state != IDLE:
        v.statustext(2, "WPM: IGN CLEAR CMD: Busy")
        return
    if mt not in MAX_COUNT and mt != ALL_TYPES:
        _ack(v, _src(msg), mi.ERROR, mt)
        return
    for t in MAX_COUNT:
        if mt in (t, ALL_TYPES):
            _store(sim, v, t, [])
    _ack(v, _src(msg), mi.ACCEPTED, mt)


def set_current(sim, v, seq: int) -> bool:
    """Make ``seq`` the current item (flown from there if the mission is running)."""
    s = v.mission
    if not 0 <= seq < len(s.items):
        return False
    s.current = seq
    if s.run is not None:
        s.run = None
        v.flavour.mission.changed(sim, v)
    send_current(sim, v)
    return True


def handle_set_current(sim, v, msg) -> None:
    if v.mission.state != IDLE:
        v.statustext(2, "WPM: IGN WP CURR CMD: Busy")
        return
    if not set_current(sim, v, int(msg.seq)):
        v.statustext(2, "WPM: WP CURR CMD: Not in list")


def update(sim, v) -> None:
    """PX4's ``MavlinkMissionManager::send``: a request repeated after RETRY_S, a transfer
    dropped after TIMEOUT_S without an answer."""
    s = v.mission
    if s.state == IDLE:
        return
    now = time.monotonic()
    if now - s.wall_recv > TIMEOUT_S:
        s.state, s.upload = IDLE, None
        v.statustext(2, "Operation timeout")
    elif s.state == GETLIST and now - s.wall_sent > RETRY_S:
        _request(v, s)


HANDLERS = {
    "MISSION_REQUEST_LIST": handle_request_list,
    "MISSION_COUNT": handle_count,
    "MISSION_CLEAR_ALL": handle_clear_all,
    "MISSION_REQUEST_INT": handle_request_item,
    "MISSION_REQUEST": handle_request_item,
    "MISSION_ITEM_INT": handle_item,
    "MISSION_ITEM": handle_item,
    "MISSION_ACK": handle_ack,
    "MISSION_SET_CURRENT": handle_set_current,
}
