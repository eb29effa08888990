"""A worked plug-in planner: lawnmower search with nearest-fire mitigation (docs/planners.md).

    swarmfire run --method examples.lawnmower:Lawnmower --seed 1

Search: UAV k owns the k-th of n equal vertical strips of the area and sweeps it in lanes
2 d_det apart, back and forth.  d_det is where eq 8 reaches the detection threshold,
exp(-d_det^2 / 2 sigma^2) = gamma, so every fire front in the strip passes within d_det of a lane.
Mitigation: a UAV that sees fires (P > gamma: its own information structure, as the seam's
contract asks) flies along the front of the nearest one at the quench speed, spraying within
the spray range; when it sees none (fire out), it goes back to its lanes.

It draws no random numbers (the sweep is fixed), so a seed changes only the start positions and
the sensor noise.  No swarms: its UAVs are placed and counted like the baselines'.
"""
from __future__ import annotations

import numpy as np

from mission.planner.mitigation import front_waypoint, nominal_angular_velocity
from mission.planner.params import PlannerParams
from vehicle_sim.world.ellipse import signed_distance_to_front
from vehicle_sim.seam import Commands, Observation

SEARCH, QUENCH = 0, 2          # the protocol's roles (0 searching, 2 quenching)


class Lawnmower:
    swarms = False             # independent UAVs, like the baselines

    def __init__(self, params: PlannerParams, swarm_sizes: list[int], rng: np.random.Generator):
        self.prm = params
        self.n = sum(swarm_sizes)
        d_det = params.sigma_m * np.sqrt(-2.0 * np.log(params.gamma))
        self.lanes = [self._strip(k, d_det) for k in range(self.n)]
        self.wp = np.zeros(self.n, dtype=np.int64)     # index of the next lane waypoint
        self.dir = np.ones(self.n, dtype=np.int64)     # +1 sweeping on, -1 sweeping back
        self.role = np.full(self.n, SEARCH, dtype=np.int64)

    def _strip(self, k: int, d_det: float) -> np.ndarray:
        """Waypoints of strip k: the ends of its m lanes, spaced w/m <= 2 d_det (half that from
        the strip's edges), alternately bottom-top and top-bottom."""
        w = self.prm.width_m / self.n
        m = int(np.ceil(w / (2.0 * d_det)))
        xs = k * w + (np.arange(m) + 0.5) * (w / m)
        y = (d_det, self.prm.height_m - d_det)
        return np.array([(x, y[(i + e) % 2]) for i, x in enumerate(xs) for e in (0, 1)])

    def step(self, obs: Observation) -> Commands:
        p_ref, v_ff, spray = obs.p.copy(), np.zeros((obs.n, 2)), np.zeros(obs.n, dtype=bool)
        nearest = self._nearest_seen_front(obs)
        for k in range(obs.n):
            if k in nearest:
                p_ref[k], v_ff[k], spray[k] = self._quench(obs, *nearest[k])
                self.role[k] = QUENCH
            else:
                p_ref[k] = self._search(obs.p[k], k)
                self.role[k] = SEARCH
        return Commands(p_ref=p_ref, v_ff=v_ff, spray=spray)

    def _nearest_seen_front(self, obs: Observation) -> dict:
        """{UAV k: (fire j, distance d, parametric angle t)} of the nearest front each UAV sees
        (P > gamma: the profile is its own), every (UAV, fire) pair in one vectorised call."""
        k, j = np.nonzero((obs.P > self.prm.gamma) & np.isfinite(obs.fire_a))
        if k.size == 0:
            return {}
        c = obs.fire_centre[j]
        d, t = signed_distance_to_front(obs.p[k, 0] - c[:, 0], obs.p[k, 1] - c[:, 1],
                                        obs.fire_a[j], obs.fire_b[j])
        out = {}
        for i in np.lexsort((np.abs(d), k)):          # by UAV, then nearest first
            out.setdefault(int(k[i]), (int(j[i]), float(d[i]), float(t[i])))
        return out

    def _search(self, p: np.ndarray, k: int) -> np.ndarray:
        lanes = self.lanes[k]
        if np.hypot(*(lanes[self.wp[k]] - p)) < self.prm.waypoint_tolerance_m:
            if not 0 <= self.wp[k] + self.dir[k] < len(lanes):
                self.dir[k] = -self.dir[k]             # end of the strip: sweep it back
            self.wp[k] = (self.wp[k] + self.dir[k]) % len(lanes)
        return lanes[self.wp[k]]

    def _quench(self, obs: Observation, j: int, d: float, t: float):
        """Along fire j's front, one planner period ahead, spraying when within range."""
        c, a, b = obs.fire_centre[j], obs.fire_a[j], obs.fire_b[j]
        omega = nominal_angular_velocity(self.prm.quench_speed_mps, a, b)
        p, v = front_waypoint(c, a, b, t + omega * self.prm.dt, omega)
        return p, v, abs(d) < self.prm.spray_range_m

    def phase_counts(self) -> tuple[int, int]:
        """(UAVs searching, UAVs quenching): each UAV is its own group, as for the baselines."""
        q = int(np.sum(self.role == QUENCH))
        return self.n - q, q
