"""The paper's baselines: every UAV searches on its own (no swarm), then mitigates with dynamic
formation control (DFC).  See docs/baselines.md for the reconstruction of OMS-DFC.

Search walks (a new waypoint only when the current one is reached, headings U(0, 2 pi)):
* Uniform, Normal, Levy: eq 17's form with the same search step length L_s for every walk and
  l ~ U(0, 1), |N(0, 1)| or the truncated power law l^-mu of MSCIDC's exploration;
* OMS (Harikumar et al., IEEE T-ASE 2019), three levels on the UAV's own sensing, chosen at each
  waypoint.  ``baselines.oms_variant = "chemotaxis"`` (the first reading): on the temperature
  detector, Levy flight while T < xi (no information), Brownian search (legs s_b l, any heading)
  near a possible fire (T >= xi) and directionally driven Brownian search along the sensed
  gradient (T >= xi and dT/dt > 0: heading within +-oms_cone of the current heading).
  ``"imager"``: the same three levels on the sensor that gives "information about the possible
  fire location" (the OMS abstract), the thermal imager's eq 8 reading P = max_j P_j: Levy while
  P <= gamma0 (the imager sees nothing), Brownian while it sees a possible fire, directionally
  driven Brownian when P has risen since the last waypoint (docs/baselines.md).

Mitigation: DFC (``dfc.py``), with the two rules of OMS's DFC when ``baselines.dfc_rules = "oms"``.
"""
from __future__ import annotations

import numpy as np

from mission.planner._readable.common import (APPROACH, QUENCH, SEARCH, FireKnowledge, approach_targets,
                                    empty_commands, heading_of)
from mission.planner._readable.dfc import buffer_fraction, dfc_step, effective_sprayers, may_join, sprayers_on
from mission.planner._readable.mitigation import front_waypoint, nominal_angular_velocity
from mission.planner.params import PlannerParams
from mission.planner._readable.resources import ResourcePolicy
from mission.planner._readable.swarm import reflect_into_area
from mission.planner._readable.walks import brownian_legs, levy_legs
from vehicle_sim.seam import Commands, Observation

__all__ = ["IndependentDFCPlanner", "BASELINE_WALKS"]

BASELINE_WALKS = ("Uniform", "Normal", "Levy", "OMS")


class IndependentDFCPlanner:
    def __init__(self, params: PlannerParams, walk: str, n: int, rng: np.random.Generator):
        if walk not in BASELINE_WALKS:
            raise ValueError(f"unknown baseline walk {walk!r}; expected one of {BASELINE_WALKS}")
        self.prm = params
        self.walk = walk
        self.method = f"{walk}-DFC"
        self.n = n
        self.rng = rng
        self.role = np.full(n, SEARCH)
        self.fire_of = np.full(n, -1)
        self.wp = np.full((n, 2), np.nan)
        self.theta = np.zeros(n)
        self.fires = [FireKnowledge() for _ in range(params.n_fires)]
        self.alive = np.ones(n, dtype=bool)
        self.P_last = np.zeros(n)                  # OMS "imager": P at the last waypoint
        self.remainder = np.zeros(params.n_fires)  # DFC rule 2: sprayer count carried per fire
        self.buffer = np.zeros(params.n_fires)     # DFC rule 2: buffer time per fire (s)
        # the resource policy (mission/planner/resources.py), None without [resource_policy]
        rp = getattr(params, "resources", None)
        self.policy = ResourcePolicy(rp, n) if rp is not None else None

    @property
    def rules(self) -> bool:
        return self.prm.dfc_rules == "oms"

    @property
    def buffer_s(self) -> float:
        """DFC rule 2's buffer time of this mission so far: the formation-seconds lost to
        re-quenching overlapped footprints (0 without the rules)."""
        return float(self.buffer.sum())

    def phase_counts(self) -> tuple[int, int]:
        live = self.alive
        q = int(np.sum(live & (self.role != SEARCH)))
        return int(live.sum()) - q, q

    def step(self, obs: Observation) -> Commands:
        self.alive = obs.alive.copy()
        if self.policy is not None:
            self._resource_events(obs)
        for fk in self.fires:
            fk.quenchers = [k for k in fk.quenchers if self.alive[k]]
        self._update_fires(obs)
        self._detections(obs)
        cmd = empty_commands(obs)
        self._search(obs, cmd)
        for j in range(len(self.fires)):
            self._mitigate(j, obs, cmd)
        if self.policy is not None:
            self.policy.command(cmd)
        return cmd

    # -- resources (mission/planner/resources.py; docs/resources.md) ------------------------------
    def _resource_events(self, obs: Observation) -> None:
        """The policy's departures and returns.  A UAV away leaves its formation as a vehicle
        that does not answer: the quenchers left re-space by DFC's law (2 pi / N with the new
        N), and DFC rule 1 counts only the UAVs on the fire, so a searcher that finds it may
        take the free place.  Nobody is called in from afar: OMS's search stage runs "without
        communication between UAVs" (the OMS abstract, docs/baselines.md)."""
        pol = self.policy
        back = pol.update_from(obs)
        self.alive &= pol.on_duty
        for k in back:
            self._rejoin(int(k))

    def _rejoin(self, k: int) -> None:
        """UAV k is back: it returns to the fire it left while that fire burns and rule 1 has
        room for it (as any UAV taking up a fire), else it resumes its own search."""
        j = int(self.fire_of[k])
        fk = self.fires[j] if j >= 0 else None
        if fk is not None and not fk.out and (
                not self.rules or may_join(self._committed(j) - int(self.alive[k]), fk.area,
                                           self.prm.dfc_footprint_m2)):
            self.role[k] = APPROACH
        else:
            self.role[k], self.fire_of[k] = SEARCH, -1
        self.wp[k] = np.nan

    def _front_reached_unseen(self, j: int, on: np.ndarray, obs: Observation) -> bool:
        """As MSCIDC's: an approacher within spray range of the known front that sees nothing
        finds the fire out (every quencher may have been away when it went out)."""
        fk = self.fires[j]
        appr = on[self.role[on] == APPROACH]
        if not appr.size or not fk.known:
            return False
        _, d, _ = approach_targets(obs.p[appr], fk)
        return bool(np.any(np.abs(d) <= self.prm.spray_range_m))

    # -- fires -------------------------------------------------------------------------------------
    def _update_fires(self, obs: Observation) -> None:
        g = self.prm.gamma
        for j, fk in enumerate(self.fires):
            if fk.out:
                continue
            on = np.flatnonzero((self.fire_of == j) & self.alive)
            if not on.size:
                continue
            if np.any(obs.P[on, j] > g):
                fk.update(obs, j)
            elif fk.quenchers or (self.policy is not None
                                  and self._front_reached_unseen(j, on, obs)):
                # nobody on the front sees it: out
                fk.out = True
                fk.quenchers = []
                self.role[on] = SEARCH
                self.fire_of[on] = -1
                self.wp[on] = np.nan

    def _detections(self, obs: Observation) -> None:
        g = self.prm.gamma
        searching = np.flatnonzero((self.role == SEARCH) & self.alive)
        for k in searching:
            seen = np.flatnonzero(obs.P[k] > g)
            for j in seen:
                fk = self.fires[j]
                if fk.out:
                    continue
                fk.update(obs, j)
                if np.isnan(fk.detected_at):
                    fk.detected_at = obs.t
                if self.rules and not may_join(self._committed(j), fk.area,
                                               self.prm.dfc_footprint_m2):
                    continue                # rule 1: no room on this fire, keep searching
                self.role[k] = APPROACH
                self.fire_of[k] = j
                break

    def _committed(self, j: int) -> int:
        """UAVs approaching or quenching fire j."""
        return int(np.sum((self.fire_of == j) & self.alive))

    # -- search --------------------------------------------------------------------------------------
    def _search(self, obs: Observation, cmd: Commands) -> None:
        prm = self.prm
        s = np.flatnonzero((self.role == SEARCH) & self.alive)
        if not s.size:
            return
        d = np.hypot(*(obs.p[s] - self.wp[s]).T)
        reached = s[(d < prm.waypoint_tolerance_m) | np.isnan(d)]   # NaN: no waypoint yet
        for k in reached:
            self.wp[k] = self._new_waypoint(k, obs)
        cmd.p_ref[s] = self.wp[s]

    def _new_waypoint(self, k: int, obs: Observation) -> np.ndarray:
        prm = self.prm
        rng = self.rng
        psi = rng.uniform(0.0, 2.0 * np.pi)
        if self.walk == "Uniform":
            step = prm.levy_step_m * float(rng.random())
        elif self.walk == "Normal":
            step = prm.levy_step_m * abs(float(rng.standard_normal()))
        elif self.walk == "Levy":
            step = prm.levy_step_m * float(levy_legs(rng, prm.levy_mu, prm.levy_max_leg, 1)[0])
        elif prm.oms_variant == "imager":   # OMS: three levels on the imager
            p_k = float(obs.P[k].max()) if obs.P.shape[1] else 0.0
            if p_k <= prm.gamma0:
                step = prm.levy_step_m * float(levy_legs(rng, prm.levy_mu, prm.levy_max_leg, 1)[0])
            else:
                step = prm.brownian_step_m * float(
                    brownian_legs(rng, 1, absolute=prm.brownian_leg == "abs")[0])
                if p_k > self.P_last[k]:
                    phi = heading_of(obs.v[k], psi)
                    psi = rng.uniform(phi - prm.oms_cone_rad, phi + prm.oms_cone_rad)
            self.P_last[k] = p_k
        else:   # OMS: three levels on the temperature detector
            if obs.T[k] < prm.xi_k:
                step = prm.levy_step_m * float(levy_legs(rng, prm.levy_mu, prm.levy_max_leg, 1)[0])
            else:
                step = prm.brownian_step_m * float(
                    brownian_legs(rng, 1, absolute=prm.brownian_leg == "abs")[0])
                if obs.dTdt[k] > 0.0:
                    phi = heading_of(obs.v[k], psi)
                    psi = rng.uniform(phi - prm.oms_cone_rad, phi + prm.oms_cone_rad)
        wp = obs.p[k] + step * np.array([np.cos(psi), np.sin(psi)])
        return reflect_into_area(wp[None, :], prm.width_m, prm.height_m)[0]

    # -- dynamic formation control ---------------------------------------------------------------
    def _mitigate(self, j: int, obs: Observation, cmd: Commands) -> None:
        prm = self.prm
        fk = self.fires[j]
        if fk.out or not fk.known:
            return
        appr = np.flatnonzero((self.role == APPROACH) & (self.fire_of == j) & self.alive)
        if appr.size:
            tgt, d, t = approach_targets(obs.p[appr], fk)
            cmd.p_ref[appr] = tgt
            arrived = (np.abs(d) <= prm.spray_range_m) & (obs.P[appr, j] > prm.gamma)
            for k, tk in zip(appr[arrived], t[arrived]):
                self.role[k] = QUENCH
                self.theta[k] = tk
                fk.quenchers.append(int(k))
        q = np.asarray(fk.quenchers, dtype=int)
        if not q.size:
            return
        omega = nominal_angular_velocity(prm.quench_speed_mps, fk.a, fk.b)
        th, th_dot = dfc_step(self.theta[q], omega, prm.dfc_gain, prm.dt)
        self.theta[q] = th
        p_ref, v_ff = front_waypoint(fk.centre, fk.a, fk.b, th, th_dot, fk.theta)
        cmd.p_ref[q] = p_ref
        cmd.v_ff[q] = v_ff
        if not self.rules:
            cmd.spray[q] = True
            return
        # rule 2: only n_eff footprints' worth meets burning fuel; the rest is buffer time
        a_fp = prm.dfc_footprint_m2
        n_eff = effective_sprayers(q.size, fk.area, a_fp)
        k_on, self.remainder[j] = sprayers_on(self.remainder[j], n_eff)
        cmd.spray[q[:k_on]] = True
        self.buffer[j] += buffer_fraction(q.size, fk.area, a_fp) * prm.dt
