"""Swarm model (eqs 3-4), local attraction and the area's mirror boundary.

A swarm is a contiguous block of vehicles (``Swarms.bounds``); its live members are those that
answer (and are on duty).  Sums run in member order, so a swarm's centre is the same number on
every link.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["Swarms", "swarms", "FILL", "reflect", "live_members", "swarm_centre",
           "swarm_commands", "attract", "keep_in_projected_boundary"]

# local attraction pulls a new waypoint back to FILL r_s of its anchor, so the swarm is intact
# (eq 4) when the members arrive
FILL = 0.9


class Swarms(NamedTuple):
    bounds: np.ndarray      # (S + 1,) swarm i is members bounds[i]..bounds[i+1]-1
    of: np.ndarray          # (n,) the vehicle's swarm
    fire: np.ndarray        # (S,) the fire the swarm mitigates, -1 searching
    replan: np.ndarray      # (S,) needs a new waypoint set
    repel_phi: np.ndarray   # (S,) heading of the repulsion leg flown, NaN for none
    dest: np.ndarray        # (S, 2) k*'s waypoint at the last swarm replan
    leader: np.ndarray      # (S,) that member, whose arrival replans a "leader" swarm
    repel_n: np.ndarray     # (S, 3) repulsions begun, legs flown to their waypoint, seconds


def swarms(sizes: list[int]) -> Swarms:
    n_s = len(sizes)
    return Swarms(np.cumsum([0] + list(sizes)).astype(np.int64),
                  np.repeat(np.arange(n_s), sizes).astype(np.int64),
                  np.full(n_s, -1, dtype=np.int64), np.ones(n_s, dtype=np.bool_),
                  np.full(n_s, np.nan), np.full((n_s, 2), np.nan),
                  np.full(n_s, -1, dtype=np.int64), np.zeros((n_s, 3)))


@njit(cache=True, inline="always")
def reflect(x, size):
    """Fold a coordinate back into [0, size] by mirror reflection at the boundary."""
    x = x % (2.0 * size)
    return 2.0 * size - x if x > size else x


@njit(cache=True, inline="always")
def live_members(bounds, alive, i, out):
    """Swarm i's live members into ``out``, in member order; returns how many (``bounds``:
    Swarms.bounds, bound once by the caller: a record field read per call costs a refcount)."""
    c = 0
    for k in range(bounds[i], bounds[i + 1]):
        if alive[k]:
            out[c] = k
            c += 1
    return c


@njit(cache=True, inline="always")
def swarm_centre(bounds, i, alive, p):
    """Eq 3: C_si, the mean of the live members' positions ((0, 0) for a swarm without one)."""
    cnt = 0.0
    sx = 0.0
    sy = 0.0
    for k in range(bounds[i], bounds[i + 1]):
        if alive[k]:
            cnt += 1.0
            sx += p[k, 0]
            sy += p[k, 1]
    return sx / max(cnt, 1.0), sy / max(cnt, 1.0)


@njit(cache=True, inline="always")
def swarm_commands(bounds, i, alive, p, wp, r_s, p_ref):
    """Eq 4 as a command: a member at r_s or more from the centre flies back to it, every
    other member to its waypoint."""
    cx, cy = swarm_centre(bounds, i, alive, p)
    for k in range(bounds[i], bounds[i + 1]):
        if alive[k]:
            ox = p[k, 0] - cx
            oy = p[k, 1] - cy
            if math.sqrt(ox * ox + oy * oy) >= r_s:
                p_ref[k, 0] = cx
                p_ref[k, 1] = cy
            else:
                p_ref[k, 0] = wp[k, 0]
                p_ref[k, 1] = wp[k, 1]


@njit(cache=True, inline="always")
def attract(x, y, cx, cy, lim):
    """Local attraction: a waypoint farther than ``lim`` from its anchor (cx, cy) is pulled back
    along the same direction to ``lim`` (Sec. III-A: Y^{k*} "is used to drive the swarm")."""
    ox = x - cx
    oy = y - cy
    dist = math.hypot(ox, oy)
    scale = lim / dist if dist > lim else 1.0
    return cx + ox * scale, cy + oy * scale


@njit(cache=True, inline="always")
def keep_in_projected_boundary(k, x, y, live, nl, wp, r_s):
    """Local attraction on member k's new waypoint (x, y) when members replan on their own.

    The swarm's projected centre is the mean of its members' destinations (eq 3 applied to where
    they are flying): the other members' current waypoints and this one.  (x, y) is pulled back
    towards the others' mean M until it lies within FILL r_s of that projected centre:
    |w - C'| = |w - M| (m - 1) / m, so the limit on |w - M| is FILL r_s (m + 1) / m for m other
    destinations.  With none (a swarm of one, or the first member to replan after a swarm-wide
    event) it keeps its eq 17 waypoint."""
    m = 0
    sx = 0.0
    sy = 0.0
    for o in range(nl):
        ko = live[o]
        if ko != k and np.isfinite(wp[ko, 0]):
            sx += wp[ko, 0]
            sy += wp[ko, 1]
            m += 1
    if m == 0:
        return x, y
    return attract(x, y, sx / m, sy / m, FILL * r_s * (m + 1) / m)
