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

import time

from vehicle_sim.protocol import sysid_of
from vehicle_sim.protocol.loop import udp_socket

__all__ = ["PhaseAnnouncer", "PHASE_OF_ROLE", "REFRESH_S"]

PHASE_IDLE, PHASE_SEARCHING, PHASE_APPROACHING, PHASE_QUENCHING = 0, 1, 2, 3
# planner roles SEARCH, APPROACH, QUENCH -> phases
PHASE_OF_ROLE = {0: PHASE_SEARCHING, 1: PHASE_APPROACHING, 2: PHASE_QUENCHING}
REFRESH_S = 1.0
MAV_COMP_ID_ONBOARD_COMPUTER = 191


class PhaseAnnouncer:
    def __init__(self, dialect, n: int, gcs: tuple[str, int], signing=None):
        self.sock = udp_socket(("127.0.0.1", 0))
        self.gcs = gcs
        self.mav = [dialect.MAVLink(self, srcSystem=sysid_of(k),
                                    srcComponent=MAV_COMP_ID_ONBOARD_COMPUTER) for k in range(n)]
        if signing is not None:               # protocol.intake.Signing (link id: mission)
            for mav in self.mav:
                signing.sign_outgoing(mav)
        self._last: dict[tuple[int, str], tuple[int, float]] = {}
        self.sent = 0

    def write(self, buf: bytes) -> None:      # file-like sink for the encoders
        try:
            self.sock.sendto(buf, self.gcs)
        except OSError:
            pass

    def _send(self, k: int, name: str, value: int, time_ms: int, now: float) -> None:
        last = self._last.get((k, name))
        if last is not None and last[0] == value and now - last[1] < REFRESH_S:
            return
        self._last[(k, name)] = (value, now)
        self.mav[k].named_value_int_send(int(time_ms) & 0xFFFFFFFF, name.encode("ascii"), int(value))
        self.sent += 1

    def announce(self, k: int, phase: int, swarm: int, time_ms: int, start_ms: int) -> None:
        now = time.monotonic()
        for name, value in (("SF_PHASE", phase), ("SF_SWARM", swarm), ("SF_START", start_ms)):
            self._send(k, name, value, time_ms, now)

    def close(self) -> None:
        self.sock.close()
