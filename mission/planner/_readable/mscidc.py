"""MSCIDC, Algorithm 1: multi-swarm cooperative information-driven search and divide-and-conquer
mitigation, with global regulative merging and repulsion.

Information structure: a swarm decides from its own members' sensing only (Y_si of Sec. III-A),
except for the global inter-swarm cooperation of merging and repulsion, which knows which fires are
under mitigation, by how many swarms, and their areas.  The number of fires n_f is assumed known
(the paper's assumption behind F_r in eq 22).
"""
from __future__ import annotations

import numpy as np

from mission.planner._readable.common import (APPROACH, QUENCH, SEARCH, FireKnowledge, approach_targets,
                                    empty_commands, heading_of)
from mission.planner._readable.merging import merge_condition, repelled
from mission.planner._readable.mitigation import (angular_step, front_waypoint, nominal_angular_velocity,
                                        to_and_fro)
from mission.planner.params import PlannerParams
from mission.planner._readable.resources import BATTERY, ON_DUTY, WATER, ResourcePolicy
from mission.planner._readable.search import (cone_half_angle, max_information_member, search_angles,
                                    search_waypoints)
from mission.planner.sectors import sector_bounds_parametric
from mission.planner._readable.swarm import (attract_waypoints, keep_in_projected_boundary,
                                   reflect_into_area, swarm_centre)
from mission.planner._readable.walks import brownian_legs, levy_legs
from vehicle_sim.seam import Commands, Observation

__all__ = ["MSCIDCPlanner"]


class MSCIDCPlanner:
    method = "MSCIDC"

    def __init__(self, params: PlannerParams, swarm_sizes: list[int], rng: np.random.Generator):
        self.prm = params
        self.rng = rng
        self.swarm_sizes = list(swarm_sizes)
        self.n = sum(swarm_sizes)
        bounds = np.cumsum([0] + self.swarm_sizes)
        self.members = [np.arange(bounds[i], bounds[i + 1]) for i in range(len(swarm_sizes))]
        self.swarm_of = np.repeat(np.arange(len(swarm_sizes)), swarm_sizes)
        self.role = np.full(self.n, SEARCH)
        self.fire_of = np.full(self.n, -1)
        self.wp = np.full((self.n, 2), np.nan)
        self.theta = np.zeros(self.n)
        self.theta_r = np.zeros(self.n)
        self.mu = np.ones(self.n)
        self.sector = np.full(self.n, -1)
        self.swarm_fire = np.full(len(swarm_sizes), -1)      # fire a swarm mitigates, -1 searching
        self.replan = np.ones(len(swarm_sizes), dtype=bool)   # needs a new waypoint set
        # Repulsion (Sec. III-B): the heading of the repulsion leg a swarm flies, NaN when none.
        # Taken once when the repulsion begins and held until the leg's waypoint is reached.
        self.repel_phi = np.full(len(swarm_sizes), np.nan)
        # per swarm: repulsions begun, repulsion legs flown to their waypoint, seconds repelling
        self.repel_n = np.zeros((len(swarm_sizes), 3))
        # member_waypoints = "leader": the swarm's destination (k*'s waypoint at the last swarm
        # replan) and that member, the leader, whose arrival replans the swarm
        self.dest = np.full((len(swarm_sizes), 2), np.nan)
        self.leader = np.full(len(swarm_sizes), -1)
        self.fires = [FireKnowledge() for _ in range(params.n_fires)]
        self.fire_swarms: list[list[int]] = [[] for _ in range(params.n_fires)]
        self.alive = np.ones(self.n, dtype=bool)
        self._starts = bounds[:-1]              # members of a swarm are a contiguous block
        # the resource policy (mission/planner/resources.py), None without [resource_policy]
        rp = getattr(params, "resources", None)
        self.policy = ResourcePolicy(rp, self.n) if rp is not None else None

    # -- the seam ---------------------------------------------------------------------------------
    def step(self, obs: Observation) -> Commands:
        self.alive = obs.alive.copy()
        if self.policy is not None:
            self._resource_events(obs)
        self._drop_lost_vehicles()
        self._update_fire_knowledge(obs)
        self._end_repulsion_legs(obs)
        for i in self._encounter_candidates(obs):
            self._search_events(i, obs)
        self._global_recruitment()
        if self.policy is not None:
            self._call_in(obs)
        cmd = empty_commands(obs)
        self._search(obs, cmd)
        for j, fk in enumerate(self.fires):
            if self.fire_swarms[j]:
                self._mitigate(j, obs, cmd)
        if self.policy is not None:
            self.policy.command(cmd)
        return cmd

    # -- resources (mission/planner/resources.py; docs/resources.md) ------------------------------
    def _resource_events(self, obs: Observation) -> None:
        """The policy's departures and returns.  A UAV away is, to the swarm, a member that does
        not answer: ``_drop_lost_vehicles`` takes it off its fire's quenchers and re-divides the
        front into equal-area sectors among those left (eq 18: "The members of the swarm should
        cover an equal non-overlapping area even when the area is shrinking")."""
        pol = self.policy
        back = pol.update_from(obs)
        self.alive &= pol.on_duty
        for k in back:
            self._rejoin(int(k))

    def _rejoin(self, k: int) -> None:
        """UAV k is back: it rejoins its swarm's task.  A swarm on a fire: k approaches the fire
        and takes a sector when it reaches the front (sectors re-assigned, eq 18); a searching
        swarm: k draws a new waypoint, and local attraction (eq 4) pulls it to the swarm centre
        while it is outside the swarm boundary."""
        j = int(self.swarm_fire[self.swarm_of[k]])
        if j >= 0 and not self.fires[j].out:
            self.role[k], self.fire_of[k] = APPROACH, j
        else:
            self.role[k], self.fire_of[k] = SEARCH, -1
        self.wp[k] = np.nan

    def _front_reached_unseen(self, j: int, group: np.ndarray, obs: Observation) -> bool:
        """With resources, every quencher of a fire may be away when it goes out; the swarm
        then learns it on return: an approacher within spray range of the known front that
        sees nothing (P <= gamma) finds the fire out."""
        fk = self.fires[j]
        appr = group[self.role[group] == APPROACH]
        if not appr.size or not fk.known:
            return False
        _, d, _ = approach_targets(obs.p[appr], fk)
        return bool(np.any(np.abs(d) <= self.prm.spray_range_m))

    def _call_in(self, obs: Observation) -> None:
        """Eq 22 extended by "target capacity" (the paper's conclusion): a fire whose members
        on the front fell below ``call_in_below_frac`` of the members its swarms committed
        (those away refilling or swapping included, those lost not) calls in the nearest
        searching swarm, one per fire per period, while N_qs < delta_s: merging's condition
        (A_f > delta_A or F_r < delta_f) with "or short of quenchers" added.  Nearest: its
        live members' centre (eq 3) to the fire's known centre (global inter-swarm knowledge,
        which merging already uses)."""
        prm = self.prm
        frac = self.policy.prm.call_in_below_frac
        present = obs.alive & np.isin(self.policy.errand, (ON_DUTY, WATER, BATTERY))
        for j, fk in enumerate(self.fires):
            swarms = self.fire_swarms[j]
            if fk.out or not swarms or not fk.known or len(swarms) >= prm.delta_s:
                continue
            members = np.concatenate([self.members[i] for i in swarms])
            committed = int(present[members].sum())
            on_front = int(self.alive[members].sum())
            if committed == 0 or on_front >= frac * committed:
                continue
            free = [i for i in range(len(self.members))
                    if self.swarm_fire[i] < 0 and self.live_members(i).size]
            if not free:
                continue
            dist = [float(np.hypot(*(swarm_centre(obs.p[self.live_members(i)]) - fk.centre)))
                    for i in free]
            self._join(free[int(np.argmin(dist))], j, obs.t)

    # -- bookkeeping ------------------------------------------------------------------------------
    def live_members(self, i: int) -> np.ndarray:
        m = self.members[i]
        return m[self.alive[m]]

    @property
    def fires_remaining(self) -> int:
        """F_r: fires not yet put out (n_f assumed known)."""
        return sum(not fk.out for fk in self.fires)

    @property
    def repulsion_counts(self) -> tuple[int, int, float]:
        """(repulsions begun, repulsion legs flown to their waypoint, swarm-seconds repelled)."""
        return (int(self.repel_n[:, 0].sum()), int(self.repel_n[:, 1].sum()),
                float(self.repel_n[:, 2].sum()))

    def phase_counts(self) -> tuple[int, int]:
        """(swarms searching S_s, swarms mitigating S_q), swarms with a live member only."""
        live = [i for i in range(len(self.members)) if self.live_members(i).size]
        q = sum(self.swarm_fire[i] >= 0 for i in live)
        return len(live) - q, q

    def _drop_lost_vehicles(self) -> None:
        for j, fk in enumerate(self.fires):
            lost = [k for k in fk.quenchers if not self.alive[k]]
            if lost:
                fk.quenchers = [k for k in fk.quenchers if self.alive[k]]
                self._assign_sectors(j)

    def _update_fire_knowledge(self, obs: Observation) -> None:
        g = self.prm.gamma
        for j, fk in enumerate(self.fires):
            if fk.out:
                continue
            swarms = self.fire_swarms[j]
            if not swarms:
                continue
            group = np.concatenate([self.live_members(i) for i in swarms])
            sees = group[obs.P[group, j] > g]
            if sees.size:
                fk.update(obs, j)
            elif fk.quenchers or (self.policy is not None
                                  and self._front_reached_unseen(j, group, obs)):
                self._fire_out(j)

    def _fire_out(self, j: int) -> None:
        """Nobody on the front sees the fire any more: it is out; merged swarms split and search."""
        fk = self.fires[j]
        fk.out = True
        for i in self.fire_swarms[j]:
            self.swarm_fire[i] = -1
            self.replan[i] = True
            m = self.members[i]
            self.role[m] = SEARCH
            self.fire_of[m] = -1
        self.fire_swarms[j] = []
        fk.quenchers = []

    def _join(self, i: int, j: int, t: float) -> None:
        """Swarm i starts mitigating fire j: local attraction of all its members to the fire."""
        fk = self.fires[j]
        if not self.fire_swarms[j] and np.isnan(fk.detected_at):
            fk.detected_at = t
        self.fire_swarms[j].append(i)
        self.swarm_fire[i] = j
        m = self.members[i]
        self.role[m] = APPROACH
        self.fire_of[m] = j
        self.repel_phi[i] = np.nan

    # -- search (eqs 14-17), detection, merging and repulsion -----------------------------------
    def _encounter_candidates(self, obs: Observation) -> np.ndarray:
        """Searching swarms whose live members sense (P > gamma0) a fire not yet out, ascending.

        Every branch of ``_search_events`` needs P > gamma0 (detection needs P > gamma > gamma0),
        so the other swarms need no look; this keeps a search tick vectorised."""
        burning = np.array([not fk.out for fk in self.fires])
        P = np.where(self.alive[:, None] & burning[None, :], obs.P, 0.0)
        sensed = np.maximum.reduceat(P.max(axis=1), self._starts) > self.prm.gamma0
        return np.flatnonzero(sensed & (self.swarm_fire < 0))

    def _search_events(self, i: int, obs: Observation) -> None:
        prm = self.prm
        live = self.live_members(i)
        if not live.size:
            return
        P = obs.P[live]
        for j, fk in enumerate(self.fires):
            if fk.out:
                continue
            pmax = float(P[:, j].max())
            if not self.fire_swarms[j]:
                if pmax > prm.gamma:                      # member k detects fire j
                    fk.update(obs, j)
                    self._join(i, j, obs.t)
                    return
            elif pmax > prm.gamma0:                       # a fire another swarm mitigates
                if merge_condition(fk.area, self.fires_remaining, len(self.fire_swarms[j]),
                                   prm.delta_a_m2, prm.delta_f, prm.delta_s):
                    self._join(i, j, obs.t)               # global regulative merging
                    return
                if prm.repulsion == "on" and repelled(pmax, prm.gamma0, prm.gamma) \
                        and np.isnan(self.repel_phi[i]):
                    self._begin_repulsion(i, live, obs)

    def _begin_repulsion(self, i: int, live: np.ndarray, obs: Observation) -> None:
        """Global regulative repulsion: "The repelled swarm uses cooperative information-driven
        exploration in the direction opposite to the maximum information direction" (Sec. III-B).
        The heading is taken once, now, and the swarm replans one exploration leg along it; the
        repulsion lasts until that leg's waypoint is reached (``_end_repulsion_legs``: "only after
        reaching the current waypoint, a new waypoint is generated", Sec. III-A).  Re-deciding it
        every tick would point it back at the fire: k*'s velocity already flies the escape."""
        k_star = live[max_information_member(obs.dTdt[live])]
        phi = heading_of(obs.v[k_star], self.rng.uniform(-np.pi, np.pi))
        self.repel_phi[i] = phi + np.pi           # explore away from max information
        self.replan[i] = True
        self.repel_n[i, 0] += 1

    def _end_repulsion_legs(self, obs: Observation) -> None:
        """A repulsion ends where its leg does: when the swarm would replan at a reached waypoint
        (``leg_reached``), before this tick's encounters, so a swarm still in the band at the
        end of its leg is repelled again at once, with a new heading."""
        for i in np.flatnonzero(~np.isnan(self.repel_phi)):
            live = self.live_members(i)
            if self.swarm_fire[i] >= 0 or not live.size:
                continue
            over, reached = self._leg_over(i, live, obs)
            if over:
                self.repel_phi[i] = np.nan
                self.repel_n[i, 1] += reached

    def _leg_over(self, i: int, live: np.ndarray, obs: Observation) -> tuple[bool, bool]:
        """(the swarm's leg is over, by reaching its waypoint): the condition on which
        ``_search`` replans the swarm.  "leader": its leader reached its waypoint (the swarm's
        destination), or the leader is lost (over, not reached); "swarm" and "per_member": some
        member reached its own waypoint (the swarm-wide repulsion replan drew them all).  A
        member without a waypoint (back from an errand, ``_rejoin``) ends the leg unreached."""
        gap = obs.p[live] - self.wp[live]
        dist = np.sqrt(gap[:, 0] ** 2 + gap[:, 1] ** 2)
        tol = self.prm.waypoint_tolerance_m
        over, at = ~(dist >= tol), dist < tol          # reached or no waypoint; reached
        if self.prm.member_waypoints != "leader":
            return bool(over.any()), bool(at.any())
        lead = self.leader[i]
        if lead < 0 or not self.alive[lead]:
            return True, False
        m = int(np.flatnonzero(live == lead)[0])
        return bool(over[m]), bool(at[m])

    def _global_recruitment(self) -> None:
        """Late in the mission (F_r < delta_f) free swarms merge with the largest fire under
        mitigation that has room (N_qs < delta_s): eq 22 applied by inter-swarm cooperation."""
        prm = self.prm
        if self.fires_remaining >= prm.delta_f:
            return
        for i in range(len(self.members)):
            if self.swarm_fire[i] >= 0 or not self.live_members(i).size:
                continue
            cands = [j for j, fk in enumerate(self.fires)
                     if self.fire_swarms[j] and not fk.out
                     and merge_condition(fk.area, self.fires_remaining, len(self.fire_swarms[j]),
                                         prm.delta_a_m2, prm.delta_f, prm.delta_s)]
            if cands:
                j = max(cands, key=lambda jj: self.fires[jj].area)
                self._join(i, j, np.nan)

    def _search(self, obs: Observation, cmd: Commands) -> None:
        """All searching swarms at once: replan where needed, then local attraction."""
        prm = self.prm
        searching = (self.swarm_fire[self.swarm_of] < 0) & self.alive
        if not searching.any():
            return
        gap = obs.p - self.wp
        dist = np.sqrt(gap[:, 0] ** 2 + gap[:, 1] ** 2)              # NaN where no waypoint yet
        need = searching & ~(dist >= prm.waypoint_tolerance_m)        # reached, or NaN
        if prm.member_waypoints == "per_member":
            self._replan_members(need, obs)
        elif prm.member_waypoints == "leader":
            self._replan_leader(need, obs)
        else:
            replan = (np.logical_or.reduceat(need, self._starts) | self.replan) & (self.swarm_fire < 0)
            replan &= np.logical_or.reduceat(searching, self._starts)
            for i in np.flatnonzero(replan):
                self._new_waypoints(i, self.live_members(i), obs)
        # Local attraction: a member outside the swarm boundary (eq 4) is pulled to the centre.
        live = self.alive[:, None]
        counts = np.add.reduceat(self.alive.astype(float), self._starts)
        sums = np.add.reduceat(np.where(live, obs.p, 0.0), self._starts, axis=0)
        centre = (sums / np.maximum(counts, 1.0)[:, None])[self.swarm_of]     # eq 3
        off = obs.p - centre
        outside = np.sqrt(off[:, 0] ** 2 + off[:, 1] ** 2) >= prm.swarm_radius_m
        p_ref = np.where(outside[:, None], centre, self.wp)
        cmd.p_ref[searching] = p_ref[searching]
        flying = np.logical_or.reduceat(searching, self._starts) & ~np.isnan(self.repel_phi)
        self.repel_n[flying, 2] += prm.dt          # a tick of a repulsion leg

    def _search_heading(self, i: int, live: np.ndarray, obs: Observation):
        """Eqs 14-16 on the swarm's current information: (k*, phi, phi0, explore?)."""
        prm = self.prm
        T_s = float(obs.T[live].max())
        k_star = live[max_information_member(obs.dTdt[live])]            # eq 14
        phi = heading_of(obs.v[k_star], self.rng.uniform(-np.pi, np.pi))
        repel = not np.isnan(self.repel_phi[i])
        if repel:
            phi = float(self.repel_phi[i])
        phi0 = cone_half_angle(max(T_s, 0.0), prm.k_phi, prm.k_e)       # eq 16
        return k_star, phi, phi0, T_s < prm.xi_k or repel

    def _legs(self, explore: bool, size: int) -> tuple[np.ndarray, float]:
        """Eq 17's l and L_s: Levy in exploration, Brownian (signed or |N|) in exploitation."""
        prm = self.prm
        if explore:
            return levy_legs(self.rng, prm.levy_mu, prm.levy_max_leg, size), prm.levy_step_m
        return (brownian_legs(self.rng, size, absolute=prm.brownian_leg == "abs"),
                prm.brownian_step_m)

    def _replan_members(self, need: np.ndarray, obs: Observation) -> None:
        """Members free inside the swarm: each searching member that reached its own waypoint
        draws a new one (Sec. III-A: "only after reaching the current waypoint, a new waypoint is
        generated"); a swarm-wide event (start, fire out, repulsion) replans every member."""
        for i in range(len(self.members)):
            if self.swarm_fire[i] >= 0:
                continue
            live = self.live_members(i)
            if not live.size:
                continue
            if self.replan[i]:
                self.wp[live] = np.nan
                due = live
            else:
                due = live[need[live]]
            if due.size:
                self._member_waypoints(i, live, due, obs)

    def _member_waypoints(self, i: int, live: np.ndarray, due: np.ndarray,
                          obs: Observation) -> None:
        """Eq 17 for each member in ``due``, around the current k*, one heading and one leg each,
        kept within the swarm boundary about the swarm's projected centre (local attraction)."""
        prm = self.prm
        k_star, phi, phi0, explore = self._search_heading(i, live, obs)
        for k in due:
            psi = search_angles(self.rng, phi, phi0, 1)                   # eq 15
            legs, step = self._legs(explore, 1)
            w = reflect_into_area(search_waypoints(obs.p[k_star], step, legs, psi),   # eq 17
                                  prm.width_m, prm.height_m)[0]
            others = live[(live != k) & np.isfinite(self.wp[live, 0])]
            w = keep_in_projected_boundary(w, self.wp[others], prm.swarm_radius_m)
            self.wp[k] = reflect_into_area(w[None, :], prm.width_m, prm.height_m)[0]
        self.replan[i] = False

    def _replan_leader(self, need: np.ndarray, obs: Observation) -> None:
        """``member_waypoints = "leader"``: the swarm flies k*'s leg, its members free around it.

        The swarm replans (eqs 14-17, ``_new_waypoints``) on a swarm-wide event (take-off, fire
        out, repulsion), when its leader is lost, or when the leader (the member that was k* at
        the last swarm replan) reaches ITS waypoint, the swarm's destination: "The information
        structure is used by the swarm to push the swarm center towards the desired direction"
        and "only after reaching the current waypoint, a new waypoint is generated".  Until then
        every other member that reaches its own waypoint draws a new one
        (``_free_member_waypoints``): "The swarm members are free to move independently within the
        swarm boundary"."""
        for i in range(len(self.members)):
            if self.swarm_fire[i] >= 0:
                continue
            live = self.live_members(i)
            if not live.size:
                continue
            lead = self.leader[i]
            if self.replan[i] or lead < 0 or not self.alive[lead] or need[lead]:
                self.leader[i] = self._new_waypoints(i, live, obs)
                self.dest[i] = self.wp[self.leader[i]]
                continue
            due = live[need[live]]
            if due.size:
                self._free_member_waypoints(i, live, due, obs)

    def _free_member_waypoints(self, i: int, live: np.ndarray, due: np.ndarray,
                               obs: Observation) -> None:
        """A member's own replan under ``member_waypoints = "leader"``: eqs 14-16 on the swarm's
        information now (T_s, k*, phi, explore: what the swarm knows when the member arrives),
        then for each member due its own Psi (eq 15) and leg (eq 17) from the current k*'s
        position, kept within 0.9 r_s of the swarm's current destination (local attraction, as
        ``_new_waypoints`` keeps every member about k*'s waypoint)."""
        prm = self.prm
        k_star, phi, phi0, explore = self._search_heading(i, live, obs)
        for k in due:
            psi = search_angles(self.rng, phi, phi0, 1)                   # eq 15
            legs, step = self._legs(explore, 1)
            w = reflect_into_area(search_waypoints(obs.p[k_star], step, legs, psi),   # eq 17
                                  prm.width_m, prm.height_m)
            w = attract_waypoints(w, self.dest[i], prm.swarm_radius_m)     # local attraction
            self.wp[k] = reflect_into_area(w, prm.width_m, prm.height_m)[0]

    def _new_waypoints(self, i: int, live: np.ndarray, obs: Observation) -> int:
        """The first reading (``member_waypoints = "swarm"``): every member's waypoint at once,
        clipped to 0.9 r_s of k*'s, which drives the swarm.  Returns k*."""
        prm = self.prm
        k_star, phi, phi0, explore = self._search_heading(i, live, obs)
        psi = search_angles(self.rng, phi, phi0, live.size)               # eq 15
        legs, step = self._legs(explore, live.size)   # Levy (exploration) / Brownian (exploitation)
        wp = reflect_into_area(search_waypoints(obs.p[k_star], step, legs, psi),   # eq 17
                               prm.width_m, prm.height_m)
        anchor = wp[int(np.flatnonzero(live == k_star)[0])]
        wp = attract_waypoints(wp, anchor, prm.swarm_radius_m)          # local attraction
        self.wp[live] = reflect_into_area(wp, prm.width_m, prm.height_m)
        self.replan[i] = False
        return int(k_star)

    # -- divide-and-conquer mitigation (eqs 18-21) -----------------------------------------------
    def _assign_sectors(self, j: int) -> None:
        """Equal-area sectors for the current quenchers, in the cyclic order of their angles."""
        fk = self.fires[j]
        q = fk.quenchers
        if not q:
            return
        order = sorted(q, key=lambda k: self.theta[k] % (2 * np.pi))
        bounds = sector_bounds_parametric(len(q))
        for m, k in enumerate(order):
            self.sector[k] = m
            lo, hi = bounds[m], bounds[m + 1]
            th = self.theta[k] % (2 * np.pi)
            self.theta[k] = th
            self.theta_r[k] = min(max(th, lo), hi)     # reference moves into the new sector

    def _mitigate(self, j: int, obs: Observation, cmd: Commands) -> None:
        prm = self.prm
        fk = self.fires[j]
        if not fk.known:
            return
        group = np.concatenate([self.live_members(i) for i in self.fire_swarms[j]])
        appr = group[self.role[group] == APPROACH]
        if appr.size:
            tgt, d, t = approach_targets(obs.p[appr], fk)
            cmd.p_ref[appr] = tgt
            arrived = (np.abs(d) <= prm.spray_range_m) & (obs.P[appr, j] > prm.gamma)
            if arrived.any():
                for k, tk in zip(appr[arrived], t[arrived]):
                    self.role[k] = QUENCH
                    self.theta[k] = tk
                    self.mu[k] = 1.0
                    fk.quenchers.append(int(k))
                self._assign_sectors(j)
        q = np.asarray(fk.quenchers, dtype=int)
        if not q.size:
            return
        bounds = sector_bounds_parametric(q.size)
        lo, hi = bounds[self.sector[q]], bounds[self.sector[q] + 1]
        omega = nominal_angular_velocity(prm.quench_speed_mps, fk.a, fk.b)
        self.mu[q] = to_and_fro(self.theta_r[q], self.mu[q], lo, hi, prm.delta_theta)   # eq 20
        th, th_r, th_dot = angular_step(self.theta[q], self.theta_r[q], self.mu[q], omega,
                                        prm.k_m, prm.dt)                               # eq 19
        self.theta[q], self.theta_r[q] = th, th_r
        p_ref, v_ff = front_waypoint(fk.centre, fk.a, fk.b, th, th_dot, fk.theta)                 # eq 21
        cmd.p_ref[q] = p_ref
        cmd.v_ff[q] = v_ff
        cmd.spray[q] = True
