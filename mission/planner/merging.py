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

__all__ = ["merge_condition", "fires_remaining", "may_merge", "join", "begin_repulsion",
           "leg_over", "end_repulsion_legs", "largest_mergeable_fire", "global_recruitment"]


@njit(cache=True, inline="always")
def merge_condition(area_m2, fires_remaining, n_swarms_on_fire, delta_a, delta_f, delta_s):
    """Eq 22: (A_f > delta_A or F_r < delta_f) and N_qs < delta_s."""
    return (area_m2 > delta_a or fires_remaining < delta_f) and n_swarms_on_fire < delta_s


@njit(cache=True, inline="always")
def fires_remaining(out):
    """F_r of eq 22: the fires not declared out (Fires.out)."""
    return out.shape[0] - np.sum(out)


@njit(cache=True, inline="always")
def may_merge(j, a, b, nfs, f_r, tp):
    """Eq 22 for fire j with the planner's knowledge of it (Fires.a, b, nfs)."""
    return merge_condition(fire_area(a[j], b[j]), f_r, nfs[j], tp.delta_a_m2, tp.delta_f,
                           tp.delta_s)


@njit(cache=True, inline="always")
def join(i, j, t, nfs, fsw, detected_at, fire, repel_phi, bounds, role, fire_of):
    """Swarm i takes up fire j (detected at t if nobody had it yet): its members approach.
    Fires.nfs, fsw, detected_at; Swarms.fire, repel_phi, bounds; Vehicles.role, fire_of."""
    if nfs[j] == 0 and np.isnan(detected_at[j]):
        detected_at[j] = t
    fsw[j, nfs[j]] = i
    nfs[j] += 1
    fire[i] = j
    for k in range(bounds[i], bounds[i + 1]):
        role[k] = APPROACH
        fire_of[k] = j
    repel_phi[i] = np.nan


@njit(cache=True, inline="always")
def begin_repulsion(i, live, nl, v, dTdt, rng, repel_phi, replan, repel_n):
    """Swarm i turns away: the repulsion leg's heading is k*'s heading (eq 14's k*) plus pi,
    taken once and held until the leg's waypoint is reached."""
    k_star = live[max_information_member(live, nl, dTdt)]
    phi = heading_of(v[k_star, 0], v[k_star, 1], rng.uniform(-math.pi, math.pi))
    repel_phi[i] = phi + math.pi
    replan[i] = True
    repel_n[i, 0] += 1.0


@njit(cache=True, inline="always")
def leg_over(lead, live, nl, p, wp, alive, tp):
    """(a swarm's leg is over, by reaching its waypoint): any live member reached its waypoint
    (or has none); with "leader" waypoints the leader ``lead`` (Swarms.leader) reached the
    swarm's destination (or is lost)."""
    tol = tp.waypoint_tolerance_m
    if tp.member_waypoints != LEADER:
        over = False
        at = False
        for m in range(nl):
            d = to_waypoint(p, wp, live[m])
            over = over or not (d >= tol)
            at = at or d < tol
        return over, at
    if lead < 0 or not alive[lead]:
        return True, False
    return reached(p, wp, lead, tol), to_waypoint(p, wp, lead) < tol


@njit(cache=True, _nrt=False)
def end_repulsion_legs(repel_phi, fire, bounds, leader, repel_n, alive, p, wp, live, tp):
    """A repulsion ends where its leg does; a leg flown to its waypoint is counted."""
    for i in range(fire.shape[0]):
        if np.isnan(repel_phi[i]) or fire[i] >= 0:
            continue
        nl = live_members(bounds, alive, i, live)
        if nl == 0:
            continue
        over, at = leg_over(leader[i], live, nl, p, wp, alive, tp)
        if over:
            repel_phi[i] = np.nan
            if at:
                repel_n[i, 1] += 1.0


@njit(cache=True, inline="always")
def largest_mergeable_fire(a, b, nfs, out, f_r, tp):
    """The largest fire under mitigation that eq 22 admits, or -1."""
    best = -1
    for j in range(nfs.shape[0]):
        if nfs[j] > 0 and not out[j] and may_merge(j, a, b, nfs, f_r, tp):
            if best < 0 or fire_area(a[j], b[j]) > fire_area(a[best], b[best]):
                best = j
    return best


@njit(cache=True, _nrt=False)
def global_recruitment(fire, bounds, repel_phi, alive, role, fire_of,      # Swarms, Vehicles
                       out, nfs, fsw, detected_at, known,                   # Fires
                       f_r, tp, live):
    """Late in the mission (F_r < delta_f, the caller's test) every searching swarm with a live
    member joins the largest fire under mitigation that eq 22 admits."""
    a, b = known[1], known[2]
    for i in range(fire.shape[0]):
        if fire[i] >= 0 or live_members(bounds, alive, i, live) == 0:
            continue
        best = largest_mergeable_fire(a, b, nfs, out, f_r, tp)
        if best >= 0:
            join(i, best, np.nan, nfs, fsw, detected_at, fire, repel_phi, bounds, role, fire_of)
