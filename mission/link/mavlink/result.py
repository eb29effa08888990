"""The mission's result over MAVLink, as ``mission.link.runner`` reports the in-process one
(``MissionResult``: the fires' metrics, the planner's counts and issue 14's totals at the
mission's end), and the link's own report (``link``: frames, resends, losses, per-vehicle
sensors)."""
from __future__ import annotations

import time

import numpy as np

from mission.link.runner import FireResult, MissionResult, repulsion_totals


class Reporting:
    """Part of ``MavlinkMission``: ``MissionResult`` and the ``link`` report."""

    def _result(self, t_end: float) -> MissionResult:
        scn = self.setup.scenario
        a0, b0 = np.asarray(scn.fire_a0, dtype=float), np.asarray(scn.fire_b0, dtype=float)
        init = np.pi * a0 * b0                        # as FireField.initial_area
        completed = self.m.all_out
        # a fire still burning: the largest area reported so far (a lower bound of its peak)
        peak = np.where(np.isfinite(self.m.peak), self.m.peak, np.maximum(init, self.m.seen_area))
        fires = [FireResult(index=j, centre_m=[float(c) for c in scn.fire_centres[j]],
                            initial_area_m2=float(init[j]),
                            detection_time_s=None if np.isnan(self.m.detect[j]) else float(self.m.detect[j]),
                            extinction_time_s=None if np.isnan(self.m.out_time[j]) else float(self.m.out_time[j]),
                            burnt_area_m2=float(peak[j]))
                 for j in range(self.n_f)]
        all_detected = not np.isnan(self.m.detect).any()
        return MissionResult(
            method=self.setup.method, swarm_sizes=self.setup.swarm_sizes, seed=self.setup.seed,
            completed=completed,
            detection_time_s=float(np.max(self.m.detect)) if all_detected else None,
            mission_time_s=float(np.nanmax(self.m.out_time)) if completed else None,
            fer=float((peak.sum() - init.sum()) / init.sum()),
            burnt_area_m2=float(peak.sum()), initial_area_m2=float(init.sum()),
            sim_time_s=float(t_end), fires=fires,
            **(self._final if self._final is not None else self._planner_totals()),
            **(self._totals if self._totals is not None else self._resource_totals()))

    def _planner_totals(self) -> dict:
        """The planner's own counts in the result (DFC rule 2's buffer time, MSCIDC's
        repulsions), taken where the in-process runner takes them: at the mission's end, before
        the planner steps at that tick.  The ``linger_s`` flown after the end steps the planner
        on, and a swarm on a repulsion leg then would add its seconds (the wind full stack
        counted 54 swarm-s against the in-process 49: 5 s of linger on one repelled swarm)."""
        return {"dfc_buffer_s": float(getattr(self.planner, "buffer_s", 0.0)),
                **repulsion_totals(self.planner)}

    def _resource_totals(self) -> dict:
        """MissionResult's issue-14 totals as the telemetry told them (runner._resource_totals)."""
        if not self.resources_on:
            return {}
        obs = self._resources()
        lost = (self.docked == 3) | (self.docked == 4)
        vehicles = [{"vehicle": i, "refills": int(self.refills[i]), "swaps": int(self.swaps[i]),
                     "failsafes": int(self.failsafes[i]), "docked": int(self.docked[i]),
                     "lost_to_failsafe": bool(lost[i]),
                     "water_kg": None if obs["water_kg"] is None else float(obs["water_kg"][i]),
                     "battery_frac": None if obs["battery_frac"] is None else float(obs["battery_frac"][i])}
                    for i in range(self.n)]
        return {"refills": int(self.refills.sum()), "swaps": int(self.swaps.sum()),
                "lost_to_failsafe": int(lost.sum()), "vehicles": vehicles}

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
