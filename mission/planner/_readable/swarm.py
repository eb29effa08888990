"""Swarm model (eqs 3-4) and local attraction."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["swarm_centre", "inside_boundary", "attract_waypoints", "keep_in_projected_boundary",
           "reflect_into_area"]


def swarm_centre(p: np.ndarray) -> np.ndarray:
    """Eq 3: C_si = mean of the members' positions, p of shape (n_si, 2)."""
    return p.mean(axis=0)


def inside_boundary(p: np.ndarray, centre: np.ndarray, r_s: float) -> np.ndarray:
    """Eq 4: ||p - C|| < r_s for each member."""
    return np.hypot(*(p - centre).T) < r_s


def attract_waypoints(waypoints: np.ndarray, anchor: np.ndarray, r_s: float,
                      fill: float = 0.9) -> np.ndarray:
    """Local attraction applied to a new set of waypoints.

    The max-information member's waypoint (``anchor``) drives the swarm (Sec. III-A: Y^{k*} "is
    used to drive the swarm"); a member's waypoint farther than r_s from it is pulled back along
    the same direction to ``fill * r_s``, so the swarm is intact (eq 4) when the members arrive.
    """
    c = np.asarray(anchor, dtype=float)
    off = waypoints - c
    dist = np.hypot(off[:, 0], off[:, 1])
    lim = fill * r_s
    scale = np.where(dist > lim, lim / np.where(dist > 0, dist, 1.0), 1.0)
    return c + off * scale[:, None]


def keep_in_projected_boundary(w: np.ndarray, others_wp: np.ndarray, r_s: float,
                               fill: float = 0.9) -> np.ndarray:
    """Local attraction on one member's new waypoint when members replan on their own
    (``[swarm] member_waypoints = "per_member"``).

    The swarm's projected centre is the mean of its members' destinations (eq 3 applied to where
    they are flying): the other members' current waypoints ``others_wp`` and this one, ``w``.
    ``w`` is pulled back towards the others' mean M (along the same direction) until it lies within
    ``fill * r_s`` of that projected centre: |w - C'| = |w - M| (n - 1) / n, so the limit on
    |w - M| is fill r_s n / (n - 1).  A member with no other destination (a swarm of one, or the
    first member to replan after a swarm-wide event) keeps its eq 17 waypoint.  Sums run in member
    order (the compiled twin does the same, bit for bit).
    """
    m = others_wp.shape[0]
    if m == 0:
        return np.array(w, dtype=float)
    sx = 0.0
    sy = 0.0
    for o in range(m):
        sx += float(others_wp[o, 0])
        sy += float(others_wp[o, 1])
    mx, my = sx / m, sy / m
    ox, oy = float(w[0]) - mx, float(w[1]) - my
    lim = fill * r_s * (m + 1) / m
    dist = math.hypot(ox, oy)
    scale = lim / dist if dist > lim else 1.0
    return np.array([mx + ox * scale, my + oy * scale])


def reflect_into_area(p: np.ndarray, width: float, height: float) -> np.ndarray:
    """Fold points back into [0, W] x [0, H] by mirror reflection at the boundary."""
    out = np.empty_like(p)
    for axis, size in ((0, width), (1, height)):
        x = np.mod(p[:, axis], 2.0 * size)
        out[:, axis] = np.where(x > size, 2.0 * size - x, x)
    return out
