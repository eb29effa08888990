"""Swarm phases to the ground station, in the standard NAMED_VALUE_INT the GCS reads.

``gcs/fleet.py`` reads, per vehicle, NAMED_VALUE_INT ``SF_PHASE`` (0 idle, 1 searching,
2 approaching, 3 quenching, 4 returning) and ``SF_SWARM`` (swarm index, -1 none), from any
component of that vehicle's system, and ``SF_START``, the mission's start on the vehicles' clock
(ms of ``time_boot_ms``): a fire seen before it (during the set-up, the world running in real
time) is detected at the start, as the mission layer counts it, so both report one detection time.  The mission layer plays each vehicle's companion computer
here: it sends them with ``srcSystem`` = the vehicle's sysid and ``srcComponent`` = 191
(MAV_COMP_ID_ONBOARD_COMPUTER), one encoder (own sequence numbers) per vehicle, from one socket,
to the GCS's listen address.  (Commands to the vehicles go out from sysid 251, because a vehicle
ignores frames from its own sysid.)  A value is sent when it changes and repeated every
``REFRESH_S`` wall seconds (the GCS trusts an announcement for 5 wall seconds).
"""
from __future__ import annotations

import socket
import time

from vehicle_sim.protocol import sysid_of

__all__ = ["PhaseAnnouncer", "PHASE_OF_ROLE", "REFRESH_S"]

PHASE_IDLE, PHASE_SEARCHING, PHASE_APPROACHING, PHASE_QUENCHING = 0, 1, 2, 3
PHASE_OF_ROLE = {0: PHASE_SEARCHING, 1: PHASE_APPROACHING, 2: PHASE_QUENCHING}  # planner SEARCH/APPROACH/QUENCH
REFRESH_S = 1.0
MAV_COMP_ID_ONBOARD_COMPUTER = 191


class _Sink:
    def __init__(self, sock, dest):
        self.sock, self.dest = sock, dest

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.dest)
        except OSError:
            pass


class PhaseAnnouncer:
    def __init__(self, dialect, n: int, gcs: tuple[str, int], signing=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind(("127.0.0.1", 0))
        sink = _Sink(self.sock, gcs)
        self.mav = [dialect.MAVLink(sink, srcSystem=sysid_of(k), srcComponent=MAV_COMP_ID_ONBOARD_COMPUTER)
                    for k in range(n)]
        if signing is not None:               # protocol.intake.Signing (link id: mission)
            for mav in self.mav:
                signing.sign_outgoing(mav)
        self._last: dict[tuple[int, str], tuple[int, float]] = {}
        self.sent = 0

    def _send(self, k: int, name: str, value: int, time_ms: int, now: float) -> None:
        last = self._last.get((k, name))
        if last is not None and last[0] == value and now - last[1] < REFRESH_S:
            return
        self._last[(k, name)] = (value, now)
        self.mav[k].named_value_int_send(int(time_ms) & 0xFFFFFFFF, name.encode("ascii"), int(value))
        self.sent += 1

    def announce(self, k: int, phase: int, swarm: int, time_ms: int,
                 start_ms: int | None = None) -> None:
        now = time.monotonic()
        self._send(k, "SF_PHASE", phase, time_ms, now)
        self._send(k, "SF_SWARM", swarm, time_ms, now)
        if start_ms is not None:
            self._send(k, "SF_START", start_ms, time_ms, now)

    def close(self) -> None:
        self.sock.close()
