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
                                     fires_remaining, global_recruitment, join, leg_over,
                                     may_merge)
from mission.planner.mitigation import (angular_step, nominal_angular_velocity,  # noqa: E402
                                        to_and_fro)
from mission.planner.params import PlannerParams, tick_params  # noqa: E402
from mission.planner.search import (LEADER, PER_MEMBER, member_waypoints,  # noqa: E402
                                    swarm_waypoints)
from mission.planner.sectors import assign_sectors, sector_bounds  # noqa: E402
from mission.planner.swarm import live_members, swarm_centre, swarm_commands, swarms  # noqa: E402
from vehicle_sim.seam import Commands, Observation  # noqa: E402

__all__ = ["mscidc_tick", "MSCIDCPlanner"]


# The pieces take the arrays they read (common's docstring); the resource policy's hooks keep the
# records: they run only with [resource_policy], inside its branch.

# -- fires: knowledge, out -------------------------------------------------------------------------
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
def _update_fires(out, nfs, nq, fsw, quen, known,                          # Fires
                  fire, replan, bounds,                                      # Swarms
                  alive, role, fire_of, theta, theta_r, sector,              # Vehicles
                  p, P, shown,                                               # Seen
                  tp, policy_on, keys, order):
    """A lost quencher leaves its sector (the front re-divided among those left, eq 18); fire
    knowledge through the swarms on each fire; nobody on it sees it: out."""
    for j in range(out.shape[0]):
        if c.drop_lost(j, quen, nq, alive):
            assign_sectors(j, quen, nq, theta, theta_r, sector, keys, order)
        if out[j] or nfs[j] == 0:
            continue
        if c.fire_news(j, nq, known, shown, fire_of, alive, role, p, P, tp, policy_on):
            _fire_out(j, out, nfs, nq, fsw, fire, replan, bounds, role, fire_of)


# -- encounters: detection, merging, repulsion ------------------------------------------------------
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
    """Each searching swarm meets the burning fires it senses (``_encounter``; gamma0 < gamma:
    a fire no member senses with P > gamma0 changes nothing), in swarm order (an encounter changes
    only the swarm's own phase, so each swarm's sensing is the same whether it is read before or
    during the loop)."""
    for i in range(fire.shape[0]):
        if fire[i] >= 0:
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
def _replan_members(i, live, nl, due, replan, repel_phi, cx, cy, wp, p, v, T, dTdt, rng, tp):
    """Every member of swarm i that reaches its own waypoint replans (all of them after a
    swarm-wide event), kept about (cx, cy), or in the projected boundary when cx is NaN."""
    nd = 0
    for m in range(nl):
        k = live[m]
        if replan[i]:
            wp[k] = np.nan
        if c.reached(p, wp, k, tp.waypoint_tolerance_m):        # a NaN waypoint is reached
            due[nd] = k
            nd += 1
    if nd > 0:
        member_waypoints(live, nl, due[:nd], repel_phi[i], cx, cy, p, v, T, dTdt, wp, rng, tp)
    replan[i] = False


@njit(cache=True, _nrt=False)
def _search(fire, bounds, replan, repel_phi, dest, leader, repel_n,          # Swarms
            alive, wp,                                                        # Vehicles
            p, v, T, dTdt,                                                    # Seen
            rng, tp, live, due, draws, p_ref):
    """Every searching swarm with a live member replans where a waypoint is reached (or missing),
    then flies eq 4; a tick on a repulsion leg is counted.  "per_member": each member on its own;
    "swarm": everyone when the swarm's leg is over (a member arrived); "leader": the swarm's leg
    (k*'s) when its leader reaches the destination (or is lost), in between every member that
    reaches its own waypoint about the destination."""
    for i in range(fire.shape[0]):
        if fire[i] >= 0:
            continue
        nl = live_members(bounds, alive, i, live)
        if nl == 0:
            continue
        if tp.member_waypoints == PER_MEMBER:
            _replan_members(i, live, nl, due, replan, repel_phi, np.nan, np.nan, wp, p, v, T,
                            dTdt, rng, tp)
        elif replan[i] or leg_over(leader[i], live, nl, p, wp, alive, tp)[0]:
            ks = swarm_waypoints(i, live, nl, repel_phi, replan, p, v, T, dTdt, wp, rng, tp, draws)
            leader[i] = live[ks]                            # "leader": k*, whose waypoint is
            dest[i, 0] = wp[live[ks], 0]                    # the swarm's destination
            dest[i, 1] = wp[live[ks], 1]
        elif tp.member_waypoints == LEADER:
            _replan_members(i, live, nl, due, replan, repel_phi, dest[i, 0], dest[i, 1], wp, p,
                            v, T, dTdt, rng, tp)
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
            if role[k] == APPROACH and c.approach(k, j, p, P, prof, tp, p_ref, role, theta,
                                                  quen, nq):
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
        c.back_on_duty(k, j if j >= 0 and not F.out[j] else -1, role, fire_of, wp)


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
    false without [resource_policy]).  Compiled without reference counting (common's docstring):
    the records' fields are read here, once, and each step takes the arrays it reads."""
    role, fire_of, wp, theta, theta_r, mu, sector, alive, _, W = V
    bounds, _, fire, replan, repel_phi, dest, leader, repel_n = S
    out, nfs, nq, fsw, quen, detected_at = F.out, F.nfs, F.nq, F.fsw, F.quen, F.detected_at
    p, v, T, dTdt, P = obs.p, obs.v, obs.T, obs.dTdt, obs.P
    known = (F.centre, F.a, F.b, F.theta)                   # the fires' profiles as known ...
    shown = (obs.fire_centre, obs.fire_a, obs.fire_b, obs.fire_theta)   # ... and as reported
    live, due, order = W.index[0], W.index[1], W.index[2:]
    keys, draws = W.real[0], W.real[1:]
    c.begin_tick(alive, obs.alive, p, p_ref, v_ff, spray)
    if pp.on:
        _resource_events(pol, pp, S, V, F, obs, live)
    _update_fires(out, nfs, nq, fsw, quen, known, fire, replan, bounds, alive, role, fire_of,
                  theta, theta_r, sector, p, P, shown, tp, pp.on, keys, order)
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
        n = sum(swarm_sizes)
        self.V = c.vehicles(n)
        self.S = swarms(list(swarm_sizes))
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
