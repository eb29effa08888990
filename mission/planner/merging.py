"""Global regulative merging (eq 22) and repulsion (Sec. III-C, Algorithm 1).

    merge:  (A_f > delta_A  or  F_r < delta_f)  and  N_qs < delta_s          (eq 22)

A searching swarm that senses a fire another swarm mitigates (gamma0 < P) joins it when eq 22
holds, else is repelled: it flies one leg away from it (k*'s heading turned by pi) before it
searches again.  (A swarm that comes within detection range, P > gamma, of such a fire without
the merge condition is repelled as well, so it never joins uninvited.)  Late in the mission
(F_r < delta_f) every searching swarm is recruited to the largest fire eq 22 admits.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.common import APPROACH, fire_area, heading_of, reached, to_waypoint  # noqa: E402
from mission.planner.search import LEADER, max_information_member  # noqa: E402
from mission.planner.swarm import live_members  # noqa: E402

__all__ = ["merge_condition", "repelled", "fires_remaining", "may_merge", "join", "begin_repulsion", "leg_over",
           "end_repulsion_legs", "global_recruitment"]


@njit(cache=True, inline="always")
def merge_condition(area_m2, fires_remaining, n_swarms_on_fire, delta_a, delta_f, delta_s):
    """Eq 22: (A_f > delta_A or F_r < delta_f) and N_qs < delta_s."""
    return (area_m2 > delta_a or fires_remaining < delta_f) and n_swarms_on_fire < delta_s


@njit(cache=True, inline="always")
def repelled(P, gamma0):
    """The band in which a swarm is repelled by a fire another swarm mitigates: gamma0 < P."""
    return gamma0 < P


@njit(cache=True, inline="always")
def fires_remaining(F):
    """F_r of eq 22: the fires not declared out."""
    out = F.out
    n = 0
    for j in range(out.shape[0]):
        if not out[j]:
            n += 1
    return n


@njit(cache=True, inline="always")
def may_merge(j, F, f_r, tp):
    """Eq 22 for fire j with the planner's knowledge of it."""
    return merge_condition(fire_area(j, F), f_r, F.nfs[j], tp.delta_a_m2, tp.delta_f,
                           tp.delta_s)


@njit(cache=True, inline="always")
def join(i, j, t, S, V, F):
    """Swarm i takes up fire j (detected at t if nobody had it yet): its members approach."""
    nfs, detected_at = F.nfs, F.detected_at
    if nfs[j] == 0 and np.isnan(detected_at[j]):
        detected_at[j] = t
    F.fsw[j, nfs[j]] = i
    nfs[j] += 1
    S.fire[i] = j
    role, fire_of, bounds = V.role, V.fire_of, S.bounds
    for k in range(bounds[i], bounds[i + 1]):
        role[k] = APPROACH
        fire_of[k] = j
    S.repel_phi[i] = np.nan


@njit(cache=True, inline="always")
def begin_repulsion(S, i, live, nl, obs, rng):
    """Swarm i turns away: the repulsion leg's heading is k*'s heading (eq 14's k*) plus pi,
    taken once and held until the leg's waypoint is reached."""
    k_star = live[max_information_member(live, nl, obs.dTdt)]
    phi = heading_of(obs.v[k_star, 0], obs.v[k_star, 1], rng.uniform(-math.pi, math.pi))
    S.repel_phi[i] = phi + math.pi
    S.replan[i] = True
    S.repel_n[i, 0] += 1.0


@njit(cache=True, inline="always")
def leg_over(S, i, live, nl, p, wp, alive, tp):
    """(swarm i's leg is over, by reaching its waypoint): any member reached its waypoint (or has
    none); with "leader" waypoints the leader reached the swarm's destination (or is lost)."""
    tol = tp.waypoint_tolerance_m
    if tp.member_waypoints != LEADER:
        over = False
        at = False
        for m in range(nl):
            d = to_waypoint(p, wp, live[m])
            over = over or not (d >= tol)
            at = at or d < tol
        return over, at
    lead = S.leader[i]
    if lead < 0 or not alive[lead]:
        return True, False
    return reached(p, wp, lead, tol), to_waypoint(p, wp, lead) < tol


@njit(cache=True, inline="always")
def end_repulsion_legs(S, V, obs, live, tp):
    """A repulsion ends where its leg does; a leg flown to its waypoint is counted."""
    repel_phi, fire, alive, bounds = S.repel_phi, S.fire, V.alive, S.bounds
    for i in range(fire.shape[0]):
        if np.isnan(repel_phi[i]) or fire[i] >= 0:
            continue
        nl = live_members(bounds, alive, i, live)
        if nl == 0:
            continue
        over, at = leg_over(S, i, live, nl, obs.p, V.wp, alive, tp)
        if over:
            repel_phi[i] = np.nan
            if at:
                S.repel_n[i, 1] += 1.0


@njit(cache=True, inline="always")
def global_recruitment(S, V, F, f_r, tp, live):
    """Late in the mission (F_r < delta_f) every searching swarm with a live member joins the
    largest fire under mitigation that eq 22 admits."""
    if f_r >= tp.delta_f:
        return
    fire, alive, nfs, out, bounds = S.fire, V.alive, F.nfs, F.out, S.bounds
    for i in range(fire.shape[0]):
        if fire[i] >= 0 or live_members(bounds, alive, i, live) == 0:
            continue
        best = -1
        for j in range(nfs.shape[0]):
            if nfs[j] > 0 and not out[j] and may_merge(j, F, f_r, tp):
                if best < 0 or fire_area(j, F) > fire_area(best, F):
                    best = j
        if best >= 0:
            join(i, best, np.nan, S, V, F)
