"""The set-up of a MAVLink mission (docs/mission_layer.md, "Set-up"): heartbeats, health, arm
and takeoff, the mission mode (PX4 OFFBOARD, ArduCopter GUIDED), MISSION_START in lockstep, the
t = 0 snapshot; and what the vehicles are asked to send first: ArduPilot's telemetry streams (it
streams nothing until asked), our dialect's sensor messages at a rate, and ArduCopter's GCS
failsafe parameters (SYSID_MYGCS set to ours where the failsafe is on)."""
from __future__ import annotations

import math
import time

import numpy as np

from mission.link.mavlink.autopilot import ARDUPILOT, PX4
from mission.link.mavlink.config import (
    ANY_RESULT, HEALTH_BITS, LinkError, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE,
    MAV_CMD_MISSION_START, MAV_CMD_NAV_TAKEOFF, MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL, MAV_DATA_STREAM_EXTENDED_STATUS, MAV_DATA_STREAM_EXTRA3,
    MAV_DATA_STREAM_POSITION, MAV_PARAM_TYPE_INT16, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED,
    MSG_EXTENDED_SYS_STATE, MSG_LOCAL_POSITION_NED, MSG_SYS_STATUS, PREARM_BIT, log,
)
from mission.link.mavlink.fleet import MISSION_COMPID
from vehicle_sim.protocol import MISSION_SYSID, MSG_FIRE_REPORT, MSG_THERMAL_READING


class StartUp:
    """Part of ``MavlinkMission``: every set-up step, in order (``set_up``), stream rates and
    parameters asked among them."""

    def set_up(self) -> float:
        """Every set-up step; returns the mission's start (sim s)."""
        self.worker.warm_up(self.observe())   # real time: the planner's load paid during set-up
        self.connect()
        self.streams()
        self.health()
        self.gcs_failsafe()
        self.sensor_rates()
        self.takeoff()
        self.offboard()
        if self.cfg.lockstep:
            self._commands(self.fleet, MAV_CMD_MISSION_START, 0, 0, what="MISSION_START")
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
        self._wait(lambda l: l.last_heartbeat_wall is not None, cfg.connect_timeout_s,
                   "every vehicle's HEARTBEAT", named=self._named_ports)
        if cfg.lockstep:   # the simulator repeats LOCKSTEP_READY(current tick) once a wall second
            self._wait(lambda l: l.ready_tick >= 0, 5.0, "LOCKSTEP_READY")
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
            return s is not None and l.ned is not None and all(
                (x & HEALTH_BITS) == HEALTH_BITS for x in
                (s.onboard_control_sensors_present, s.onboard_control_sensors_enabled,
                 s.onboard_control_sensors_health)) and bool(s.onboard_control_sensors_health & PREARM_BIT)
        msgs = (MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE)
        for msg in msgs:
            self._commands(self.fleet, MAV_CMD_REQUEST_MESSAGE, msg, what=f"REQUEST_MESSAGE {msg}")

        def ask_again(links):                 # the message may be lost after its ACK arrived
            for l in links:
                for msg in msgs:
                    self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)
        self._wait(ok, 5.0, "healthy SYS_STATUS (gyro, accel, mag, GPS, pre-arm)", every=ask_again)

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
        self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_before_arm,
                       what="DO_SET_MODE GUIDED")
        self._wait(lambda l: l.custom_mode == ARDUPILOT.mission_mode, 5.0,
                   "every ArduPilot HEARTBEAT in GUIDED", links=ap)
        self._commands(need, MAV_CMD_COMPONENT_ARM_DISARM, 1.0, what="arm")
        nan = math.nan
        for conv in (PX4, ARDUPILOT):
            p7 = self.home_alt_m + self.alt_m if conv.takeoff_amsl else self.alt_m
            self._commands(self._of(conv.name, need), MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, nan,
                           nan, nan, p7, what="takeoff")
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
        self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mission_mode_set,
                       what="DO_SET_MODE GUIDED")
        # PX4 refuses OFFBOARD (DENIED) unless setpoints arrived recently: on a lossy link they
        # may not have, so stream again (and let a tick pass in lockstep) and ask the refusers again
        todo = self._of("px4")
        tries = max(1, cfg.command_retries)
        for attempt in range(tries):
            try:
                self._commands(todo, MAV_CMD_DO_SET_MODE, *PX4.mission_mode_set,
                               what="DO_SET_MODE OFFBOARD")
                break
            except LinkError:
                todo = [l for l in todo if l.acks.get(MAV_CMD_DO_SET_MODE) == MAV_RESULT_DENIED]
                if not todo or attempt == tries - 1:
                    raise
                self._resend(force=True)
                self._advance()
        # each vehicle seen in its mission mode once; a PX4 one that falls back to Hold
        # (setpoints lost on a lossy link) is asked again, now and during the mission (_bring_back)
        seen = set()

        def in_mode_once(l):
            if l.custom_mode == l.conv.mission_mode:
                seen.add(l.instance)
            return l.instance in seen
        self._resume = True
        try:
            self._wait(in_mode_once, 5.0 if cfg.command_retries <= 3 else 15.0,
                       "every vehicle's HEARTBEAT in OFFBOARD (PX4) or GUIDED (ArduPilot)")
        finally:
            self._resume = False
        log(cfg, "every vehicle in its mission mode (PX4 OFFBOARD, ArduPilot GUIDED)")

    def snapshot(self) -> None:
        """REQUEST_MESSAGE FIRE_REPORT, LOCAL_POSITION_NED, then THERMAL_READING: once the
        THERMAL_READING is in, so is everything asked before it (one socket keeps order).  A
        vehicle flown on standard messages only is asked for LOCAL_POSITION_NED alone."""
        def asks_dialect(l):     # the autopilot itself is asked for our dialect's messages
            return l.instance in self.dialect_sensors and l.companion is None
        for link in self.fleet:
            link.thermal, link.fires = None, {}
            if not asks_dialect(link):
                link.ned = None

        def ask(links):
            # the three requests in one datagram; the vehicle answers one datagram with one
            # datagram (ACKs and messages, in order), so if the THERMAL_READING came, so did
            # the FIRE_REPORTs asked before it, even on a lossy link
            for l in links:
                with self.fleet.batch(l):
                    for msg in (MSG_FIRE_REPORT, MSG_LOCAL_POSITION_NED, MSG_THERMAL_READING) \
                            if asks_dialect(l) else (MSG_LOCAL_POSITION_NED,):
                        self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)

        def refused_request(l):
            return l.acks.get(MAV_CMD_REQUEST_MESSAGE) not in (None, MAV_RESULT_ACCEPTED)
        refused = []

        def settled(l):
            # an autopilot without our dialect refuses REQUEST_MESSAGE THERMAL_READING (the last
            # asked): flown on standard messages from now on, as if it had refused its rates
            if asks_dialect(l) and refused_request(l):
                self.dialect_sensors.discard(l.instance)
                refused.append(l.instance)
            if l.companion is not None:          # its position from the autopilot, the
                return l.ned is not None and (l.thermal is not None or not self._dialect(l))
            return l.thermal is not None if l.instance in self.dialect_sensors else l.ned is not None
        ask(self.fleet)
        self._wait(settled, self.cfg.command_timeout_s * self.cfg.command_retries + 5.0,
                   "THERMAL_READING", every=ask, every_s=self.cfg.command_timeout_s)
        if refused:
            log(self.cfg, f"vehicle(s) {sorted(refused)} refuse REQUEST_MESSAGE THERMAL_READING: "
                           "flown on standard messages only (no fire detection)")
        bad = {l.instance: l.acks.get(MAV_CMD_REQUEST_MESSAGE) for l in self.fleet
               if l.instance not in refused and refused_request(l)}
        if bad:
            raise LinkError(f"REQUEST_MESSAGE refused (vehicle: MAV_RESULT): {bad}")

    def streams(self) -> None:
        """ArduPilot streams nothing until asked (GCS_Common.cpp: SRx_* rates default 0 on a new
        link): in real time ask for SYS_STATUS (EXTENDED_STATUS group) and LOCAL_POSITION_NED
        (POSITION group) with REQUEST_DATA_STREAM, and LOCAL_POSITION_NED again by
        SET_MESSAGE_INTERVAL (the newer interface; an older firmware that refuses it still has
        the stream).  In lockstep the tick observation carries the telemetry."""
        ap = self._of("ardupilot")
        if self.cfg.lockstep or not ap:
            return
        hz = self.cfg.stream_rate_hz
        for l in ap:
            with self.fleet.batch(l):
                l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_EXTENDED_STATUS, 2, 1)
                l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_POSITION, int(hz), 1)
                if self.resources_on:    # BATTERY_STATUS (pack and tank) is in ArduPilot's EXTRA3
                    l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_EXTRA3, 2, 1)
        self._commands(ap, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_LOCAL_POSITION_NED, 1e6 / hz,
                       what="SET_MESSAGE_INTERVAL LOCAL_POSITION_NED", ok=ANY_RESULT)
        log(self.cfg, f"ArduPilot streams asked: LOCAL_POSITION_NED at {hz:g} Hz, SYS_STATUS at 2 Hz")

    def gcs_failsafe(self) -> None:
        """ArduCopter's GCS failsafe (FS_GCS_ENABLE != 0) counts HEARTBEATs from SYSID_MYGCS only
        (GCS_Common.cpp, handle_heartbeat: ``msg.sysid == sysid_my_gcs()``); the mission layer
        sends its own at 1 Hz from sysid 251, so where the failsafe is on and SYSID_MYGCS is not
        ours it is set to ours (PARAM_SET), the mission layer then being the station the vehicle
        follows.  With the failsafe off (ArduCopter's default, 0) nothing is changed."""
        ap = self._of("ardupilot")

        def read(ask):                                  # PARAM_REQUEST_READ until PARAM_VALUE
            l, name = ask
            l.mav.param_request_read_send(l.sysid, 1, name.encode("ascii"), -1)
        names = ("FS_GCS_ENABLE", "SYSID_MYGCS")
        self._retried(lambda: [(l, nm) for l in ap for nm in names if nm not in l.params], read)
        silent = [l.instance for l in ap if "FS_GCS_ENABLE" not in l.params]
        if silent:
            log(self.cfg, f"warning: no FS_GCS_ENABLE from vehicle(s) {silent}: GCS failsafe unknown")
        ours = float(MISSION_SYSID)
        take = [l for l in ap if l.params.get("FS_GCS_ENABLE", 0.0) != 0.0 and
                l.params.get("SYSID_MYGCS") != ours]
        if not take:
            return
        self._retried(lambda: [l for l in take if l.params.get("SYSID_MYGCS") != ours],
                      lambda l: l.mav.param_set_send(l.sysid, 1, b"SYSID_MYGCS", ours,
                                                     MAV_PARAM_TYPE_INT16))
        bad = [l.instance for l in take if l.params.get("SYSID_MYGCS") != ours]
        if bad:
            raise LinkError(f"SYSID_MYGCS could not be set to {MISSION_SYSID} on vehicle(s) {bad} "
                            "(FS_GCS_ENABLE is on: the GCS failsafe would trip)")
        log(self.cfg, f"FS_GCS_ENABLE on: SYSID_MYGCS set to {MISSION_SYSID} on vehicle(s) "
                       f"{[l.instance for l in take]}")

    def sensor_rates(self) -> None:
        """Our dialect's FIRE_REPORT and THERMAL_READING at ``sensor_rate_hz`` (SET_MESSAGE_INTERVAL,
        as MAVSDK's set_rate_*) in real time: on a lossy link so a lost report leaves a fresh one
        within ``report_fresh_s``; on ArduPilot always (1 Hz by default: it streams only what is
        asked).  A vehicle that refuses them (a real autopilot without our dialect) is flown on
        the standard fallback (docs/mission_layer.md)."""
        hz = self.cfg.sensor_rate_hz
        if self.cfg.lockstep or self.cfg.sensors == "standard":
            return
        links = list(self.fleet) if hz else self._of("ardupilot")
        if not links:
            return
        hz = hz or 1.0
        for msg in (MSG_FIRE_REPORT, MSG_THERMAL_READING):
            self._commands(links, MAV_CMD_SET_MESSAGE_INTERVAL, msg, 1e6 / hz,
                           what=f"SET_MESSAGE_INTERVAL {msg}", ok=ANY_RESULT)
            self.dialect_sensors -= {l.instance for l in links if l.acks.get(
                MAV_CMD_SET_MESSAGE_INTERVAL) != MAV_RESULT_ACCEPTED}
        without = sorted(set(l.instance for l in links) - self.dialect_sensors)
        if without:
            comp = [k for k in without if self.fleet.links[k].companion is not None]
            log(self.cfg, f"vehicle(s) {without} refuse FIRE_REPORT/THERMAL_READING"
                           + (f"; {comp} sensed by a companion computer" if comp else "")
                           + ": the others flown on standard messages only (no fire detection)")
        log(self.cfg, f"FIRE_REPORT and THERMAL_READING at {hz:g} Hz")
