"""The GCS's UDP link: one non-blocking socket, a ``selectors`` loop, one parser per source.

Receive design
    One socket bound to ``listen`` (default 127.0.0.1:14550, QGroundControl's port).  Two ways
    for vehicles to reach it, both ending on the same socket:

    * **listen** (preferred): the simulator streams every vehicle's telemetry to the GCS
      (``swarmfire sim --gcs-out 127.0.0.1:14550``, like PX4's GCS link to 14550).  Nothing is
      sent to the vehicles, so the GCS never disturbs the mission layer's link.
    * **connect** (``targets``): for a simulator started without ``--gcs-out``, the GCS sends a
      HEARTBEAT (sysid 255, component 190, MAV_TYPE_GCS) from the same socket to each vehicle
      port; the vehicle answers its sender.  It knocks only at vehicles silent for
      ``knock_after_s`` (1.5 s), at most once per ``knock_every_s`` (1 s).  Caveat: a swarmfire
      vehicle streams to whoever sent it the last packet, so while a mission layer flies the
      vehicles a knocking GCS takes the stream away from it until its next setpoint (<= 50 ms).
      Use ``--gcs-out`` when a mission flies.

    Every datagram is parsed by the pymavlink parser (generated swarmfire dialect,
    ``robust_parsing``) of its source address (each vehicle sends from its own port, so one
    parser per source is one parser per system).  A datagram carries whole frames: what is left
    in the parser after it (a truncated frame) is dropped.  Frames that fail (bad CRC, unknown
    id, bad prefix, truncated) are counted per source (``bad_by_source``) and dropped; a parser
    exception drops the datagram and counts it.  At most ``max_datagrams`` are read per poll so
    one flood cannot starve the rest of the loop.
"""
from __future__ import annotations

import selectors
import time
from dataclasses import dataclass

from vehicle_sim.protocol import GCS_SYSID
from vehicle_sim.protocol.intake import LINK_ID_GCS, Intake, Signing
from vehicle_sim.protocol.loop import close_registered, datagrams, udp_socket

__all__ = ["UdpLink", "Received", "parse_hostport"]

MAV_COMP_ID_MISSIONPLANNER = 190
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4


def parse_hostport(text: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = default_host, text
    p = int(port)
    if not 0 <= p < 65536:
        raise ValueError(f"port out of range in {text!r}")
    return host or default_host, p


@dataclass
class Received:
    msg: object
    src: tuple[str, int]
    frame: bytes
    t_unix_s: float


@dataclass
class _Source:
    parser: object
    intake: object = None            # vehicle_sim.protocol.intake.Intake (drop counts by kind)
    datagrams: int = 0
    frames: int = 0
    bad: int = 0


class _Out:
    """File-like sink for the GCS's own encoder; the destination is set per send."""

    def __init__(self, sock):
        self.sock, self.dest, self.sent, self.dropped = sock, None, 0, 0

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.dest)
            self.sent += 1
        except OSError:
            self.dropped += 1


class UdpLink:
    def __init__(self, dialect, listen: tuple[str, int] = ("127.0.0.1", 14550),
                 targets: list[tuple[str, int]] | None = None, *, sysid: int = GCS_SYSID,
                 knock_after_s: float = 1.5, knock_every_s: float = 1.0,
                 max_datagrams: int = 4096, rcvbuf: int = 8 << 20):
        self.dialect = dialect
        self.sock = udp_socket(listen, rcvbuf)
        self.address = self.sock.getsockname()
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.sock, selectors.EVENT_READ)
        self._out = _Out(self.sock)
        self.mav = dialect.MAVLink(self._out, srcSystem=sysid, srcComponent=MAV_COMP_ID_MISSIONPLANNER)
        self.targets = list(targets or [])
        self.knock_after_s = knock_after_s
        self.knock_every_s = knock_every_s
        self._heard: dict[tuple[str, int], float] = {}
        self._knocked: dict[tuple[str, int], float] = {}
        self.sources: dict[tuple[str, int], _Source] = {}
        self.max_datagrams = int(max_datagrams)
        self.datagrams = 0
        self.frames = 0
        self.bad = 0
        self.signing = None

    def enable_signing(self, key: bytes | None) -> None:
        """MAVLink 2 signing: sign what the GCS sends, accept only frames signed with ``key``
        (call before the first poll; unsigned and wrongly signed frames count as bad)."""
        if key is None:
            return
        self.signing = Signing(key, LINK_ID_GCS)
        self.signing.sign_outgoing(self.mav)
        self.sources.clear()

    def bad_kinds(self) -> dict[str, int]:
        """Dropped frames by kind (bad_crc, truncated, mavlink1, unsigned, ...), all sources."""
        out: dict[str, int] = {}
        for s in self.sources.values():
            if s.intake is not None:
                for k, n in s.intake.counts.items():
                    out[k] = out.get(k, 0) + n
        return out

    # -- sending ---------------------------------------------------------------------------
    def send_to(self, msg, dest: tuple[str, int]) -> None:
        self._out.dest = dest
        self.mav.send(msg)

    def heartbeat_msg(self):
        return self.mav.heartbeat_encode(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)

    def knock(self, now: float | None = None) -> int:
        """HEARTBEAT to every target silent for ``knock_after_s``; returns how many were sent."""
        if not self.targets:
            return 0
        now = time.monotonic() if now is None else now
        Signing.refresh(self.mav)
        n = 0
        for dest in self.targets:
            if now - self._heard.get(dest, -1e18) < self.knock_after_s:
                continue
            if now - self._knocked.get(dest, -1e18) < self.knock_every_s:
                continue
            self._knocked[dest] = now
            self.send_to(self.heartbeat_msg(), dest)
            n += 1
        return n

    # -- receiving -------------------------------------------------------------------------
    def poll(self, timeout: float) -> list[Received]:
        """Wait up to ``timeout`` s for datagrams; return every valid frame read."""
        out: list[Received] = []
        if not self._sel.select(timeout):
            return out
        now_m = time.monotonic()
        t_unix = time.time()
        for data, addr in datagrams(self.sock, self.max_datagrams, skip_errors=True):
            self.datagrams += 1
            if self.targets:
                self._heard[addr] = now_m
            self._datagram(data, addr, t_unix, out)
        return out

    def _datagram(self, data: bytes, addr, t_unix: float, out: list) -> None:
        src = self.sources.get(addr)
        if src is None:
            intake = Intake(self.dialect, signing=getattr(self, "signing", None))
            src = self.sources[addr] = _Source(intake.parser, intake)
        src.datagrams += 1
        before = src.intake.bad
        msgs = src.intake.parse(data)        # garbage, MAVLink 1, unsigned... dropped, counted
        nbad = src.intake.bad - before
        src.bad += nbad
        self.bad += nbad
        for m in msgs:
            src.frames += 1
            self.frames += 1
            out.append(Received(m, addr, bytes(m.get_msgbuf()), t_unix))

    def bad_by_source(self) -> dict[tuple[str, int], int]:
        return {a: s.bad for a, s in self.sources.items() if s.bad}

    def close(self) -> None:
        close_registered(self._sel, self.sock)
        self._sel.close()
