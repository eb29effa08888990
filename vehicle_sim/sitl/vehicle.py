"""One simulated vehicle's endpoint state: its socket, its MAVLink encoder/parser and its
autopilot state (arming, mode, vertical state, setpoint, streams, parameters).

The horizontal state (position, velocity) lives in the shared ``World`` row ``instance``; this
object holds only what the flight-stack layer adds on top of it.
"""
from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from vehicle_sim.protocol import Px4Mode, add_to_batch, px4_custom_mode

__all__ = ["Vehicle", "Setpoint", "Peer", "MAX_PEERS", "PEER_TIMEOUT_WALL_S", "MODE_HOLD", "MODE_OFFBOARD", "MODE_TAKEOFF", "MODE_LAND",
           "MODE_RTL", "MODE_MISSION", "LANDED_ON_GROUND", "LANDED_IN_AIR", "LANDED_TAKEOFF", "LANDED_LANDING"]

MODE_HOLD = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER)        # 50593792
MODE_OFFBOARD = px4_custom_mode(Px4Mode.MAIN_OFFBOARD)                   # 393216
MODE_TAKEOFF = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_TAKEOFF)
MODE_LAND = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LAND)
MODE_RTL = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_RTL)
MODE_MISSION = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_MISSION)   # ArduCopter's AUTO too

# MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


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


class _Link:
    """File-like sink for the pymavlink encoder: one frame per datagram to every destination, or,
    inside ``Vehicle.batch()``, whole frames packed into datagrams of up to ``BATCH_BYTES`` (the
    simulator batches each physics step's streams and each answer; a lone frame goes alone)."""

    def __init__(self, vehicle: "Vehicle"):
        self.v = vehicle
        self.buf: bytearray | None = None       # a batch being filled (None: no batch)
        self.held: list | None = None           # ``protocol.sent_together``: sent later

    def write(self, buf: bytes) -> None:
        if self.buf is None:
            self._sendto(buf)
        else:
            add_to_batch(self.buf, buf, self._sendto)

    def flush(self) -> None:
        b = self.buf
        if b:
            self._sendto(bytes(b))
            b.clear()

    def _sendto(self, buf: bytes) -> None:
        v = self.v
        dests = v.destinations() if not v.gcs_only else v.gcs_destinations()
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
            except (BlockingIOError, InterruptedError):
                v.tx_dropped += 1
            except OSError:
                v.tx_dropped += 1


class _Batch:
    def __init__(self, link: _Link):
        self.link = link

    def __enter__(self):
        if self.link.buf is None:
            self.link.buf = bytearray()
            self.outer = True
        else:                                   # nested: the outer batch sends
            self.outer = False
        return self

    def __exit__(self, *exc) -> None:
        if self.outer:
            try:
                self.link.flush()
            finally:
                self.link.buf = None


class _GcsBatch:
    """A batch sent only to ``Vehicle.gcs_destinations()`` (not to an onboard peer)."""

    def __init__(self, v: "Vehicle"):
        self.v = v
        self.link = v.mav.file

    def __enter__(self):
        self.outer = self.link.buf               # an enclosing batch: sent first, resumed after
        if self.outer:
            self.link.flush()
        self.link.buf = bytearray()
        return self

    def __exit__(self, *exc) -> None:
        self.v.gcs_only = True
        try:
            self.link.flush()
        finally:
            self.v.gcs_only = False
            self.link.buf = self.outer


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
    parser: object = field(default=None, repr=False)    # parser for incoming datagrams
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
    arm_time_s: float = 0.0
    flight_time_s: float = 0.0
    landed_since_s: float | None = None
    rtl_phase: int = 0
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

    def __post_init__(self):
        self.mav = self.dialect.MAVLink(_Link(self), srcSystem=self.sysid, srcComponent=1)
        from vehicle_sim.protocol.intake import Intake
        self.intake = Intake(self.dialect, signing=self.signing, src_system=self.sysid,
                             src_component=1)
        self.parser = self.intake.parser
        if self.signing is not None:
            self.signing.sign_outgoing(self.mav)

    # -- link ------------------------------------------------------------------------------
    def destinations(self):
        """Every peer (or, while answering a datagram, its sender) and ``--gcs-out``."""
        peers = (self.reply_to,) if self.reply_to is not None else self.peers
        yield from peers
        if self.gcs_out is not None and self.gcs_out not in peers:
            yield self.gcs_out

    def gcs_destinations(self):
        """Where a stream the onboard peers do not take goes: the GCS link, and every peer but
        the companion computers (PX4 runs its onboard link with a smaller stream set)."""
        peers = (self.reply_to,) if self.reply_to is not None else tuple(self.peers)
        for addr in peers:
            p = self.peers.get(addr)
            if p is None or not p.onboard:
                yield addr
        if self.gcs_out is not None and self.gcs_out not in peers:
            yield self.gcs_out

    def heard(self, addr, now: float) -> bool:
        """A valid frame from ``addr``: keep it as a peer; True when it is a new one."""
        p = self.peers.get(addr)
        if p is not None:
            p.heard_wall = now
            return False
        for old in [a for a, q in self.peers.items() if now - q.heard_wall > PEER_TIMEOUT_WALL_S]:
            del self.peers[old]
        while len(self.peers) >= MAX_PEERS:
            del self.peers[min(self.peers, key=lambda a: self.peers[a].heard_wall)]
        self.peers[addr] = Peer(heard_wall=now)
        return True

    @property
    def peer(self):
        """The peer heard from last (None before any)."""
        if not self.peers:
            return None
        return max(self.peers, key=lambda a: self.peers[a].heard_wall)

    def gcs_batch(self) -> "_GcsBatch":
        return _GcsBatch(self)

    @property
    def connected(self) -> bool:
        return not self.failed and (bool(self.peers) or self.gcs_out is not None)

    def send(self, msg) -> None:
        if self.connected:
            self.mav.send(msg)

    def batch(self) -> _Batch:
        """``with v.batch(): ...``: the frames sent inside go out packed in as few datagrams as
        fit (one per destination, up to ``BATCH_BYTES`` each), in order."""
        return _Batch(self.mav.file)

    def statustext(self, severity: int, text: str, *, key: str | None = None,
                   min_interval_s: float = 0.0) -> None:
        """STATUSTEXT (at most 50 characters); ``key`` rate-limits repeats on the wall clock."""
        if key is not None:
            now = time.monotonic()
            if now - self._text_last.get(key, -math.inf) < min_interval_s:
                return
            self._text_last[key] = now
        self.send(self.mav.statustext_encode(severity, text.encode("ascii", "replace")[:50]))

    # -- state helpers ---------------------------------------------------------------------
    @property
    def in_air(self) -> bool:
        return self.landed_state != LANDED_ON_GROUND
