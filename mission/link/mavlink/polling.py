"""The link's loop primitives: one poll (telemetry in; heartbeats, re-sends and OFFBOARD
resumes out; liveness in real time), waiting for a condition with a bounded wall time, commands
retried until their COMMAND_ACK (MAVSDK's 3 x 0.5 s), parameters read the same way."""
from __future__ import annotations

import time

from mission.link.mavlink.config import LinkError, MAV_RESULT_ACCEPTED, log
from mission.link.mavlink.fleet import VehicleLink


class LinkLoop:
    """Part of ``MavlinkMission``: polling, waiting and commanding with retries."""

    def _alive(self) -> list[VehicleLink]:
        return [l for l in self.fleet if not l.lost]

    def _of(self, name: str, links=None) -> list[VehicleLink]:
        """The links flown with ``name``'s conventions ("px4" | "ardupilot")."""
        return [l for l in (self.fleet if links is None else links) if l.conv.name == name]

    def _lose(self, link: VehicleLink, why: str) -> None:
        """``link`` is lost for the rest of the mission; the planner flies on with the others."""
        link.lost = True
        self.lost_at[link.instance] = self._sim_time()
        log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) lost: {why}; flying on with "
                       f"{len(self._alive())}")

    def _poll(self, timeout: float) -> None:
        self.fleet.poll(timeout)
        now = time.monotonic()
        if now - self._last_beat >= 1.0:
            self._last_beat = now
            self.fleet.refresh_signing()
            for link in self.fleet:
                self.fleet.heartbeat(link)
        if self._resume:
            self._bring_back(now)
        if not self.cfg.lockstep:         # lockstep: liveness in tick attempts (lockstep.py)
            for link in self.fleet:
                if not link.lost and link.last_heartbeat_wall is not None and \
                        now - link.last_heartbeat_wall > self.cfg.heartbeat_timeout_s:
                    self._lose(link, f"no HEARTBEAT for {self.cfg.heartbeat_timeout_s:g} s")
            self._resend()
        if self.cfg.wall_timeout_s is not None and now - self._wall0 > self.cfg.wall_timeout_s:
            raise LinkError(f"wall-time limit of {self.cfg.wall_timeout_s:g} s reached")

    def _wait(self, ok, wall_s: float, what: str, links=None, every=None, every_s: float = 0.5,
              named=str) -> None:
        """Poll until ``ok(link)`` for every link of ``links`` (the fleet by default);
        ``every(links not ok)`` is called each ``every_s`` wall seconds (a request repeated on a
        lossy link: an ACK does not mean the requested message arrived).  On timeout the error
        names the vehicles still not ok (their instances, as ``named`` writes them)."""
        links = list(self.fleet if links is None else links)
        deadline = time.monotonic() + wall_s
        next_every = time.monotonic() + every_s
        while todo := [l for l in links if not ok(l)]:
            now = time.monotonic()
            if now > deadline:
                raise LinkError(f"timed out after {wall_s:g} s waiting for {what}: missing "
                                f"vehicle(s) {named([l.instance for l in todo])}")
            if every is not None and now >= next_every:
                every(todo)
                next_every = now + every_s
            self._poll(0.02)

    def _commands(self, links, command: int, *params: float, what: str, ok=(MAV_RESULT_ACCEPTED,)):
        """COMMAND_LONG to every link, each retried until its COMMAND_ACK (``_retried``: MAVSDK's
        3 x 0.5 s), and sent once more, unawaited, to those still silent."""
        links = list(links)
        for link in links:
            link.acks.pop(command, None)

        def silent():
            return [l for l in links if command not in l.acks]
        self._retried(silent, lambda l: self.fleet.command(l, command, *params))
        for link in silent():
            self.fleet.command(link, command, *params)
        bad = {l.instance: l.acks.get(command) for l in links if l.acks.get(command) not in ok}
        if bad:
            raise LinkError(f"{what} failed (vehicle: MAV_RESULT, None = no ACK): {bad}")

    def _retried(self, pending, send) -> None:
        """``send(x)`` for each x ``pending()`` lists, again for those it still lists after
        ``command_timeout_s`` wall seconds: ``command_retries`` tries (the command retry rule)."""
        for _ in range(self.cfg.command_retries):
            todo = pending()
            if not todo:
                return
            for x in todo:
                send(x)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and pending():
                self._poll(0.01)
