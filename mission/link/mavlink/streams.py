"""What the vehicles are asked to send before the mission: ArduPilot's telemetry streams
(it streams nothing until asked), our dialect's sensor messages at a rate, and ArduCopter's GCS
failsafe parameters (SYSID_MYGCS set to ours where the failsafe is on)."""
from __future__ import annotations

import time

from mission.link.mavlink.config import LinkError
from mission.link.mavlink.ids import (
    ANY_RESULT, MAV_CMD_SET_MESSAGE_INTERVAL, MAV_DATA_STREAM_EXTENDED_STATUS,
    MAV_DATA_STREAM_EXTRA3, MAV_DATA_STREAM_POSITION, MAV_PARAM_TYPE_INT16, MAV_RESULT_ACCEPTED,
    MSG_LOCAL_POSITION_NED,
)
from mission.link.mavlink.progress import log
from vehicle_sim.protocol import MISSION_SYSID, MSG_FIRE_REPORT, MSG_THERMAL_READING


class Streams:
    """Part of ``MavlinkMission``: stream rates and parameters asked at set-up."""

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
        if not ap:
            return
        self._read_params(ap, ("FS_GCS_ENABLE", "SYSID_MYGCS"))
        silent = [l.instance for l in ap if "FS_GCS_ENABLE" not in l.params]
        if silent:
            log(self.cfg, f"warning: no FS_GCS_ENABLE from vehicle(s) {silent}: GCS failsafe unknown")
        take = [l for l in ap if l.params.get("FS_GCS_ENABLE", 0.0) != 0.0 and
                l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
        if not take:
            return
        for attempt in range(self.cfg.command_retries):
            todo = [l for l in take if l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
            if not todo:
                break
            for l in todo:
                l.mav.param_set_send(l.sysid, 1, b"SYSID_MYGCS", float(MISSION_SYSID),
                                     MAV_PARAM_TYPE_INT16)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and \
                    any(l.params.get("SYSID_MYGCS") != float(MISSION_SYSID) for l in todo):
                self._poll(0.01)
        bad = [l.instance for l in take if l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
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
            refused = [l.instance for l in links
                       if l.acks.get(MAV_CMD_SET_MESSAGE_INTERVAL) != MAV_RESULT_ACCEPTED]
            if refused:
                self.dialect_sensors -= set(refused)
        without = sorted(set(l.instance for l in links) - self.dialect_sensors)
        if without:
            comp = [k for k in without if self.fleet.links[k].companion is not None]
            log(self.cfg, f"vehicle(s) {without} refuse FIRE_REPORT/THERMAL_READING"
                           + (f"; {comp} sensed by a companion computer" if comp else "")
                           + ": the others flown on standard messages only (no fire detection)")
        log(self.cfg, f"FIRE_REPORT and THERMAL_READING at {hz:g} Hz")
