"""Lockstep: LOCKSTEP_TICK(N), with the period's setpoints and un-ACKed sprayer commands in
the same datagram, to every vehicle; LOCKSTEP_READY(N+1) awaited from every vehicle alive,
repeated to the silent ones, liveness counted in unanswered attempts (docs/mission_layer.md)."""
from __future__ import annotations

import math
import time

from mission.link.mavlink.fleet import VehicleLink


class Lockstep:
    """Part of ``MavlinkMission``: one lockstep tick and its liveness."""

    def _send_tick(self, link: VehicleLink, n: int) -> None:
        """One attempt at tick ``n`` for one vehicle: ``tick_copies`` datagrams, each carrying the
        un-ACKed sprayer command, the setpoint and LOCKSTEP_TICK(n), in that order (one datagram
        keeps them together: if the tick arrives, so did its commands)."""
        for _ in range(self.cfg.tick_copies):
            with self.fleet.batch(link):
                if not link.lost:
                    if link.instance in self._spray_pending:
                        self._spray_command(link)
                    self._stream_setpoint(link)
                link.mav.lockstep_tick_send(link.sysid, 1, n)

    def _lockstep_advance(self) -> None:
        """LOCKSTEP_TICK(N) (with the period's commands) to every vehicle, then wait for
        LOCKSTEP_READY(N+1) from every vehicle still alive, repeating the attempt to those that
        have not answered every ``tick_resend_s``.  Liveness is counted in attempts: a vehicle
        that answers nothing over ``lost_after_ticks`` attempts in a row is lost (unless nothing
        comes from any vehicle: then the simulator, or this host, stalls)."""
        n = self.tick
        self._settle_spray()
        with self.fleet.together():  # one burst: the simulator wakes once for all vehicles
            for link in self.fleet:  # lost ones too: harmless if dead, unblocks the sim if slow
                self._send_tick(link, n)
        iv = self.cfg.tick_resend_s
        attempt = time.monotonic()
        resend = attempt + iv
        while any(l.ready_tick < n + 1 for l in self._alive()):
            self._poll(0.005 if iv < 0.5 else 0.05)
            now = time.monotonic()
            if now > resend:                     # a lost datagram: repeat (idempotent)
                missing = [l for l in self._alive() if l.ready_tick < n + 1]
                self._count_silence(missing, attempt, now)
                attempt, resend = now, now + iv
                self._settle_spray()
                for link in missing:
                    if not link.lost:
                        self.ticks_repeated += 1
                        self._send_tick(link, n)
        self.tick = n + 1

    def _count_silence(self, missing, since: float, now: float) -> None:
        recent = max((l.last_rx_wall for l in self.fleet if l.last_rx_wall is not None),
                     default=-math.inf)
        stalled = now - recent > 1.5 + self.cfg.tick_resend_s     # the sim beats once a wall s
        if stalled and now - recent < self.cfg.stall_timeout_s:
            return
        for link in missing:
            if link.last_rx_wall is None or link.last_rx_wall < since:
                link.silent_attempts += 1
            if link.silent_attempts >= self._lost_after:
                self._lose(link, f"no answer to {link.silent_attempts} tick attempts")

    def _advance(self) -> None:
        """Let sim time pass during set-up: one lockstep tick, or a short real-time poll."""
        if self.cfg.lockstep:
            self._lockstep_advance()
        else:
            self._poll(0.05)
