"""Equal-area elliptical sectors (eq 18) of divide-and-conquer mitigation.

The area of the elliptical sector between polar angles 0 and G (measured at the centre) is
``(a b / 2) * E(G)`` where ``E(G) = atan((a/b) tan G)`` continued monotonically over [0, 2 pi]:
E is the eccentric (parametric) angle of the boundary point at polar angle G.  Eq 18's sector
area is therefore ``(a b / 2) (E(G_{m+1}) - E(G_m))`` and N equal-area sectors have equally spaced
parametric angles ``2 pi (m - 1) / N``.  The sector angles are solved exactly by inverting E:
``G_m = atan2(b sin t_m, a cos t_m)``.

On a wind-driven fire (rotated by theta_f, docs/wind.md) every angle here is measured in the
fire's own frame (from its semi-axis a): a rotation keeps areas, so the same parametric
boundaries give equal-area sectors (tests/test_wind.py checks it on rotated ellipses).

The planner flies the parametric form (``sector_bounds``, ``assign_sectors``, compiled); the
polar angles are the figures' and the tests' view of the same sectors.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.common import TWO_PI, stable_order  # noqa: E402

__all__ = ["polar_to_parametric", "parametric_to_polar", "sector_angles", "sector_area",
           "sector_bounds_parametric", "sector_bounds", "assign_sectors"]


def polar_to_parametric(G, a, b):
    """E(G): parametric angle of the boundary point at polar angle G, in [0, 2 pi)."""
    return np.mod(np.arctan2(a * np.sin(G), b * np.cos(G)), TWO_PI)


def parametric_to_polar(t, a, b):
    """Inverse of ``polar_to_parametric``, in [0, 2 pi)."""
    return np.mod(np.arctan2(b * np.sin(t), a * np.cos(t)), TWO_PI)


def _unwrapped_parametric(G, a, b):
    """E(G) for G in [0, 2 pi], continued so that E(2 pi) = 2 pi.

    atan2(a sin G, b cos G) lies in the same quadrant as G, so modulo 2 pi it is monotone on
    [0, 2 pi); only the end point needs continuing."""
    G = np.asarray(G, dtype=float)
    return np.where(G >= TWO_PI, TWO_PI, polar_to_parametric(G, a, b))


def sector_area(G_lo, G_hi, a, b):
    """Eq 18: area of the sector between polar angles G_lo <= G_hi (within [0, 2 pi])."""
    return 0.5 * a * b * (_unwrapped_parametric(G_hi, a, b) - _unwrapped_parametric(G_lo, a, b))


def sector_angles(a: float, b: float, n: int) -> np.ndarray:
    """Gamma_1..Gamma_{n+1}: polar sector boundaries with Gamma_1 = 0, Gamma_{n+1} = 2 pi,
    giving n sectors of equal area pi a b / n (eq 18 solved exactly)."""
    if n < 1:
        raise ValueError(f"sector_angles: need at least one sector, got n={n}")
    G = parametric_to_polar(sector_bounds_parametric(n), a, b)
    G[-1] = TWO_PI
    return G


def sector_bounds_parametric(n: int) -> np.ndarray:
    """The same boundaries in parametric angle (the angle of eq 21's waypoint): 2 pi m / n."""
    return TWO_PI * np.arange(n + 1) / n             # sector_bounds for every m at once


@njit(cache=True, inline="always")
def sector_bounds(m, n):
    """Sector m of n in parametric angle: [2 pi m / n, 2 pi (m + 1) / n]."""
    return TWO_PI * m / n, TWO_PI * (m + 1) / n


@njit(cache=True, inline="always")
def assign_sectors(j, quen, nq, theta, theta_r, sector, keys, order):
    """Fire j's quenchers (Fires.quen, nq) take the equal-area sectors in the cyclic order of
    their angles (Vehicles.theta; a stable sort, the joining order among equal angles); each
    starts with its reference angle eq 19's theta_r clipped into its sector.  ``keys``,
    ``order``: work arrays of n floats and (2, n) ints (the order, the sort's buffer)."""
    n = nq[j]
    for m in range(n):
        keys[m] = theta[quen[j, m]] % TWO_PI
    rank = order[0]
    stable_order(keys, n, rank, order[1])
    for m in range(n):
        k = quen[j, rank[m]]
        sector[k] = m
        lo, hi = sector_bounds(m, n)
        th = theta[k] % TWO_PI
        theta[k] = th
        theta_r[k] = min(max(th, lo), hi)
