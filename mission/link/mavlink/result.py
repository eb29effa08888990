"""The mission's metrics as the link learns them (docs/mission_layer.md, "Metrics"):
detections (the planner's observation or the first detected FIRE_REPORT), fires out (the
simulator's FIRE_OUT or its ``FIRE j OUT`` STATUSTEXT) and the resource STATUSTEXTs counted
during the mission; the result, as ``mission.link.runner`` reports the in-process one
(``MissionResult``), and the link's own report (``link``: frames, resends, losses, sensors)."""
from __future__ import annotations

import math
import time

import numpy as np

from mission.link.engine import detect_fires
from mission.link.mavlink.config import FIRE_OUT_PATTERN, log
from mission.link.mavlink.fleet import VehicleLink
from mission.link.runner import MissionResult, mission_result, planner_totals, resource_totals
from vehicle_sim.seam import Observation


class Metrics:
    """The fires' metrics as the link learns them: detection and out times, peak areas (NaN: not
    yet) and the largest area pi a b a vehicle reported of each (burning fires)."""

    def __init__(self, n_f: int):
        self.detect, self.out_time, self.peak = (np.full(n_f, np.nan) for _ in range(3))
        self.seen_area = np.zeros(n_f)

    @property
    def all_out(self) -> bool:
        return bool(np.all(np.isfinite(self.out_time)))


class Reporting:
    """Part of ``MavlinkMission``: the fleet's callbacks for STATUSTEXT and FIRE_OUT, the
    detection rule of each link mode, ``MissionResult`` and the ``link`` report."""

    def _on_text(self, link: VehicleLink, text: str) -> None:
        if self.resources_on and self._mission_on:
            if text == "Refill complete":
                self.refills[link.instance] += 1
            elif text == "Battery swap complete":
                self.swaps[link.instance] += 1
        mt = FIRE_OUT_PATTERN.match(text)
        if mt is None:
            return
        self._fire_out(link, int(mt.group(1)), float(mt.group(2)), float(mt.group(3)), "STATUSTEXT")

    def _on_fire_out(self, link: VehicleLink, j: int, out_time_ms: int, peak: float) -> None:
        self._fire_out(link, j, out_time_ms / 1000.0, peak, "FIRE_OUT")

    def _fire_out(self, link: VehicleLink, j: int, out_s: float, peak: float, via: str) -> None:
        """The simulator's truth that fire j is out (STATUSTEXT ``FIRE j OUT`` once, FIRE_OUT at
        once and then periodically): idempotent, the first copy counts (they all carry the same
        values)."""
        if 0 <= j < self.n_f and not np.isfinite(self.m.out_time[j]) and math.isfinite(peak):
            self.m.out_time[j] = self._snap(out_s)
            self.m.peak[j] = peak
            self.fire_out_via[j] = via
            log(self.cfg, f"fire {j} out at {self.m.out_time[j]:.1f} s (sysid {link.sysid}, {via})")

    def _detect(self, obs: Observation) -> None:
        """Lockstep: the first planner tick whose observation has P > gamma (the in-process
        runner's rule; the report is of that tick).  Real time: the time of the first detected
        FIRE_REPORT received from any vehicle (the sensing time, as a ground station sees it;
        the planner tick that follows comes up to a period later), not before the mission's
        start (a fire seen during the set-up is detected at the start)."""
        if self.cfg.lockstep:
            detect_fires(float(obs.t), np.ascontiguousarray(obs.P, dtype=float),
                         self.physics.gamma, self.m.detect)
            return
        for j in np.flatnonzero(np.isnan(self.m.detect)):
            times = [l.first_detected_ms[j] for l in self.fleet if j in l.first_detected_ms]
            if times:
                self.m.detect[j] = max(self.t_start, self._snap(min(times) / 1000.0))

    def _result(self, t_end: float) -> MissionResult:
        scn = self.setup.scenario
        a0, b0 = np.asarray(scn.fire_a0, dtype=float), np.asarray(scn.fire_b0, dtype=float)
        init = np.pi * a0 * b0                        # as FireField.initial_area
        # a fire still burning: the largest area reported so far (a lower bound of its peak)
        peak = np.where(np.isfinite(self.m.peak), self.m.peak, np.maximum(init, self.m.seen_area))
        return mission_result(
            self.setup, scn.fire_centres, init, self.m.detect, self.m.out_time, peak,
            completed=self.m.all_out, sim_time_s=t_end,
            **(self._final if self._final is not None else planner_totals(self.planner)),
            **(self._totals if self._totals is not None else self._resource_totals()))

    def _resource_totals(self) -> dict:
        """MissionResult's issue-14 totals as the telemetry told them."""
        if not self.resources_on:
            return {}
        obs = self._resources()
        return resource_totals(self.refills, self.swaps, self.failsafes, self.docked,
                               obs["water_kg"], obs["battery_frac"])

    def _link_report(self, end_reason: str, t_start: float, wall0: float, wall_mission: float) -> dict:
        cfg = self.cfg
        return {
            "transport": "mavlink", "lockstep": cfg.lockstep, "end": end_reason,
            "mission_start_sim_s": t_start, "planner_ticks": self.ticks,
            "lost_vehicles": {str(k): t for k, t in sorted(self.lost_at.items())},
            "wall_s": round(time.monotonic() - wall0, 3), "mission_wall_s": round(wall_mission, 3),
            "sim_s_per_wall_s": round((self.t - t_start) / wall_mission, 2) if wall_mission > 0 else None,
            "rx_frames": sum(l.rx for l in self.fleet), "rx_bad": sum(l.rx_bad for l in self.fleet),
            "rx_bad_by_kind": self.fleet.bad_counts(), "signing": self.fleet.signing is not None,
            "offboard_resumes": {str(k): c for k, c in sorted(self.resumed.items())},
            "tick_copies": cfg.tick_copies if cfg.lockstep else None,
            "ticks_repeated": self.ticks_repeated if cfg.lockstep else None,
            "spray_resends": self.spray_resends,
            "planner_step_max_wall_s": round(self.worker.longest_s, 4),
            "planner_warm_up_wall_s": None if self.worker.warm_s is None else round(self.worker.warm_s, 3),
            "fire_out_via": {str(j): v for j, v in sorted(self.fire_out_via.items())},
            "phase_messages": self.announcer.sent if self.announcer else 0,
            "autopilots": {str(l.instance): l.conv.name for l in self.fleet},
            "sensors": {str(l.instance): ("companion" if l.companion is not None and l.companion_rx
                                          else "dialect") if self._dialect(l) else "standard"
                        for l in self.fleet},
            "companion_frames": {str(l.instance): l.companion_rx for l in self.fleet
                                 if l.companion is not None},
        }
