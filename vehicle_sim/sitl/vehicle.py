"""One simulated vehicle's endpoint state: its socket, its MAVLink encoder/parser and its
autopilot state (arming, mode, vertical state, setpoint, streams, parameters).

The horizontal state (position, velocity) lives in the shared ``World`` row ``instance``; this
object holds only what the flight-stack layer adds on top of it.
"""
from __future__ import annotations

import functools
import math
import socket
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v10 import common as mavlink1_common

from vehicle_sim.protocol import Px4Mode, add_to_batch, batched, px4_custom_mode
from vehicle_sim.protocol.intake import Intake

__all__ = ["Vehicle", "Setpoint", "Peer", "statustext_chunks", "mavlink1_copy", "MAX_PEERS", "PEER_TIMEOUT_WALL_S", "MODE_HOLD", "MODE_OFFBOARD", "MODE_TAKEOFF", "MODE_LAND",
           "MODE_RTL", "MODE_MISSION", "LANDED_ON_GROUND", "LANDED_IN_AIR", "LANDED_TAKEOFF", "LANDED_LANDING"]

MODE_HOLD = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER)        # 50593792
MODE_OFFBOARD = px4_custom_mode(Px4Mode.MAIN_OFFBOARD)                   # 393216
MODE_TAKEOFF = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_TAKEOFF)
MODE_LAND = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LAND)
MODE_RTL = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_RTL)
MODE_MISSION = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_MISSION)   # ArduCopter's AUTO too

# MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4

STATUSTEXT_LEN = 50             # characters of STATUSTEXT.text
STATUSTEXT_MAX_CHUNKS = 256     # chunk_seq is a uint8


def statustext_chunks(raw: bytes) -> list[bytes]:
    """A text cut into STATUSTEXT chunks as ArduPilot's GCS::send_textv cuts it (GCS_Common.cpp;
    PX4's STATUSTEXT stream the same way): 50 characters each, in order; a text that fills its
    last chunk exactly gets one empty chunk more, since a chunk with a NUL in it is how a
    receiver knows the text ended (STATUSTEXT.chunk_seq).  Up to 50 characters: one chunk."""
    if len(raw) <= STATUSTEXT_LEN:
        return [raw]
    raw = raw[:STATUSTEXT_LEN * (STATUSTEXT_MAX_CHUNKS - 1)]
    chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    return chunks


@dataclass
class Setpoint:
    """The last valid SET_POSITION_TARGET_LOCAL_NED, resolved to the scenario frame."""
    p_ref: np.ndarray | None      # (2,) m, scenario frame; None: velocity only
    v_ff: np.ndarray              # (2,) m/s, scenario frame
    alt_m: float | None           # altitude target (up), None: keep
    yaw_rad: float | None         # NED yaw, None: follow the velocity
    t_s: float                    # sim time received
    wall_s: float = -math.inf     # wall (monotonic) time received


# Every ground station that talks to a vehicle is served, as a real autopilot serves each remote
# of its UDP link: streams and STATUSTEXTs go to every peer heard from lately, the answers to a
# datagram (COMMAND_ACK, PARAM_VALUE, MISSION_COUNT ...) to the peer that sent it (and
# ``--gcs-out``).  A peer silent for PEER_TIMEOUT_WALL_S wall seconds is forgotten; past
# MAX_PEERS the one heard from longest ago is.
MAX_PEERS = 8
PEER_TIMEOUT_WALL_S = 30.0


@dataclass
class Peer:
    onboard: bool = False        # its HEARTBEAT says MAV_TYPE_ONBOARD_CONTROLLER
    heard_wall: float = 0.0      # monotonic time of its last valid frame
    mavlink1: bool = False       # answered in MAVLink 1 (PX4 flavour: until it sends MAVLink 2)


# MAVLink 1 copies of outgoing messages: pymavlink's own MAVLink 1 build of common.xml packs them
# (base fields only, as a MAVLink 1 frame must be: force_mavlink1 on a MAVLink 2 module would keep
# the extension fields).  A message without a MAVLink 1 form (an id above 255: our dialect's,
# LOCKSTEP_*; not in common.xml) is not sent to a MAVLink 1 peer, as the C library's
# _mav_finalize_message_chan_send drops it ("can't send 16 bit messages").
_V1_MAGIC = 0xFE
@functools.cache
def _v1_class(name: str, msg_id: int):
    cls = getattr(mavlink1_common, name, None)
    return cls if cls is not None and cls.id == msg_id and cls.id <= 255 else None


def mavlink1_copy(msg):
    """``msg`` as a message of the MAVLink 1 module, or None when it has no MAVLink 1 form."""
    cls = _v1_class(type(msg).__name__, msg.get_msgId())   # (not msg.id: STATUSTEXT has an id)
    if cls is None:
        return None
    # a char[] field is kept raw as ``_<name>_raw`` (bytes), which the constructor takes
    return cls(*(getattr(msg, f"_{f}_raw", getattr(msg, f)) for f in cls.fieldnames))


class _Link:
    """File-like sink for the pymavlink encoder: one frame per datagram to every destination, or,
    inside ``Vehicle.batch()``, whole frames packed into datagrams of up to ``BATCH_BYTES`` (the
    simulator batches each physics step's streams and each answer; a lone frame goes alone)."""

    def __init__(self, vehicle: "Vehicle"):
        self.v = vehicle
        self.buf: bytearray | None = None       # a batch being filled (None: no batch)
        self.buf1: bytearray | None = None      # its MAVLink 1 frames (to the MAVLink 1 peers)
        self.held: list | None = None           # ``protocol.sent_together``: sent later

    def write(self, buf: bytes) -> None:
        """One frame; it goes to the peers of its version (its first byte, the magic)."""
        batch = self.buf if buf[0] != _V1_MAGIC else self.buf1
        if batch is None:
            self._sendto(buf)
        else:
            add_to_batch(batch, buf, self._sendto)

    def flush(self) -> None:
        for b in (self.buf, self.buf1):
            if b:
                self._sendto(bytes(b))
                b.clear()

    def start_batch(self) -> None:
        self.buf, self.buf1 = bytearray(), bytearray()

    def end_batch(self) -> None:
        self.buf = self.buf1 = None

    def _sendto(self, buf: bytes) -> None:
        v = self.v
        v1 = buf[0] == _V1_MAGIC
        dests = v.destinations(v1) if not v.gcs_only else v.gcs_destinations(v1)
        if self.held is not None:               # the destinations are those of now
            self.held.append((self.send_now, (buf, tuple(dests))))
        else:
            self.send_now(buf, dests)

    def send_now(self, buf: bytes, dests) -> None:
        v = self.v
        for addr in dests:
            tcp = v.tcp_peers.get(addr) if v.tcp_peers else None
            if tcp is not None:         # a TCP connection (sitl.tcp): the frames on its stream
                if tcp.send(buf):
                    v.tx_packets += 1
                else:
                    v.tx_dropped += 1
                    v.tcp_broken.append(tcp)
                continue
            try:
                v.sock.sendto(buf, addr)
                v.tx_packets += 1
            except OSError:             # (BlockingIOError and InterruptedError among them)
                v.tx_dropped += 1


@dataclass(eq=False)
class Vehicle:
    instance: int
    sysid: int
    sock: socket.socket
    port: int
    dialect: object = field(repr=False)
    gcs_out: tuple[str, int] | None = None
    # link
    peers: dict = field(default_factory=dict)     # (host, port) -> Peer, oldest first
    reply_to: tuple[str, int] | None = None       # while answering a datagram: its sender
    gcs_only: bool = False       # sending a GCS-link-only stream batch (onboard peer: see below)
    mav: object = field(default=None, repr=False)       # encoder (srcSystem=sysid, comp 1)
    rx_packets: int = 0
    rx_bad: int = 0              # datagrams/frames dropped by the intake (``intake.counts`` by kind)
    rx_errors: int = 0           # valid frames whose handler raised (answered FAILED if a command)
    reported_refused: int = 0    # signing refusals already reported in a STATUSTEXT
    rx_ignored: int = 0
    rx_stale: int = 0            # lockstep: frames of a stale datagram (a tick already flown)
    tx_packets: int = 0
    tx_dropped: int = 0
    # autopilot flavour (vehicle_sim.sitl.flavour): "px4" | "ardupilot"
    autopilot: str = "px4"
    flavour: object = field(default=None, repr=False)
    ap_mode: int = 0             # ArduCopter custom_mode (ardupilot flavour; ``mode`` is the
                                 # behaviour the shared layer flies, in PX4's numbers)
    fence_breached: bool = False
    gcs_heartbeat_s: float | None = None   # sim time of SYSID_MYGCS's last HEARTBEAT (ArduPilot)
    guided_sp_s: float = 0.0     # sim time of the last GUIDED velocity target (GUID_TIMEOUT)
    # autopilot state
    armed: bool = False
    mode: int = MODE_HOLD
    landed_state: int = LANDED_ON_GROUND
    alt_m: float = 0.0
    vz_mps: float = 0.0          # up positive
    alt_target_m: float = 0.0
    hold_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    home_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    home_alt_m: float = 0.0      # above the scenario's home_alt_m (0: on the ground)
    yaw_rad: float = 0.0
    setpoint: Setpoint | None = None
    vel_ref_xy: np.ndarray | None = None    # integrated reference for velocity-only setpoints
    spray_on: bool = False
    flight_time_s: float = 0.0
    landed_since_s: float | None = None
    rtl_phase: int = 0
    rtl_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))   # where the RTL returns
    auto_armed: bool = False     # ArduCopter's ap.auto_armed: AUTO may take off (no throttle here)
    mission: object = field(default=None, repr=False)   # sitl.missions.MissionStore
    failsafe: bool = False
    # streams: message id -> interval in sim seconds; next due time
    intervals: dict[int, float] = field(default_factory=dict)
    default_intervals: dict[int, float] = field(default_factory=dict)
    next_due: dict[int, float] = field(default_factory=dict)
    # lockstep
    tick_received: int = -1
    tick_copies: int = 1         # datagrams per tick observation (> 1 on a lossy link)
    last_repeat_wall: float = -math.inf    # last answer to a repeated LOCKSTEP_TICK
    # fault injection (Sim.fail): the vehicle has stopped answering for good
    failed: bool = False
    # reboot (sitl.reboot): the reset's sim time once accepted; silent until booting_until_s;
    # the sim time of the last boot (time_boot_ms counts from it)
    reboot_at_s: float | None = None
    booting_until_s: float | None = None
    boot_t_s: float = 0.0
    # GPS loss (sitl.gps): the loss's state while the fix is lost (or the EKF still recovers)
    gps_loss: object = field(default=None, repr=False)
    gps_fix_back: bool = False
    # sensing announcements: fire id -> sim time last announced in STATUSTEXT
    announced: dict[int, float] = field(default_factory=dict)
    params: object = field(default=None, repr=False)
    deferred: list = field(default_factory=list, repr=False)   # sent after a COMMAND_ACK
    signing: object = field(default=None, repr=False)          # protocol.intake.Signing or None
    intake: object = field(default=None, repr=False)           # protocol.intake.Intake
    _text_last: dict[str, float] = field(default_factory=dict, repr=False)
    # ArduPilot SITL's TCP port (sitl.tcp): peer key -> TcpPeer; connections whose write failed
    tcp_peers: dict = field(default_factory=dict, repr=False)
    tcp_broken: list = field(default_factory=list, repr=False)
    # MAVLink 1 (docs/sitl.md "MAVLink 1 and 2"): a peer that speaks MAVLink 1 is answered in
    # MAVLink 1 until it sends MAVLink 2 when ``answers_mavlink1`` (the flavour's: PX4's
    # MAV_PROTO_VER 0), else in MAVLink 2 from the start (ArduPilot's SERIALn_PROTOCOL 2)
    answers_mavlink1: bool = False
    rx_mavlink1: int = 0         # MAVLink 1 frames received (accepted: unsigned links only)
    mav1: object = field(default=None, repr=False)      # MAVLink 1 encoder (same link)
    statustext_id: int = 0       # the last STATUSTEXT.id of a text sent in chunks
    ftp: object = field(default=None, repr=False)       # the open MAVFTP session (sitl.ftp)

    def __post_init__(self):
        link = _Link(self)
        self.mav = self.dialect.MAVLink(link, srcSystem=self.sysid, srcComponent=1)
        self.mav1 = mavlink1_common.MAVLink(link, srcSystem=self.sysid, srcComponent=1)
        # MAVLink 1 frames cannot be signed: accepted on an unsigned link only (as PX4 and
        # ArduPilot accept them), refused with signing on
        self.intake = Intake(self.dialect, signing=self.signing, src_system=self.sysid,
                             src_component=1, accept_mavlink1=self.signing is None)
        if self.signing is not None:
            self.signing.sign_outgoing(self.mav)

    # -- link ------------------------------------------------------------------------------
    def _is_v1(self, addr) -> bool:
        p = self.peers.get(addr)
        return p is not None and p.mavlink1

    def destinations(self, mavlink1: bool = False):
        """Every peer of that MAVLink version (or, while answering a datagram, its sender if it
        is) and ``--gcs-out`` (a MAVLink 2 link: the GCS and mission layer take our dialect),
        always last: a harness that is ``--gcs-out`` (vehicle_sim.testing) then knows, once its
        copy is in, that every other peer's copy of the same datagram was sent before it."""
        peers = (self.reply_to,) if self.reply_to is not None else self.peers
        out = self.gcs_out
        for addr in peers:
            if addr != out and self._is_v1(addr) == mavlink1:
                yield addr
        if out is not None and (self._is_v1(out) if out in peers else False) == mavlink1:
            yield out

    def gcs_destinations(self, mavlink1: bool = False):
        """Where a stream the onboard peers do not take goes: the GCS link, and every peer but
        the companion computers (PX4 runs its onboard link with a smaller stream set)."""
        for addr in self.destinations(mavlink1):
            p = self.peers.get(addr)
            if p is None or not p.onboard:
                yield addr

    def heard(self, addr, now: float, mavlink1: bool | None = None) -> bool:
        """A valid frame from ``addr`` (``mavlink1``: its version; None: no frame, a TCP
        connection kept): keep it as a peer; True when it is a new one.  A MAVLink 1 peer is
        answered in MAVLink 1 only when the flavour does so, and only until it sends MAVLink 2
        (PX4's MavlinkReceiver switches a link to 2 for good on the first MAVLink 2 frame)."""
        p = self.peers.get(addr)
        if p is not None:
            p.heard_wall = now
            if mavlink1 is False:
                p.mavlink1 = False
            return False
        for old in [a for a, q in self.peers.items() if now - q.heard_wall > PEER_TIMEOUT_WALL_S]:
            del self.peers[old]
        while len(self.peers) >= MAX_PEERS:
            del self.peers[min(self.peers, key=lambda a: self.peers[a].heard_wall)]
        self.peers[addr] = Peer(heard_wall=now, mavlink1=bool(mavlink1) and self.answers_mavlink1)
        return True

    @contextmanager
    def gcs_batch(self):
        """A batch sent only to ``gcs_destinations()`` (not to an onboard peer); an enclosing
        batch is sent first and resumed after."""
        link = self.mav.file
        outer = (link.buf, link.buf1)
        if outer[0] is not None:
            link.flush()
        link.start_batch()
        try:
            yield
        finally:
            self.gcs_only = True
            try:
                link.flush()
            finally:
                self.gcs_only = False
                link.buf, link.buf1 = outer

    @property
    def connected(self) -> bool:
        return not self.failed and self.booting_until_s is None and \
            (bool(self.peers) or self.gcs_out is not None)

    def send(self, msg, *, mavlink1: bool = True) -> None:
        """``msg`` to every destination, in the version each takes (``mavlink1=False``: not to
        the MAVLink 1 peers, e.g. a STATUSTEXT chunk past the first)."""
        if not self.connected:
            return
        self.mav.send(msg)
        if mavlink1 and self._has_v1_destination():
            m1 = mavlink1_copy(msg)
            if m1 is not None:
                self.mav1.send(m1)

    def _has_v1_destination(self) -> bool:
        if self.reply_to is not None:
            return self._is_v1(self.reply_to)
        return any(p.mavlink1 for p in self.peers.values())

    def batch(self):
        """``with v.batch(): ...``: the frames sent inside go out packed in as few datagrams as
        fit (one per destination, up to ``BATCH_BYTES`` each), in order."""
        link = self.mav.file
        return batched(link, nested=link.buf is not None)

    def statustext(self, severity: int, text: str, *, key: str | None = None,
                   min_interval_s: float = 0.0) -> None:
        """STATUSTEXT; ``key`` rate-limits repeats on the wall clock.  A text over 50 characters
        goes in chunks (``statustext_chunks``); a MAVLink 1 peer, whose STATUSTEXT has no id or
        chunk_seq, gets the first 50 characters only."""
        if key is not None:
            now = time.monotonic()
            if now - self._text_last.get(key, -math.inf) < min_interval_s:
                return
            self._text_last[key] = now
        raw = text.encode("ascii", "replace")
        text_id = 0
        if len(raw) > STATUSTEXT_LEN:
            self.statustext_id = self.statustext_id % 0xFFFF + 1     # never 0 (0: one chunk)
            text_id = self.statustext_id
        for seq, chunk in enumerate(statustext_chunks(raw)):
            self.send(self.mav.statustext_encode(severity, chunk, text_id, seq), mavlink1=seq == 0)

    # -- state helpers ---------------------------------------------------------------------
    @property
    def in_air(self) -> bool:
        return self.landed_state != LANDED_ON_GROUND

    def new_breach(self, why: str | None) -> bool:
        """Whether ``why`` (the fence breached, or None) starts a breach: each is reported and
        acted on once (PX4's geofence and ArduCopter's fence alike)."""
        new = why is not None and not self.fence_breached
        self.fence_breached = why is not None
        return new
