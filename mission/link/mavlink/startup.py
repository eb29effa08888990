"""The set-up of a MAVLink mission, steps 1-6 of ``mission.link.mavlink.mission``'s
docstring: heartbeats, health, arm and takeoff, the mission mode (PX4 OFFBOARD, ArduCopter
GUIDED), MISSION_START in lockstep, the t = 0 snapshot."""
from __future__ import annotations

import math
import time

import numpy as np

from mission.link.mavlink.autopilot import ARDUPILOT, PX4
from mission.link.mavlink.config import LinkError
from mission.link.mavlink.fleet import MISSION_COMPID
from mission.link.mavlink.ids import (
    HEALTH_BITS, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_CMD_MISSION_START,
    MAV_CMD_NAV_TAKEOFF, MAV_CMD_REQUEST_MESSAGE, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED,
    MSG_EXTENDED_SYS_STATE, MSG_LOCAL_POSITION_NED, MSG_SYS_STATUS, PREARM_BIT,
)
from mission.link.mavlink.progress import log
from vehicle_sim.protocol import MISSION_SYSID, MSG_FIRE_REPORT, MSG_THERMAL_READING


class StartUp:
    """Part of ``MavlinkMission``: every set-up step, in order (``set_up``)."""

    def set_up(self) -> float:
        """Every set-up step of the module's docstring; returns the mission's start (sim s)."""
        self.worker.warm_up(self.observe())   # real time: the planner's load paid during set-up
        self.connect()
        self.streams()
        self.health()
        self.gcs_failsafe()
        self.sensor_rates()
        self.takeoff()
        self.offboard()
        self.start_mission()
        self.snapshot()
        t_start = self._sim_time()
        if self.cfg.lockstep and t_start > 0:
            log(self.cfg, f"warning: the world clock already ran {t_start:g} s before the mission "
                           "(start the simulator with --wait-mission-start or --airborne for parity)")
        return t_start

    def connect(self) -> None:
        cfg = self.cfg
        log(cfg, f"connecting to {self.n} vehicle(s) on {cfg.host}:{cfg.base_port}+i "
                  f"(sysid {MISSION_SYSID}, component {MISSION_COMPID})")
        self._last_beat = -math.inf

        def silent():
            return [l.instance for l in self.fleet if l.last_heartbeat_wall is None]
        self._wait(lambda: not silent(), cfg.connect_timeout_s, "every vehicle's HEARTBEAT",
                   pending=lambda: self._named_ports(silent()))
        if cfg.lockstep:   # the simulator repeats LOCKSTEP_READY(current tick) once a wall second
            self._wait(lambda: all(l.ready_tick >= 0 for l in self.fleet), 5.0, "LOCKSTEP_READY",
                       pending=lambda: [l.instance for l in self.fleet if l.ready_tick < 0])
            self.tick = max(l.ready_tick for l in self.fleet)
        if cfg.autopilots is not None:
            wrong = {l.instance: (cfg.autopilots[l.instance], l.conv.name) for l in self.fleet
                     if l.conv.name != cfg.autopilots[l.instance]}
            if wrong:
                raise LinkError("--autopilot does not match the vehicles' HEARTBEAT "
                                f"(vehicle: (expected, found)): {wrong}")
        flavours = {c: sum(1 for l in self.fleet if l.conv.name == c) for c in ("px4", "ardupilot")}
        log(cfg, "all vehicles answer: " + ", ".join(
            f"{k} {'PX4 (OFFBOARD)' if c == 'px4' else 'ArduPilot (GUIDED)'}"
            for c, k in flavours.items() if k))

    def _named_ports(self, instances) -> str:
        """``[1 (sysid 2, udp 127.0.0.1:14581), ...]``: where each silent vehicle was asked."""
        links = self.fleet.links
        return "[" + ", ".join(f"{k} (sysid {links[k].sysid}, udp {links[k].host}:{links[k].port})"
                               for k in instances) + "]"

    def health(self) -> None:
        def ok(l):
            s = l.sys_status
            return s is not None and all(
                (x & HEALTH_BITS) == HEALTH_BITS for x in
                (s.onboard_control_sensors_present, s.onboard_control_sensors_enabled,
                 s.onboard_control_sensors_health)) and bool(s.onboard_control_sensors_health & PREARM_BIT)
        msgs = (MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE)
        for msg in msgs:
            self._commands(self.fleet, MAV_CMD_REQUEST_MESSAGE, msg, what=f"REQUEST_MESSAGE {msg}")

        def ask_again():                 # the message may be lost after its ACK arrived
            for l in self.fleet:
                if not (ok(l) and l.ned is not None):
                    for msg in msgs:
                        self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)
        self._wait(lambda: all(ok(l) and l.ned is not None for l in self.fleet), 5.0,
                   "healthy SYS_STATUS (gyro, accel, mag, GPS, pre-arm)", every=ask_again,
                   pending=lambda: [l.instance for l in self.fleet if not (ok(l) and l.ned is not None)])

    def takeoff(self) -> None:
        """Arm and climb every vehicle not already flying at the search altitude, each by its
        autopilot's rule: PX4 arms in Hold and takes off to an AMSL altitude, landing back in Hold;
        ArduCopter is put in GUIDED first (it takes off only there), and its NAV_TAKEOFF altitude
        is above home."""
        cfg = self.cfg
        need = [l for l in self.fleet if not (l.armed and l.altitude_m >= self.alt_m - 1.0)]
        if not need:
            log(cfg, "vehicles already flying at the search altitude")
            return
        log(cfg, f"arming and taking off {len(need)} vehicle(s) to {self.alt_m:g} m")
        ap = self._of("ardupilot", need)
        if ap:
            self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_before_arm,
                           what="DO_SET_MODE GUIDED")
            self._wait(lambda: all(l.custom_mode == ARDUPILOT.mission_mode for l in ap), 5.0,
                       "every ArduPilot HEARTBEAT in GUIDED",
                       pending=lambda: [l.instance for l in ap if l.custom_mode != ARDUPILOT.mission_mode])
        self._commands(need, MAV_CMD_COMPONENT_ARM_DISARM, 1.0, what="arm")
        nan = math.nan
        for conv in (PX4, ARDUPILOT):
            group = self._of(conv.name, need)
            if group:
                self._commands(group, MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, nan, nan, nan,
                               conv.takeoff_p7(self.home_alt_m, self.alt_m), what="takeoff")
        t0, wall0, steps = self._sim_time(), time.monotonic(), 0
        max_ticks = int(cfg.takeoff_timeout_sim_s / self.physics.planner_dt_s)
        while not all(l.custom_mode == l.conv.takeoff_done_mode and
                      l.altitude_m >= self.alt_m - 1.0 for l in need):
            self._advance()
            steps += 1
            late = steps > max_ticks if cfg.lockstep else self._sim_time() - t0 > cfg.takeoff_timeout_sim_s
            if late or time.monotonic() - wall0 > cfg.setup_timeout_s:
                raise LinkError("takeoff did not complete: " + str(
                    {l.instance: round(l.altitude_m, 1) for l in need}))

    def offboard(self) -> None:
        """Into the mission mode: setpoints (hold where it is) streaming first, as PX4 requires,
        then DO_SET_MODE OFFBOARD; an ArduCopter vehicle not yet in GUIDED (airborne start) is put
        there by DO_SET_MODE GUIDED.  Wait for every HEARTBEAT to show the mission mode."""
        cfg = self.cfg
        self.worker.wait_warm(lambda: self._poll(0.0))   # never loading the planner past the switch
        hold = np.array([[l.ned[1], l.ned[0]] for l in self.fleet])   # scenario x = east, y = north
        self._stream = (hold, np.zeros_like(hold))          # stream first (PX4), then switch
        self._resend(force=True)
        if not cfg.lockstep:
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                self._poll(0.02)
        ap = [l for l in self._of("ardupilot") if l.custom_mode != ARDUPILOT.mission_mode]
        if ap:
            self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mission_mode_set,
                           what="DO_SET_MODE GUIDED")
        # PX4 refuses OFFBOARD (DENIED) unless setpoints arrived recently: on a lossy link they
        # may not have, so stream again (and let a tick pass in lockstep) and ask the refusers again
        todo = self._of("px4")
        for attempt in range(max(1, cfg.command_retries)):
            if not todo:
                break
            try:
                self._commands(todo, MAV_CMD_DO_SET_MODE, *PX4.mission_mode_set,
                               what="DO_SET_MODE OFFBOARD")
                break
            except LinkError:
                denied = [l for l in todo if l.acks.get(MAV_CMD_DO_SET_MODE) == MAV_RESULT_DENIED]
                if not denied or attempt == max(1, cfg.command_retries) - 1:
                    raise
                todo = denied
                for l in todo:
                    l.acks.pop(MAV_CMD_DO_SET_MODE, None)
                self._resend(force=True)
                self._advance()
        # each vehicle seen in its mission mode once; a PX4 one that falls back to Hold
        # (setpoints lost on a lossy link) is asked again, now and during the mission (_bring_back)
        seen = set()

        def offboard_once():
            seen.update(l.instance for l in self.fleet if l.custom_mode == l.conv.mission_mode)
            return len(seen) == self.n
        self._resume = True
        try:
            self._wait(offboard_once, 5.0 if cfg.command_retries <= 3 else 15.0,
                       "every vehicle's HEARTBEAT in OFFBOARD (PX4) or GUIDED (ArduPilot)",
                       pending=lambda: sorted(set(range(self.n)) - seen))
        finally:
            self._resume = False
        log(cfg, "every vehicle in its mission mode (PX4 OFFBOARD, ArduPilot GUIDED)")

    def start_mission(self) -> None:
        if self.cfg.lockstep:
            self._commands(self.fleet, MAV_CMD_MISSION_START, 0, 0, what="MISSION_START")

    def snapshot(self) -> None:
        """REQUEST_MESSAGE FIRE_REPORT, LOCAL_POSITION_NED, then THERMAL_READING: once the
        THERMAL_READING is in, so is everything asked before it (one socket keeps order).  A
        vehicle flown on standard messages only is asked for LOCAL_POSITION_NED alone."""
        for link in self.fleet:
            link.thermal = None
            link.fires = {}
            if link.instance not in self.dialect_sensors or link.companion is not None:
                link.ned = None
        full = (MSG_FIRE_REPORT, MSG_LOCAL_POSITION_NED, MSG_THERMAL_READING)

        def asks_dialect(l):     # the autopilot itself is asked for our dialect's messages
            return l.instance in self.dialect_sensors and l.companion is None

        def ask(links):
            # the three requests in one datagram; the vehicle answers one datagram with one
            # datagram (ACKs and messages, in order), so if the THERMAL_READING came, so did
            # the FIRE_REPORTs asked before it, even on a lossy link
            for l in links:
                with self.fleet.batch(l):
                    for msg in full if asks_dialect(l) else (MSG_LOCAL_POSITION_NED,):
                        self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)

        def done(l):
            if l.companion is not None:          # its position from the autopilot, the
                return l.ned is not None and (l.thermal is not None or not self._dialect(l))
            return l.thermal is not None if l.instance in self.dialect_sensors else l.ned is not None

        refused = []

        def settled():
            # an autopilot without our dialect refuses REQUEST_MESSAGE THERMAL_READING (the last
            # asked): flown on standard messages from now on, as if it had refused its rates
            for l in self.fleet:
                if asks_dialect(l) and l.acks.get(MAV_CMD_REQUEST_MESSAGE) not in (None, MAV_RESULT_ACCEPTED):
                    self.dialect_sensors.discard(l.instance)
                    refused.append(l.instance)
            return all(done(l) for l in self.fleet)
        ask(self.fleet)
        wall = self.cfg.command_timeout_s * self.cfg.command_retries + 5.0
        self._wait(settled, wall, "THERMAL_READING",
                   every=lambda: ask([l for l in self.fleet if not done(l)]),
                   every_s=self.cfg.command_timeout_s,
                   pending=lambda: [l.instance for l in self.fleet if not done(l)])
        if refused:
            log(self.cfg, f"vehicle(s) {sorted(refused)} refuse REQUEST_MESSAGE THERMAL_READING: "
                           "flown on standard messages only (no fire detection)")
        bad = {l.instance: l.acks.get(MAV_CMD_REQUEST_MESSAGE) for l in self.fleet
               if l.instance not in refused and
               l.acks.get(MAV_CMD_REQUEST_MESSAGE) not in (None, MAV_RESULT_ACCEPTED)}
        if bad:
            raise LinkError(f"REQUEST_MESSAGE refused (vehicle: MAV_RESULT): {bad}")
