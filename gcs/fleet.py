"""The fleet table: one row per vehicle, built from standard MAVLink telemetry only.

Row fields and where they come from
    sysid                 the frame header (component 1 = the autopilot, as MAVSDK and QGC count)
    autopilot, mode       HEARTBEAT: ``autopilot`` 12 (PX4) decodes ``custom_mode`` as
                          ``(main << 16) | (sub << 24)`` (``vehicle_sim.protocol.px4_mode_name``),
                          3 (ArduPilot) with ArduCopter's table; only when base_mode bit 1
                          (custom mode enabled) is set, else ``"BASE<base_mode>"``
    armed                 HEARTBEAT base_mode bit 128 (SAFETY_ARMED)
    north/east/down_m     LOCAL_POSITION_NED (x north, y east, z down; metres from home)
    lat/lon_deg, alt_m    GLOBAL_POSITION_INT (degE7, mm AMSL); rel_alt_m = relative_alt
    battery_pct           BATTERY_STATUS id 0 ``battery_remaining`` (SYS_STATUS's as fallback)
    water_pct             BATTERY_STATUS with battery_function 4 (PAYLOAD) or id 1: the simulator
                          reports the water tank as a second battery whose ``remaining`` is the
                          water left (100 for an unlimited tank)
    heartbeat_age_s       GCS wall seconds since the last HEARTBEAT (``link_lost`` past 3 s,
                          MAVSDK's disconnect rule)
    rx_packets, lost      every frame of any component of the system; ``lost`` from gaps in the
                          MAVLink sequence number, counted per (sysid, compid, source address)
                          stream (each sender has its own counter), with wrap at 255 (see
                          ``SeqCounter``)
    phase                 see ``infer_phase``

Times: ``now`` is the GCS's monotonic wall clock; ``sim_time_s`` is the vehicle's own
``time_boot_ms`` (in swarmfire, the world's clock, shared by every vehicle).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from vehicle_sim.protocol import GCS_SYSID, px4_mode_name

__all__ = ["SeqCounter", "VehicleState", "Fleet", "decode_mode", "infer_phase",
           "PHASES", "PHASE_CODES", "LINK_LOST_S", "MAV_COMP_ID_ONBOARD_COMPUTER"]

LINK_LOST_S = 3.0                    # MAVSDK disconnects a system after 3 s without HEARTBEAT
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_BATTERY_FUNCTION_PAYLOAD = 4
_NOT_VEHICLES = (6, 18)              # MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER
MAV_COMP_ID_ONBOARD_COMPUTER = 191   # where a per-vehicle mission computer announces its phase

# Swarm phases.  Codes are what the mission layer sends in NAMED_VALUE_INT "SF_PHASE".
PHASES = ("idle", "searching", "approaching", "quenching", "returning", "lost")
PHASE_CODES = {0: "idle", 1: "searching", 2: "approaching", 3: "quenching", 4: "returning"}
ANNOUNCE_FRESH_S = 5.0               # an announced phase wins for this many wall seconds
FIRE_FRESH_S = 5.0                   # a detected FIRE_REPORT counts this many sim seconds
WATER_FRESH_S = 10.0                 # water falling within this many sim seconds: spraying
DEFAULT_SPRAY_RANGE_M = 30.0         # scenario [quench] spray_range_m of the paper

_ARDUCOPTER = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
               6: "RTL", 7: "CIRCLE", 9: "LAND", 16: "POSHOLD", 17: "BRAKE", 21: "SMART_RTL"}


def decode_mode(autopilot: int, base_mode: int, custom_mode: int) -> str:
    """Human mode name from a HEARTBEAT (PX4: ``OFFBOARD``, ``AUTO.LOITER``...)."""
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"BASE{base_mode}"
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_mode_name(custom_mode)
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return _ARDUCOPTER.get(custom_mode, f"MODE{custom_mode}")
    return f"CUSTOM{custom_mode}"


class SeqCounter:
    """Packets lost from the 8-bit MAVLink sequence number of one (sysid, compid) stream.

    The first frame sets the reference.  Then for each frame ``gap = (seq - (last + 1)) mod 256``:
    ``gap == 0`` in order; ``gap == 255`` (seq == last) a duplicate, not counted; a gap of
    ``REORDER_WINDOW`` or more below 256 (seq a little behind last) a late, reordered frame,
    which un-counts one loss and keeps ``last``; anything else counts ``gap`` frames lost.  So
    losing 256 or more frames in a row is under-counted by a multiple of 256 (as every MAVLink
    tool does); a heartbeat-age check catches that kind of outage instead.
    """

    REORDER_WINDOW = 224            # gaps >= this (i.e. up to 32 behind) are reordering

    __slots__ = ("last", "received", "lost", "duplicates", "reordered")

    def __init__(self):
        self.last: int | None = None
        self.received = 0
        self.lost = 0
        self.duplicates = 0
        self.reordered = 0

    def update(self, seq: int) -> int:
        """Account one frame; returns the frames newly counted lost (0 or more)."""
        seq &= 0xFF
        self.received += 1
        if self.last is None:
            self.last = seq
            return 0
        gap = (seq - self.last - 1) & 0xFF
        if gap == 0:
            self.last = seq
            return 0
        if gap == 255:
            self.duplicates += 1
            return 0
        if gap >= self.REORDER_WINDOW:
            self.reordered += 1
            if self.lost > 0:
                self.lost -= 1
            return 0
        self.lost += gap
        self.last = seq
        return gap

    @property
    def loss_ratio(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


@dataclass
class VehicleState:
    sysid: int
    first_seen: float = 0.0          # GCS wall clock (monotonic)
    last_packet: float = 0.0
    last_heartbeat: float | None = None
    autopilot: int | None = None
    vehicle_type: int | None = None
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    mode: str = "?"
    armed: bool = False
    sim_time_s: float | None = None          # latest time_boot_ms of this vehicle, s
    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    rel_alt_m: float | None = None
    battery_pct: int | None = None
    water_pct: int | None = None
    water_falling_at: float | None = None    # sim time the water level last dropped
    landed_state: int | None = None
    rx_packets: int = 0
    rx_bad: int = 0                          # set by the station from the link's per-source count
    streams: dict[int, SeqCounter] = field(default_factory=dict, repr=False)
    # phase evidence
    announced_phase: str | None = None
    announced_at: float | None = None
    swarm: int | None = None
    fire_detected_at: float | None = None    # sim time of the latest detected FIRE_REPORT
    fire_distance_m: float | None = None     # its distance to the front
    fire_id: int | None = None
    last_text: str = ""
    mission_start_s: float | None = None     # NAMED_VALUE_INT SF_START (ms) from the mission layer

    # -- derived -------------------------------------------------------------------------
    @property
    def lost(self) -> int:
        return sum(s.lost for s in self.streams.values())

    @property
    def loss_ratio(self) -> float:
        lost = self.lost
        total = lost + sum(s.received for s in self.streams.values())
        return lost / total if total else 0.0

    def heartbeat_age(self, now: float) -> float | None:
        return None if self.last_heartbeat is None else max(0.0, now - self.last_heartbeat)

    def link_lost(self, now: float) -> bool:
        age = self.heartbeat_age(now)
        return age is None or age > LINK_LOST_S

    @property
    def x_m(self) -> float | None:          # scenario frame: x east
        return self.east_m

    @property
    def y_m(self) -> float | None:          # scenario frame: y north
        return self.north_m

    def phase(self, now: float, spray_range_m: float = DEFAULT_SPRAY_RANGE_M) -> str:
        return infer_phase(self, now, spray_range_m)

    def as_dict(self, now: float, spray_range_m: float = DEFAULT_SPRAY_RANGE_M) -> dict:
        def r(x, n=2):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else round(x, n)
        age = self.heartbeat_age(now)
        return {
            "sysid": self.sysid, "autopilot": self.autopilot, "mode": self.mode,
            "custom_mode": self.custom_mode, "armed": self.armed,
            "phase": self.phase(now, spray_range_m), "swarm": self.swarm,
            "north_m": r(self.north_m), "east_m": r(self.east_m), "down_m": r(self.down_m),
            "lat_deg": r(self.lat_deg, 7), "lon_deg": r(self.lon_deg, 7), "alt_m": r(self.alt_m),
            "battery_pct": self.battery_pct, "water_pct": self.water_pct,
            "heartbeat_age_s": r(age, 3), "link_lost": self.link_lost(now),
            "rx_packets": self.rx_packets, "lost": self.lost, "rx_bad": self.rx_bad,
            "loss_ratio": round(self.loss_ratio, 5), "sim_time_s": r(self.sim_time_s, 3),
        }


def infer_phase(v: VehicleState, now: float, spray_range_m: float = DEFAULT_SPRAY_RANGE_M) -> str:
    """The swarm phase of one vehicle, from MAVLink alone, first rule that holds:

    1. link lost (no HEARTBEAT for 3 s): ``lost``;
    2. a phase the mission layer announced (NAMED_VALUE_INT ``SF_PHASE`` or STATUSTEXT
       ``PHASE <name>``) within the last 5 wall seconds: that phase;
    3. disarmed: ``idle``; mode AUTO.RTL or AUTO.LAND: ``returning``;
    4. water left fell within the last 10 sim seconds (it only falls while spraying): ``quenching``;
    5. a detected FIRE_REPORT within the last 5 sim seconds with the front within the spray
       range (30 m, the scenario's ``spray_range_m``): ``quenching``; farther: ``approaching``;
    6. otherwise (armed, flying): ``searching``.
    Rules 4-5 are inference: a vehicle passing close by a fire it is not assigned to looks
    like it is quenching.  With an unlimited tank (the simulator's default) rule 4 never fires.
    """
    if v.link_lost(now):
        return "lost"
    if v.announced_phase is not None and v.announced_at is not None \
            and now - v.announced_at <= ANNOUNCE_FRESH_S:
        return v.announced_phase
    if not v.armed:
        return "idle"
    if v.mode in ("AUTO.RTL", "AUTO.LAND", "RTL", "LAND"):
        return "returning"
    t = v.sim_time_s
    if t is not None and v.water_falling_at is not None and t - v.water_falling_at <= WATER_FRESH_S:
        return "quenching"
    if t is not None and v.fire_detected_at is not None and t - v.fire_detected_at <= FIRE_FRESH_S:
        if v.fire_distance_m is not None and v.fire_distance_m <= spray_range_m:
            return "quenching"
        return "approaching"
    return "searching"


class Fleet:
    """The fleet table, keyed by system id; ``update(msg, now)`` takes any decoded message."""

    def __init__(self):
        self.vehicles: dict[int, VehicleState] = {}
        self._handlers = {
            "HEARTBEAT": self._heartbeat, "SYS_STATUS": self._sys_status,
            "LOCAL_POSITION_NED": self._local, "GLOBAL_POSITION_INT": self._global,
            "BATTERY_STATUS": self._battery, "EXTENDED_SYS_STATE": self._ext_state,
            "NAMED_VALUE_INT": self._named_int, "STATUSTEXT": self._statustext,
        }

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self):
        return iter(sorted(self.vehicles.values(), key=lambda v: v.sysid))

    def get(self, sysid: int) -> VehicleState | None:
        return self.vehicles.get(sysid)

    @property
    def mission_start_s(self) -> float | None:
        """The mission's start on the vehicles' clock, as the mission layer announced it (None
        without one): fires seen before it count as detected at the start, as the mission
        layer counts them."""
        starts = [v.mission_start_s for v in self.vehicles.values() if v.mission_start_s is not None]
        return max(starts) if starts else None

    def update(self, msg, now: float, src=None) -> VehicleState | None:
        """Account one decoded message (``src``: the address it came from, when known); returns
        the row it touched (None for GCS/unknown ids).  Sequence numbers are counted per
        (component, source address): two senders may share a component id (a companion computer
        and the mission layer's announcer both speak as component 191 of a vehicle), each with
        its own counter, and interleaving them is not loss."""
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if sysid == 0 or sysid == GCS_SYSID:
            return None                         # 0 is broadcast; 255 is the usual GCS id
        name = msg.get_type()
        v = self.vehicles.get(sysid)
        if v is None:
            if not (name == "HEARTBEAT" and compid == 1 and msg.type not in _NOT_VEHICLES):
                # Like QGC: a vehicle exists once its autopilot (component 1) sent a HEARTBEAT
                # (not a GCS's or an onboard computer's).  Earlier frames are not counted.
                return None
            v = self.vehicles[sysid] = VehicleState(sysid, first_seen=now)
        v.rx_packets += 1
        v.last_packet = now
        s = v.streams.get((compid, src))
        if s is None:
            s = v.streams[(compid, src)] = SeqCounter()
        s.update(msg.get_seq())
        tb = getattr(msg, "time_boot_ms", None)
        if tb is not None and compid == 1:
            v.sim_time_s = tb / 1000.0
        h = self._handlers.get(name)
        if h is not None:
            h(v, msg, compid, now)
        return v

    # -- handlers ------------------------------------------------------------------------
    @staticmethod
    def _heartbeat(v, m, compid, now):
        if compid != 1:
            return
        v.last_heartbeat = now
        v.autopilot, v.vehicle_type = m.autopilot, m.type
        v.base_mode, v.custom_mode, v.system_status = m.base_mode, m.custom_mode, m.system_status
        v.armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        v.mode = decode_mode(m.autopilot, m.base_mode, m.custom_mode)

    @staticmethod
    def _sys_status(v, m, compid, now):
        if compid == 1 and v.battery_pct is None and m.battery_remaining >= 0:
            v.battery_pct = int(m.battery_remaining)

    @staticmethod
    def _local(v, m, compid, now):
        if compid == 1:
            v.north_m, v.east_m, v.down_m = float(m.x), float(m.y), float(m.z)
            v.vn_mps, v.ve_mps = float(m.vx), float(m.vy)

    @staticmethod
    def _global(v, m, compid, now):
        if compid == 1:
            v.lat_deg, v.lon_deg = m.lat / 1e7, m.lon / 1e7
            v.alt_m, v.rel_alt_m = m.alt / 1000.0, m.relative_alt / 1000.0

    @staticmethod
    def _battery(v, m, compid, now):
        if compid != 1 or m.battery_remaining < 0:
            return
        if m.battery_function == MAV_BATTERY_FUNCTION_PAYLOAD or m.id == 1:
            if v.water_pct is not None and m.battery_remaining < v.water_pct:
                v.water_falling_at = v.sim_time_s
            v.water_pct = int(m.battery_remaining)
        elif m.id == 0:
            v.battery_pct = int(m.battery_remaining)

    @staticmethod
    def _ext_state(v, m, compid, now):
        if compid == 1:
            v.landed_state = m.landed_state

    @staticmethod
    def _named_int(v, m, compid, now):
        name = _text(m.name)
        if name == "SF_PHASE":
            phase = PHASE_CODES.get(int(m.value))
            if phase is not None:
                v.announced_phase, v.announced_at = phase, now
        elif name == "SF_SWARM":
            v.swarm = int(m.value) if m.value >= 0 else None
        elif name == "SF_START" and m.value >= 0:
            v.mission_start_s = int(m.value) / 1000.0

    @staticmethod
    def _statustext(v, m, compid, now):
        text = _text(m.text)
        v.last_text = text
        if text.startswith("PHASE "):
            word = text[6:].strip().lower()
            if word in PHASES and word != "lost":
                v.announced_phase, v.announced_at = word, now


def _text(field_value) -> str:
    if isinstance(field_value, (bytes, bytearray)):
        field_value = field_value.decode("ascii", "replace")
    return str(field_value).split("\x00", 1)[0].strip()
