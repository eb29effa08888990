"""The planner's Commands to the vehicles: SET_POSITION_TARGET_LOCAL_NED (scenario east/north
-> NED), DO_SET_ACTUATOR on a sprayer change (re-sent until ACKed), the setpoint stream re-sent
between planner ticks in real time, OFFBOARD re-requested for a PX4 vehicle found in Hold, the
swarm phases announced to the ground station; and lockstep: LOCKSTEP_TICK(N), with the period's
setpoints and un-ACKed sprayer commands in the same datagram, to every vehicle, LOCKSTEP_READY(N+1)
awaited from every vehicle alive, repeated to the silent ones, liveness counted in unanswered
attempts (docs/mission_layer.md, "Lockstep")."""
from __future__ import annotations

import math
import time

from mission.link.mavlink.announce import PHASE_OF_ROLE
from mission.link.mavlink.fleet import VehicleLink
from mission.link.mavlink.config import (
    MAV_CMD_DO_SET_ACTUATOR, MAV_CMD_DO_SET_MODE, MAV_FRAME_LOCAL_NED, MODE_HOLD,
    TYPE_MASK_POS_VEL, log,
)


class Commanding:
    """Part of ``MavlinkMission``: setpoints, sprayers, resumes, announcements and the lockstep
    tick with its liveness."""

    def _setpoint(self, link: VehicleLink, p_xy, v_xy) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, LOCAL_NED: x north = scenario y, y east = scenario x,
        z = -altitude; velocity feed-forward likewise."""
        link.mav.set_position_target_local_ned_send(
            link.time_ms & 0xFFFFFFFF, link.sysid, 1, MAV_FRAME_LOCAL_NED, TYPE_MASK_POS_VEL,
            float(p_xy[1]), float(p_xy[0]), -self.alt_m, float(v_xy[1]), float(v_xy[0]), 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0)

    def _stream_setpoint(self, link: VehicleLink) -> None:
        """The stream's latest setpoint to ``link`` (none before the stream starts)."""
        if self._stream is not None:
            p_ref, v_ff = self._stream
            self._setpoint(link, p_ref[link.instance], v_ff[link.instance])

    def _spray_command(self, link: VehicleLink) -> None:
        """DO_SET_ACTUATOR, actuator 1 of set 0: on (1) or off (0), as the planner last said."""
        nan = math.nan
        self.fleet.command(link, MAV_CMD_DO_SET_ACTUATOR, 1.0 if self.spray[link.instance] else 0.0,
                           nan, nan, nan, nan, nan, 0.0)
        self._spray_pending[link.instance] = time.monotonic()

    def _settle_spray(self) -> None:
        """A sprayer command whose COMMAND_ACK has come since it was last sent is done (the ACK
        is cleared on every send); the others are sent again (idempotent)."""
        for k in list(self._spray_pending):
            if MAV_CMD_DO_SET_ACTUATOR in self.fleet.links[k].acks or self.fleet.links[k].lost:
                del self._spray_pending[k]

    def _resend(self, force: bool = False) -> None:
        """Real time: re-send the latest setpoints every ``setpoint_interval_s`` (sim or wall
        seconds, whichever comes first), so PX4's offboard loss timeout never runs; and a
        sprayer command not ACKed within ``spray_resend_s``."""
        if self._stream is None:
            return
        if self._spray_pending:
            self._settle_spray()
            now = time.monotonic()
            for k, sent in list(self._spray_pending.items()):
                if now - sent >= self.cfg.spray_resend_s:
                    self.spray_resends += 1
                    self._spray_command(self.fleet.links[k])
        t_sim, now = self._sim_time(), time.monotonic()
        iv = self.cfg.setpoint_interval_s
        if not force and t_sim - self._last_sp[0] < iv and now - self._last_sp[1] < iv:
            return
        for link in self._alive():
            self._stream_setpoint(link)
        self._last_sp = (t_sim, now)

    def _send_commands(self, cmd) -> None:
        """The planner's commands: in real time sent now (setpoint, and DO_SET_ACTUATOR when the
        sprayer changes, re-sent until ACKed); in lockstep they go with the next tick."""
        self._stream = (cmd.p_ref, cmd.v_ff)
        for link in self._alive():
            k = link.instance
            on = bool(cmd.spray[k])
            changed = on != self.spray[k]
            self.spray[k] = on
            if self.cfg.lockstep:
                if changed:                     # goes with the next tick, until ACKed
                    link.acks.pop(MAV_CMD_DO_SET_ACTUATOR, None)
                    self._spray_pending[k] = -math.inf
                continue
            with self.fleet.batch(link):
                self._stream_setpoint(link)
                if changed:
                    self._spray_command(link)
        self._last_sp = (self._sim_time(), time.monotonic())

    def _bring_back(self, now: float) -> None:
        """A living vehicle that left OFFBOARD in flight (PX4's setpoint-loss failsafe puts it in
        Hold: a lossy link, a mission layer restarted) gets its setpoints re-sent and DO_SET_MODE
        OFFBOARD again, at most once per ``resume_every_s`` wall seconds.  Its ACK is not waited
        for: the next HEARTBEAT shows whether it worked."""
        for link in self._alive():
            if not link.conv.resume_mission_mode:   # ArduCopter: left GUIDED by someone's decision
                continue
            if link.custom_mode in (None, link.conv.mission_mode) or not link.armed or \
                    link.altitude_m < 1.0:
                continue
            if link.custom_mode in link.conv.battery_failsafe_modes:
                continue                 # the battery failsafe's RTL / LAND: docked = 3, left alone
            if now - self._resume_sent.get(link.instance, -math.inf) < self.cfg.resume_every_s:
                continue
            self._resume_sent[link.instance] = now
            self.resumed[link.instance] = self.resumed.get(link.instance, 0) + 1
            self._stream_setpoint(link)
            self.fleet.command(link, MAV_CMD_DO_SET_MODE, *link.conv.mission_mode_set)
            log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) in "
                           f"{'Hold' if link.custom_mode == MODE_HOLD else link.custom_mode}: "
                           "re-entering OFFBOARD")

    def _announce(self) -> None:
        if self.announcer is None:
            return
        role = getattr(self.planner, "role", None)
        swarm_of = getattr(self.planner, "swarm_of", None)
        for link in self._alive():
            k = link.instance
            phase = PHASE_OF_ROLE.get(int(role[k]), 0) if role is not None else 1
            swarm = int(swarm_of[k]) if swarm_of is not None else k
            self.announcer.announce(k, phase, swarm, link.time_ms,
                                    int(round(self.t_start * 1000)))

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
