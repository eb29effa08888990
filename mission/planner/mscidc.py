"""MSCIDC, Algorithm 1: multi-swarm cooperative information-driven search and divide-and-conquer
mitigation, with global regulative merging and repulsion.

Information structure: a swarm decides from its own members' sensing only (Y_si of Sec. III-A),
except for the global inter-swarm cooperation of merging and repulsion, which knows which fires are
under mitigation, by how many swarms, and their areas.  The number of fires n_f is assumed known
(the paper's assumption behind F_r in eq 22).

``mscidc_tick`` is one planner period, Algorithm 1's steps in order (compiled, each step a
function below built from the equation modules); ``MSCIDCPlanner`` the planner object around it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner import common as c  # noqa: E402
from mission.planner import resources as res  # noqa: E402
from mission.planner.common import APPROACH, SEARCH  # noqa: E402
from mission.planner.merging import (begin_repulsion, end_repulsion_legs,  # noqa: E402
                                     fires_remaining, global_recruitment, join, may_merge)
from mission.planner.mitigation import (angular_step, nominal_angular_velocity,  # noqa: E402
                                        to_and_fro)
from mission.planner.params import PlannerParams, tick_params  # noqa: E402
from mission.planner.search import (LEADER, PER_MEMBER, free_member_waypoints,  # noqa: E402
                                    member_waypoints, swarm_waypoints)
from mission.planner.sectors import assign_sectors, sector_bounds  # noqa: E402
from mission.planner.swarm import live_members, swarm_centre, swarm_commands, swarms  # noqa: E402
from vehicle_sim.seam import Commands, Observation  # noqa: E402

__all__ = ["mscidc_tick", "MSCIDCPlanner"]


# Every piece below takes the arrays it reads, not the records, and the tick reads the records'
# fields once: with reference counting a record handed to a piece cost one atomic increment and
# decrement per array in it at every call, per fire, swarm or member (docs/performance.md,
# session 8); the tick is compiled without it (_nrt=False), and fewer values per call also type
# and compile faster.  The resource policy's hooks keep the records: they run only with
# [resource_policy], inside its branch.

# -- fires: knowledge, out -------------------------------------------------------------------------
@njit(cache=True, _nrt=False)
def _drop_lost_vehicles(quen, nq, alive, theta, theta_r, sector, keys, order):
    """A lost vehicle leaves its sector: the front is re-divided among the quenchers left."""
    for j in range(nq.shape[0]):
        if c.drop_lost(j, quen, nq, alive):
            assign_sectors(j, quen, nq, theta, theta_r, sector, keys, order)


@njit(cache=True, inline="always")
def _swarms_see(j, fsw, nfs, bounds, alive, P, gamma, live):
    """Some live member of the swarms on fire j sees it (P > gamma)."""
    sees = False
    for s in range(nfs[j]):
        nl = live_members(bounds, alive, fsw[j, s], live)
        for m in range(nl):
            if P[live[m], j] > gamma:
                sees = True
    return sees


@njit(cache=True, inline="always")
def _front_reached_unseen(j, fsw, nfs, known, bounds, alive, role, p, tp, live):
    """Every quencher may have been away when the fire went out: an approacher of its swarms
    within spray range of the known front that sees nothing finds it out."""
    prof = c.profile(j, known)
    if not np.isfinite(prof[2]):
        return False
    for s in range(nfs[j]):
        nl = live_members(bounds, alive, fsw[j, s], live)
        for m in range(nl):
            k = live[m]
            if role[k] == APPROACH and c.within_spray_of_front(p[k, 0], p[k, 1], prof,
                                                               tp.spray_range_m):
                return True
    return False


@njit(cache=True, inline="always")
def _fire_out(j, out, nfs, nq, fsw, fire, replan, bounds, role, fire_of):
    """Fire j is out: its swarms search again, from new waypoints."""
    out[j] = True
    for s in range(nfs[j]):
        i = fsw[j, s]
        fire[i] = -1
        replan[i] = True
        for k in range(bounds[i], bounds[i + 1]):
            role[k] = SEARCH
            fire_of[k] = -1
    nfs[j] = 0
    nq[j] = 0


@njit(cache=True, _nrt=False)
def _update_fire_knowledge(out, nfs, nq, fsw, known,            # Fires
                           fire, replan, bounds,                 # Swarms
                           alive, role, fire_of,                 # Vehicles
                           p, P, shown,                          # Seen
                           tp, policy_on, live):
    """Fire knowledge through the swarms on each fire; nobody on the front sees it: out."""
    for j in range(out.shape[0]):
        if out[j] or nfs[j] == 0:
            continue
        if _swarms_see(j, fsw, nfs, bounds, alive, P, tp.gamma, live):
            c.fire_update(j, known, shown)
        elif nq[j] > 0 or (policy_on and _front_reached_unseen(j, fsw, nfs, known, bounds,
                                                                alive, role, p, tp, live)):
            _fire_out(j, out, nfs, nq, fsw, fire, replan, bounds, role, fire_of)


# -- encounters: detection, merging, repulsion ------------------------------------------------------
@njit(cache=True, inline="always")
def _senses_a_fire(i, fire, bounds, alive, out, P, gamma0):
    """Swarm i searches and a live member senses a burning fire (P > gamma0)."""
    if fire[i] >= 0:
        return False
    for k in range(bounds[i], bounds[i + 1]):
        if alive[k]:
            for j in range(out.shape[0]):
                if not out[j] and P[k, j] > gamma0:
                    return True
    return False


@njit(cache=True, inline="always")
def _encounter(live, nl, repelling, out, nfs, a, b, P, f_r, tp):
    """A searching swarm (live members ``live[:nl]``, on a repulsion leg if ``repelling``) meets
    the fires it senses, in fire order: it takes up a fire nobody mitigates when a member
    detects it (P > gamma); it joins one another swarm mitigates when eq 22 holds, else it is
    repelled (once per leg).  Returns (fire to join or -1, nobody mitigates it, repelled first)."""
    repel = False
    for j in range(out.shape[0]):
        if out[j]:
            continue
        pmax = P[live[0], j]
        for m in range(1, nl):
            pmax = max(pmax, P[live[m], j])
        if nfs[j] == 0:
            if pmax > tp.gamma:                                    # a member detects fire j
                return j, True, repel
        elif pmax > tp.gamma0:                                     # another swarm mitigates it
            if may_merge(j, a, b, nfs, f_r, tp):                   # eq 22
                return j, False, repel
            if tp.repulsion and not (repelling or repel):
                repel = True
    return -1, False, repel


@njit(cache=True, _nrt=False)
def _encounters(t, fire, bounds, replan, repel_phi, repel_n,                 # Swarms
                out, nfs, fsw, detected_at, known,                            # Fires
                alive, role, fire_of,                                         # Vehicles
                v, dTdt, P, shown,                                            # Seen
                f_r, rng, tp, live):
    """Each searching swarm that senses a burning fire meets it (``_encounter``), in swarm
    order (an encounter changes only the swarm's own phase, so each swarm's sensing is the same
    whether it is read before or during the loop)."""
    for i in range(fire.shape[0]):
        if not _senses_a_fire(i, fire, bounds, alive, out, P, tp.gamma0):
            continue
        nl = live_members(bounds, alive, i, live)
        if nl == 0:
            continue
        j, new, repel = _encounter(live, nl, not np.isnan(repel_phi[i]), out, nfs, known[1],
                                   known[2], P, f_r, tp)
        if repel:
            begin_repulsion(i, live, nl, v, dTdt, rng, repel_phi, replan, repel_n)
        if j >= 0:
            if new:
                c.fire_update(j, known, shown)
            join(i, j, t, nfs, fsw, detected_at, fire, repel_phi, bounds, role, fire_of)


# -- search (eqs 3-4, 14-17) -------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _replan_leader(i, live, nl, due, replan, repel_phi, dest, leader, alive, wp, p, v, T, dTdt,
                   rng, tp, draws):
    """"leader": the swarm replans (k*'s leg) when its leader reaches the destination (or is
    lost); in between every member that reaches its own waypoint replans around it."""
    tol = tp.waypoint_tolerance_m
    lead = leader[i]
    swarm_due = replan[i] or lead < 0
    if not swarm_due:
        swarm_due = not alive[lead] or c.reached(p, wp, lead, tol)
    if swarm_due:
        ks = swarm_waypoints(i, live, nl, repel_phi, replan, p, v, T, dTdt, wp, rng, tp, draws)
        leader[i] = live[ks]
        dest[i, 0] = wp[live[ks], 0]
        dest[i, 1] = wp[live[ks], 1]
        return
    nd = 0
    for m in range(nl):
        if c.reached(p, wp, live[m], tol):
            due[nd] = live[m]
            nd += 1
    if nd > 0:
        free_member_waypoints(live, nl, due[:nd], repel_phi[i], dest[i, 0], dest[i, 1], p, v,
                              T, dTdt, wp, rng, tp)


@njit(cache=True, inline="always")
def _replan_members(i, live, nl, due, replan, repel_phi, wp, p, v, T, dTdt, rng, tp):
    """"per_member": every member replans on reaching its own waypoint (all of them after a
    swarm-wide event)."""
    swarm_due = replan[i]
    nd = 0
    for m in range(nl):
        k = live[m]
        if swarm_due:
            wp[k, 0] = np.nan
            wp[k, 1] = np.nan
            due[nd] = k
            nd += 1
        elif c.reached(p, wp, k, tp.waypoint_tolerance_m):
            due[nd] = k
            nd += 1
    if nd > 0:
        member_waypoints(i, live, nl, due[:nd], repel_phi, replan, p, v, T, dTdt, wp, rng, tp)


@njit(cache=True, _nrt=False)
def _search(fire, bounds, replan, repel_phi, dest, leader, repel_n,          # Swarms
            alive, wp,                                                        # Vehicles
            p, v, T, dTdt,                                                    # Seen
            rng, tp, live, due, draws, p_ref):
    """Every searching swarm with a live member replans where a waypoint is reached (or missing),
    then flies eq 4; a tick on a repulsion leg is counted."""
    for i in range(fire.shape[0]):
        if fire[i] >= 0:
            continue
        nl = live_members(bounds, alive, i, live)
        if nl == 0:
            continue
        need = replan[i]
        for m in range(nl):
            if c.reached(p, wp, live[m], tp.waypoint_tolerance_m):
                need = True
        if tp.member_waypoints == LEADER:
            _replan_leader(i, live, nl, due, replan, repel_phi, dest, leader, alive, wp, p, v,
                           T, dTdt, rng, tp, draws)
        elif tp.member_waypoints == PER_MEMBER:
            _replan_members(i, live, nl, due, replan, repel_phi, wp, p, v, T, dTdt, rng, tp)
        elif need:                                    # "swarm": everyone when anyone arrives
            swarm_waypoints(i, live, nl, repel_phi, replan, p, v, T, dTdt, wp, rng, tp, draws)
        swarm_commands(bounds, i, alive, p, wp, tp.swarm_radius_m, p_ref)
        if not np.isnan(repel_phi[i]):
            repel_n[i, 2] += tp.dt


# -- divide-and-conquer mitigation (eqs 18-21) -------------------------------------------------------
@njit(cache=True, inline="always")
def _arrivals(j, fsw, nfs, quen, nq, prof, bounds, alive, role, theta, theta_r, sector, mu, p, P,
              tp, live, keys, order, p_ref):
    """The approachers of fire j's swarms fly to its front (``prof``: its profile); arrivals
    re-divide it (eq 18)."""
    arrived = False
    for s in range(nfs[j]):
        nl = live_members(bounds, alive, fsw[j, s], live)
        for m in range(nl):
            k = live[m]
            if role[k] == APPROACH:
                at, tk = c.approach(k, j, p, P, prof, tp, p_ref)
                if at:
                    c.become_quencher(k, j, tk, role, theta, quen, nq)
                    mu[k] = 1.0
                    arrived = True
    if arrived:
        assign_sectors(j, quen, nq, theta, theta_r, sector, keys, order)


@njit(cache=True, inline="always")
def _quench(j, quen, nq, prof, sector, mu, theta, theta_r, tp, p_ref, v_ff, spray):
    """Fire j's quenchers sweep their sectors to and fro (eqs 19-20) on eq 21's waypoints."""
    n = nq[j]
    omega = nominal_angular_velocity(tp.quench_speed_mps, prof[2], prof[3])
    for m in range(n):
        k = quen[j, m]
        lo, hi = sector_bounds(sector[k], n)
        mu[k] = to_and_fro(theta_r[k], mu[k], lo, hi, tp.delta_theta)           # eq 20
        theta[k], theta_r[k], th_dot = angular_step(theta[k], theta_r[k], mu[k], omega,
                                                    tp.k_m, tp.dt)              # eq 19
        c.command_front(k, prof, theta[k], th_dot, p_ref, v_ff, spray)          # eq 21


@njit(cache=True, _nrt=False)
def _mitigate(nfs, fsw, quen, nq, known,                                    # Fires
              bounds, alive, role, theta, theta_r, sector, mu,              # Swarms, Vehicles
              p, P, tp, live, keys, order, p_ref, v_ff, spray):
    a = known[1]
    for j in range(a.shape[0]):
        if nfs[j] == 0 or not np.isfinite(a[j]):
            continue
        prof = c.profile(j, known)
        _arrivals(j, fsw, nfs, quen, nq, prof, bounds, alive, role, theta, theta_r, sector, mu,
                  p, P, tp, live, keys, order, p_ref)
        if nq[j] > 0:
            _quench(j, quen, nq, prof, sector, mu, theta, theta_r, tp, p_ref, v_ff, spray)


# -- the resource policy's hooks (records: they run only in the policy's branch) --------------------
@njit(cache=True, _nrt=False)
def _resource_events(pol, pp, S, V, F, obs, back):
    """The policy's departures and returns: a UAV back rejoins its swarm's task (it approaches
    the swarm's fire while that burns, else searches from a new waypoint)."""
    nb = res.policy_events(pol, pp, obs, V.alive, back)
    role, fire_of, wp = V.role, V.fire_of, V.wp
    for m in range(nb):
        k = back[m]
        j = S.fire[S.of[k]]
        if j >= 0 and not F.out[j]:
            role[k] = APPROACH
            fire_of[k] = j
        else:
            role[k] = SEARCH
            fire_of[k] = -1
        wp[k, 0] = np.nan
        wp[k, 1] = np.nan


@njit(cache=True, inline="always")
def _committed_present(j, pol, obs, S, V, F):
    """(members committed to fire j: present, away refilling or swapping included; members on
    its front) of the swarms on fire j."""
    fsw, bounds, errand, seen_alive, alive = F.fsw, S.bounds, pol.errand, obs.alive, V.alive
    committed = 0
    on_front = 0
    for s in range(F.nfs[j]):
        i = fsw[j, s]
        for k in range(bounds[i], bounds[i + 1]):
            e = errand[k]
            if seen_alive[k] and (e == res.ON_DUTY or e == res.WATER or e == res.BATTERY):
                committed += 1
            if alive[k]:
                on_front += 1
    return committed, on_front


@njit(cache=True, inline="always")
def _nearest_searching_swarm(x, y, S, V, obs, live):
    """The searching swarm with a live member whose centre (eq 3) is nearest (x, y), or -1."""
    fire, alive, p, bounds = S.fire, V.alive, obs.p, S.bounds
    best = -1
    d_best = np.inf
    for i in range(fire.shape[0]):
        if fire[i] >= 0 or live_members(bounds, alive, i, live) == 0:
            continue
        cx, cy = swarm_centre(bounds, i, alive, p)
        d = math.hypot(cx - x, cy - y)
        if best < 0 or d < d_best:
            best = i
            d_best = d
    return best


@njit(cache=True, _nrt=False)
def _call_in(pol, pp, S, V, F, obs, tp, live):
    """A fire whose members on the front fell below call_in_below_frac of those committed calls
    in the nearest searching swarm (one per fire per period) while N_qs < delta_s."""
    out, nfs, a, centre = F.out, F.nfs, F.a, F.centre
    for j in range(a.shape[0]):
        if out[j] or nfs[j] == 0 or not np.isfinite(a[j]) or nfs[j] >= tp.delta_s:
            continue
        committed, on_front = _committed_present(j, pol, obs, S, V, F)
        if committed == 0 or on_front >= pp.call_in_frac * committed:
            continue
        i = _nearest_searching_swarm(centre[j, 0], centre[j, 1], S, V, obs, live)
        if i >= 0:
            join(i, j, obs.t, F.nfs, F.fsw, F.detected_at, S.fire, S.repel_phi, S.bounds,
                 V.role, V.fire_of)


# -- Algorithm 1, one planner period -------------------------------------------------------------------
@njit(cache=True, _nrt=False)
def mscidc_tick(V, S, F, obs, rng, tp, pol, pp, p_ref, v_ff, spray):
    """One planner period of MSCIDC, Algorithm 1's steps in order, writing the commands into
    p_ref, v_ff, spray; ``pol``, ``pp``: the resource policy's state and parameters (``pp.on``
    false without [resource_policy]).  Compiled without reference counting (``_nrt=False``: it
    and every piece it inlines allocate nothing, ``V.work`` holds their work arrays), so reading
    a record's field or handing an array to a piece costs no atomic operation; the records'
    fields are still read here, once, and each piece takes the arrays it reads
    (docs/performance.md, session 8)."""
    role, fire_of, wp, theta, theta_r, mu, sector, alive, _, W = V
    bounds, _, fire, replan, repel_phi, dest, leader, repel_n = S
    out, nfs, nq, fsw, quen, detected_at = F.out, F.nfs, F.nq, F.fsw, F.quen, F.detected_at
    p, v, T, dTdt, P = obs.p, obs.v, obs.T, obs.dTdt, obs.P
    known = (F.centre, F.a, F.b, F.theta)                   # the fires' profiles as known ...
    shown = (obs.fire_centre, obs.fire_a, obs.fire_b, obs.fire_theta)   # ... and as reported
    live, due, order = W.index[0], W.index[1], W.index[2]
    keys, draws = W.real[0], W.real[1:5]
    c.begin_tick(alive, obs.alive, p, p_ref, v_ff, spray)
    if pp.on:
        _resource_events(pol, pp, S, V, F, obs, live)
    _drop_lost_vehicles(quen, nq, alive, theta, theta_r, sector, keys, order)
    _update_fire_knowledge(out, nfs, nq, fsw, known, fire, replan, bounds, alive, role, fire_of,
                           p, P, shown, tp, pp.on, live)
    end_repulsion_legs(repel_phi, fire, bounds, leader, repel_n, alive, p, wp, live, tp)
    f_r = fires_remaining(out)                                    # F_r of eq 22
    _encounters(obs.t, fire, bounds, replan, repel_phi, repel_n, out, nfs, fsw, detected_at,
                known, alive, role, fire_of, v, dTdt, P, shown, f_r, rng, tp, live)
    if f_r < tp.delta_f:
        global_recruitment(fire, bounds, repel_phi, alive, role, fire_of, out, nfs, fsw,
                           detected_at, known, f_r, tp, live)
    if pp.on:
        _call_in(pol, pp, S, V, F, obs, tp, live)
    _search(fire, bounds, replan, repel_phi, dest, leader, repel_n, alive, wp, p, v, T, dTdt,
            rng, tp, live, due, draws, p_ref)
    _mitigate(nfs, fsw, quen, nq, known, bounds, alive, role, theta, theta_r, sector, mu, p, P,
              tp, live, keys, order, p_ref, v_ff, spray)
    if pp.on:
        res.policy_command(pol, p_ref, v_ff, spray)


class MSCIDCPlanner:
    """MSCIDC as a planner (``step(Observation) -> Commands``): the swarms of ``swarm_sizes``,
    their state in ``common``'s and ``swarm``'s records."""

    method = "MSCIDC"
    compiled_loop = "mscidc"

    def __init__(self, params: PlannerParams, swarm_sizes: list[int], rng: np.random.Generator):
        self.prm = params
        self.tp = tick_params(params)
        self.rng = rng
        self.swarm_sizes = list(swarm_sizes)
        n = self.n = sum(swarm_sizes)
        self.V = c.vehicles(n)
        self.S = swarms(self.swarm_sizes)
        self.F = c.fires(params.n_fires, n, len(swarm_sizes))
        self.pp = res.policy_params(params.resources)
        self.pol = res.policy_state(n)

    def step(self, obs: Observation) -> Commands:
        cmd = c.commands(obs.n)
        mscidc_tick(self.V, self.S, self.F, c.seen(obs), self.rng, self.tp, self.pol, self.pp,
                    cmd.p_ref, cmd.v_ff, cmd.spray)
        return cmd

    @property
    def role(self) -> np.ndarray:
        return self.V.role

    @property
    def swarm_of(self) -> np.ndarray:
        return self.S.of

    @property
    def fires_remaining(self) -> int:
        return int(np.sum(~self.F.out))

    @property
    def repulsion_counts(self) -> tuple[int, int, float]:
        """(repulsions begun, repulsion legs flown to their waypoint, swarm-seconds repelled)."""
        n = self.S.repel_n
        return int(n[:, 0].sum()), int(n[:, 1].sum()), float(n[:, 2].sum())

    def phase_counts(self) -> tuple[int, int]:
        """(swarms searching S_s, swarms mitigating S_q), swarms with a live member only."""
        live = np.logical_or.reduceat(self.V.alive, self.S.bounds[:-1])
        q = int(np.sum(live & (self.S.fire >= 0)))
        return int(live.sum()) - q, q
