"""The mission's metrics as the link learns them: detections (the planner's observation or
the first detected FIRE_REPORT) and fires out (the simulator's FIRE_OUT or its ``FIRE j OUT``
STATUSTEXT), and the resource STATUSTEXTs counted during the mission (docs/mission_layer.md)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mission.link.mavlink.fleet import VehicleLink
from mission.link.mavlink.ids import FIRE_OUT_PATTERN
from mission.link.mavlink.progress import log
from vehicle_sim.seam import Observation


@dataclass
class Metrics:
    n_f: int
    detect: np.ndarray = field(init=False)
    out_time: np.ndarray = field(init=False)
    peak: np.ndarray = field(init=False)

    def __post_init__(self):
        self.detect = np.full(self.n_f, np.nan)
        self.out_time = np.full(self.n_f, np.nan)
        self.peak = np.full(self.n_f, np.nan)
        self.seen_area = np.zeros(self.n_f)     # largest pi a b a vehicle reported (burning fires)

    @property
    def all_out(self) -> bool:
        return bool(np.all(np.isfinite(self.out_time)))


class Detection:
    """Part of ``MavlinkMission``: the fleet's callbacks for STATUSTEXT and FIRE_OUT, and the
detection rule of each link mode."""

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
            seen = (obs.P > self.physics.gamma).any(axis=0) & np.isnan(self.m.detect)
            self.m.detect[seen] = obs.t
            return
        for j in np.flatnonzero(np.isnan(self.m.detect)):
            times = [l.first_detected_ms[j] for l in self.fleet if j in l.first_detected_ms]
            if times:
                self.m.detect[j] = max(self.t_start, self._snap(min(times) / 1000.0))
