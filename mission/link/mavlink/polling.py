"""The link's loop primitives: one poll (telemetry in; heartbeats, re-sends and OFFBOARD
resumes out; liveness in real time), waiting for a condition with a bounded wall time, commands
retried until their COMMAND_ACK (MAVSDK's 3 x 0.5 s), parameters read the same way."""
from __future__ import annotations

import time

from mission.link.mavlink.config import LinkError
from mission.link.mavlink.fleet import VehicleLink
from mission.link.mavlink.ids import MAV_RESULT_ACCEPTED
from mission.link.mavlink.progress import log


class LinkLoop:
    """Part of ``MavlinkMission``: polling, waiting and commanding with retries."""

    def _alive(self) -> list[VehicleLink]:
        return [l for l in self.fleet if not l.lost]

    def _of(self, name: str, links=None) -> list[VehicleLink]:
        """The links flown with ``name``'s conventions ("px4" | "ardupilot")."""
        return [l for l in (self.fleet if links is None else links) if l.conv.name == name]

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
        for link in self.fleet if not self.cfg.lockstep else ():   # lockstep: in ticks (below)
            if not link.lost and link.last_heartbeat_wall is not None and \
                    now - link.last_heartbeat_wall > self.cfg.heartbeat_timeout_s:
                link.lost = True
                self.lost_at[link.instance] = self._sim_time()
                log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) lost: no HEARTBEAT "
                               f"for {self.cfg.heartbeat_timeout_s:g} s; flying on with "
                               f"{len(self._alive())}")
        if not self.cfg.lockstep:
            self._resend()
        if self.cfg.wall_timeout_s is not None and now - self._wall0 > self.cfg.wall_timeout_s:
            raise LinkError(f"wall-time limit of {self.cfg.wall_timeout_s:g} s reached")

    def _wait(self, cond, wall_s: float, what: str, every=None, every_s: float = 0.5,
              pending=None) -> None:
        """Poll until ``cond()``; ``every()`` is called each ``every_s`` wall seconds (a request
        repeated on a lossy link: an ACK does not mean the requested message arrived).  On
        timeout the error names the vehicles ``pending()`` still lists (evaluated then: only
        those that did not answer)."""
        deadline = time.monotonic() + wall_s
        next_every = time.monotonic() + every_s
        while not cond():
            now = time.monotonic()
            if now > deadline:
                left = "" if pending is None else f": missing vehicle(s) {pending()}"
                raise LinkError(f"timed out after {wall_s:g} s waiting for {what}{left}")
            if every is not None and now >= next_every:
                every()
                next_every = now + every_s
            self._poll(0.02)

    def _commands(self, links, command: int, *params: float, what: str, ok=(MAV_RESULT_ACCEPTED,)):
        """COMMAND_LONG to every link, each retried until its COMMAND_ACK (MAVSDK's 3 x 0.5 s)."""
        links = list(links)
        for link in links:
            self.fleet.command(link, command, *params)
        for attempt in range(self.cfg.command_retries):
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and any(command not in l.acks for l in links):
                self._poll(0.01)
            missing = [l for l in links if command not in l.acks]
            if not missing:
                break
            for link in missing:
                self.fleet.command(link, command, *params)
        bad = {l.instance: l.acks.get(command) for l in links if l.acks.get(command) not in ok}
        if bad:
            raise LinkError(f"{what} failed (vehicle: MAV_RESULT, None = no ACK): {bad}")

    def _read_params(self, links, names) -> None:
        """PARAM_REQUEST_READ each name from each link until its PARAM_VALUE comes (the command
        retry rule: ``command_retries`` tries of ``command_timeout_s``); unanswered names stay
        missing from ``link.params``."""
        for attempt in range(self.cfg.command_retries):
            todo = [(l, nm) for l in links for nm in names if nm not in l.params]
            if not todo:
                return
            for l, nm in todo:
                l.mav.param_request_read_send(l.sysid, 1, nm.encode("ascii"), -1)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and any(nm not in l.params for l, nm in todo):
                self._poll(0.01)
