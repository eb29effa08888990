"""The mission layer's MAVLink connection to every vehicle: sockets, encoders, parsers, telemetry.

One non-blocking UDP socket per vehicle, bound to ``127.0.0.1:0`` and sending to the vehicle's
port (``vehicle_sim.protocol.port_of``): a vehicle streams to whoever talked to it last, so each
socket is that vehicle's own link, with its own sequence numbers (docs/mission_layer.md, "Why one
socket per vehicle").  One ``selectors`` loop reads all of them.  Each link has one encoder
(``srcSystem`` = ``MISSION_SYSID`` 251, ``srcComponent`` = 191) and one parser, both from the
dialect passed in (nothing global).  Only frames from the vehicle's own system id and component 1
(the autopilot) update its flight state; the autopilot's HEARTBEAT picks its flying conventions
(``autopilot.conventions_of``).

A companion computer of the vehicle (its system id, another component: ``swarmfire sense``) is a
sensor source exactly as the autopilot would be: its ``_COMPANION_MESSAGES`` go to the same
handlers, and its HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER) records it in ``VehicleLink.companion``;
nothing else it sends touches the vehicle's state (its clock is not the vehicle's).
``standard_only=True`` ignores our dialect's sensor messages, as a vehicle without our dialect
would never send them (``swarmfire mission --sensors standard``).
"""
from __future__ import annotations

import selectors
import socket
import time
from collections import Counter
from dataclasses import dataclass, field

from mission.link.mavlink.autopilot import PX4, Conventions, conventions_of
from vehicle_sim.protocol import (MISSION_SYSID, add_to_batch, batched, port_of, sent_together,
                                  sysid_of)
from vehicle_sim.protocol.intake import LINK_ID_MISSION, Intake, Signing
from vehicle_sim.protocol.loop import close_registered, datagrams, udp_socket

__all__ = ["MISSION_SYSID", "MISSION_COMPID", "VehicleLink", "Fleet"]

MISSION_COMPID = 191           # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAX_DATAGRAMS_PER_WAKE = 512


@dataclass
class VehicleLink:
    instance: int
    sysid: int
    port: int
    sock: socket.socket = field(repr=False)
    host: str = "127.0.0.1"               # the vehicle's address (``--host``, resolved)
    mav: object = field(default=None, repr=False)
    intake: object = field(default=None, repr=False)   # drop counts by kind (protocol.intake)
    # link health
    last_heartbeat_wall: float | None = None
    last_rx_wall: float | None = None     # any valid frame from the vehicle
    silent_attempts: int = 0              # lockstep: tick attempts in a row it did not answer
    rx: int = 0
    rx_bad: int = 0
    rx_stale: int = 0                     # lockstep: frames of a late (older) tick observation
    lost: bool = False
    # state from telemetry
    custom_mode: int | None = None
    autopilot: int | None = None      # HEARTBEAT.autopilot (12 PX4, 3 ArduPilot)
    conv: Conventions = PX4           # how to fly it (from ``autopilot``)
    params: dict = field(default_factory=dict)    # PARAM_VALUE: name -> value (float)
    named: dict = field(default_factory=dict)     # NAMED_VALUE_FLOAT: name -> (time_ms, value)
    armed: bool = False
    sys_status: object = None
    landed_state: int | None = None
    batteries: dict = field(default_factory=dict)  # BATTERY_STATUS id -> latest message
    ned: tuple | None = None          # (north, east, down) m
    ned_vel: tuple | None = None      # (vn, ve, vd) m/s
    ned_ms: int = 0                   # time_boot_ms of ``ned``
    time_ms: int = 0                  # latest time_boot_ms of any message
    thermal: object = None            # latest THERMAL_READING
    fires: dict = field(default_factory=dict)     # fire id -> latest FIRE_REPORT
    first_detected_ms: dict = field(default_factory=dict)   # fire id -> earliest detected report
    ready_tick: int = -1              # latest LOCKSTEP_READY tick
    acks: dict = field(default_factory=dict)      # command -> latest result
    texts: list = field(default_factory=list)
    companion: int | None = None      # component id of a companion computer heard (HEARTBEAT)
    companion_rx: int = 0             # frames taken from a companion
    batch_buf: bytearray | None = field(default=None, repr=False)   # a datagram being filled
    held: list | None = field(default=None, repr=False)     # ``protocol.sent_together``: sent later

    @property
    def altitude_m(self) -> float:
        return -self.ned[2] if self.ned is not None else 0.0

    def write(self, buf: bytes) -> None:          # file-like sink for the encoder
        if self.batch_buf is None:
            self._sendto(buf)
        else:
            add_to_batch(self.batch_buf, buf, self._sendto)

    def flush(self) -> None:
        if self.batch_buf:
            self._sendto(bytes(self.batch_buf))
            self.batch_buf.clear()

    def start_batch(self) -> None:
        self.batch_buf = bytearray()

    def end_batch(self) -> None:
        self.batch_buf = None

    def _sendto(self, buf: bytes) -> None:
        if self.held is not None:
            self.held.append((self.send_now, (buf,)))
            return
        self.send_now(buf)

    def send_now(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, (self.host, self.port))
        except OSError:
            pass


class Fleet:
    """Links to vehicles 0..n-1 of one simulator (or n PX4 SITL instances) on ``host``."""

    def __init__(self, n: int, dialect, base_port: int, host: str = "127.0.0.1",
                 on_text=None, signing_key: bytes | None = None, on_fire_out=None,
                 standard_only: bool = False):
        self.standard_only = standard_only
        self.signing = None if signing_key is None else Signing(signing_key, LINK_ID_MISSION)
        self.on_text = on_text            # callback(link, text) for every STATUSTEXT
        self.on_fire_out = on_fire_out    # callback(link, fire_id, out_time_ms, peak_area) per FIRE_OUT
        self._sel = selectors.DefaultSelector()
        self.links: list[VehicleLink] = []
        addr = socket.gethostbyname(host)
        try:
            for i in range(n):
                s = udp_socket(("127.0.0.1", 0) if addr.startswith("127.") else ("0.0.0.0", 0))
                link = VehicleLink(i, sysid_of(i), port_of(i, base_port), s, host=addr)
                link.mav = dialect.MAVLink(link, srcSystem=MISSION_SYSID, srcComponent=MISSION_COMPID)
                if self.signing is not None:
                    self.signing.sign_outgoing(link.mav)
                link.intake = Intake(dialect, signing=self.signing, src_system=MISSION_SYSID,
                                     src_component=MISSION_COMPID)
                self.links.append(link)
                self._sel.register(s, selectors.EVENT_READ, link)
        except OSError:
            self.close()
            raise

    def __iter__(self):
        return iter(self.links)

    def close(self) -> None:
        for link in self.links:
            close_registered(self._sel, link.sock)
        self.links = []

    # -- sending ---------------------------------------------------------------------------
    @staticmethod
    def batch(link: VehicleLink):
        """``with fleet.batch(link):`` the frames sent inside go out packed (``protocol.batched``)."""
        return batched(link, nested=link.batch_buf is not None)

    def together(self):
        """Every datagram sent inside goes out at the end, back to back, in order
        (``protocol.sent_together``): lockstep's tick wakes the simulator once, not per vehicle."""
        return sent_together(self.links)

    def heartbeat(self, link: VehicleLink) -> None:
        link.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                MAV_STATE_ACTIVE)

    def command(self, link: VehicleLink, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        link.acks.pop(command, None)
        link.mav.command_long_send(link.sysid, 1, command, 0, *p)

    # -- receiving -------------------------------------------------------------------------
    def poll(self, timeout: float) -> None:
        """Read every queued datagram (waiting up to ``timeout`` s for the first)."""
        for key, _ in self._sel.select(timeout):
            for data, _ in datagrams(key.data.sock, MAX_DATAGRAMS_PER_WAKE):
                self._datagram(key.data, data)

    def bad_counts(self) -> dict:
        """Frames dropped by every link's intake, by kind."""
        total = Counter()
        for link in self.links:
            total.update(link.intake.counts)
        return dict(total)

    def refresh_signing(self) -> None:
        for link in self.links:
            Signing.refresh(link.mav)

    def _companion(self, link: VehicleLink, m, name: str, now: float) -> None:
        """A frame of another component of the vehicle's system: a companion's sensor messages
        are handled as the autopilot's would be; its HEARTBEAT names it."""
        if name == "HEARTBEAT":
            if m.type == MAV_TYPE_ONBOARD_CONTROLLER:
                link.companion = m.get_srcComponent()
            return
        if name not in _COMPANION_MESSAGES or (self.standard_only and name in _DIALECT_SENSORS):
            return
        link.companion_rx += 1
        self._handle(link, m, name, now)

    def _handle(self, link: VehicleLink, m, name: str, now: float) -> None:
        h = _HANDLERS.get(name)
        if h is not None:
            try:
                h(self, link, m, now)
            except (TypeError, ValueError, OverflowError):   # a value we cannot use: drop it
                link.intake.counts["handler_error"] += 1
                link.rx_bad = link.intake.bad

    def _datagram(self, link: VehicleLink, data: bytes) -> None:
        msgs = link.intake.parse(data)     # garbage, MAVLink 1, unsigned... dropped and counted
        link.rx_bad = link.intake.bad
        now = time.monotonic()
        # lockstep: a tick observation ends with its LOCKSTEP_READY; one older than the latest
        # seen is a late copy (jitter) or a repeat: its telemetry would overwrite newer values
        if len(msgs) > 1 and msgs[-1].get_type() == "LOCKSTEP_READY" and \
                msgs[-1].tick < link.ready_tick:
            link.rx_stale += len(msgs) - 1
            msgs = msgs[-1:]
        for m in msgs:
            name = m.get_type()
            if m.get_srcSystem() != link.sysid:
                continue
            if m.get_srcComponent() != 1:            # a companion computer's sensor values
                self._companion(link, m, name, now)
                continue
            if self.standard_only and name in _DIALECT_SENSORS:
                continue
            link.rx += 1
            link.last_rx_wall = now
            link.silent_attempts = 0
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None:
                link.time_ms = max(link.time_ms, int(tb))
            self._handle(link, m, name, now)


def _heartbeat(fleet, link, m, now):
    link.last_heartbeat_wall = now
    if link.autopilot != m.autopilot:
        link.autopilot = int(m.autopilot)
        link.conv = conventions_of(link.autopilot)
    link.custom_mode = m.custom_mode
    link.armed = bool(m.base_mode & 128)


def _sys_status(fleet, link, m, now):
    link.sys_status = m


def _ext_state(fleet, link, m, now):
    link.landed_state = m.landed_state


def _battery(fleet, link, m, now):
    link.batteries[int(m.id)] = m


# A sample older than the latest one kept (a datagram delayed past a newer one: jitter) is
# dropped, unless it is much older: then the vehicle's clock restarted.
REBOOT_BACKSTEP_MS = 10_000


def _stale(link, m, kept_ms: int, kept_tick: int | None = None) -> bool:
    """Whether sample ``m`` is older than the one kept (then counted in ``rx_stale``): by its
    ``time_boot_ms`` and, for samples of a tick, in the same ms by its ``tick``."""
    t = int(m.time_boot_ms)
    if kept_ms - REBOOT_BACKSTEP_MS < t < kept_ms or \
            (kept_tick is not None and t == kept_ms and m.tick < kept_tick):
        link.rx_stale += 1
        return True
    return False


def _text_of(x) -> str:
    """A char[] field as text (bytes decoded), cut at its first NUL."""
    if isinstance(x, (bytes, bytearray)):
        x = x.decode("ascii", "replace")
    return str(x).split("\x00", 1)[0]


def _local(fleet, link, m, now):
    if _stale(link, m, link.ned_ms):
        return
    link.ned_ms = int(m.time_boot_ms)
    link.ned = (m.x, m.y, m.z)
    link.ned_vel = (m.vx, m.vy, m.vz)


def _thermal(fleet, link, m, now):
    old = link.thermal
    if old is None or not _stale(link, m, int(old.time_boot_ms), old.tick):
        link.thermal = m


def _fire(fleet, link, m, now):
    if m.flags & 1:                  # P > gamma: the earliest such report is the detection
        t, first = int(m.time_boot_ms), link.first_detected_ms.get(int(m.fire_id))
        if first is None or t < first:
            link.first_detected_ms[int(m.fire_id)] = t
    old = link.fires.get(int(m.fire_id))
    if old is None or not _stale(link, m, int(old.time_boot_ms), old.tick):
        link.fires[int(m.fire_id)] = m


def _ack(fleet, link, m, now):
    link.acks[int(m.command)] = int(m.result)


def _ready(fleet, link, m, now):
    link.ready_tick = max(link.ready_tick, int(m.tick))
    link.time_ms = max(link.time_ms, int(m.time_boot_ms))


def _text(fleet, link, m, now):
    t = _text_of(m.text).strip()
    link.texts.append(t)
    if len(link.texts) > 200:
        del link.texts[:100]
    if fleet.on_text is not None:
        fleet.on_text(link, t)


def _param(fleet, link, m, now):
    link.params[_text_of(m.param_id)] = float(m.param_value)


def _named(fleet, link, m, now):
    name = _text_of(m.name)
    old = link.named.get(name)
    if old is not None and _stale(link, m, old[0]):
        return
    link.named[name] = (int(m.time_boot_ms), float(m.value))


def _fire_out(fleet, link, m, now):
    if fleet.on_fire_out is not None:
        fleet.on_fire_out(link, int(m.fire_id), int(m.out_time_ms), float(m.peak_area))


_HANDLERS = {"FIRE_OUT": _fire_out, "HEARTBEAT": _heartbeat, "SYS_STATUS": _sys_status,
             "EXTENDED_SYS_STATE": _ext_state, "BATTERY_STATUS": _battery,
             "LOCAL_POSITION_NED": _local, "THERMAL_READING": _thermal, "FIRE_REPORT": _fire,
             "COMMAND_ACK": _ack, "LOCKSTEP_READY": _ready, "STATUSTEXT": _text,
             "PARAM_VALUE": _param, "NAMED_VALUE_FLOAT": _named}
# what a vehicle without the swarmfire dialect never sends (``standard_only``)
_DIALECT_SENSORS = frozenset({"THERMAL_READING", "FIRE_REPORT"})
# what a companion computer of the vehicle is a source of (its sensor, the fire world's truth)
_COMPANION_MESSAGES = frozenset({"THERMAL_READING", "FIRE_REPORT", "FIRE_OUT", "STATUSTEXT",
                                 "NAMED_VALUE_FLOAT"})

