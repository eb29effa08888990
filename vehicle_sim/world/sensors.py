"""Temperature detector and thermal imager.

Temperature detector (the paper leaves its model open; ours is documented in docs/parameters.md):
the air temperature at flight altitude exceeds ambient by ``dT_front`` over the burning area and
decays exponentially with the horizontal distance d to the fire front,

    T(d) = T_amb + sum_j dT_front * exp(-max(d_j, 0) / ell_T),

a plume-like profile (convective plumes cool roughly exponentially with distance from the source
as ambient air is entrained).  Readings carry Gaussian noise; dT/dt is the rate of change of the
noiseless field along the UAV's path between two readings, plus Gaussian noise.

Thermal imager, eq 8: P_j^k = exp(-d_jk^2 / (2 sigma^2)), d_jk the distance from UAV k to the
front of fire j (zero inside the burning area), reported only within the sensing radius R_sen.
A fire is detected when P > gamma.  Scalar functions, compiled (``step.sense`` calls them).
"""
from __future__ import annotations

import math

from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["excess_temperature", "detection_probability"]


@njit(cache=True, inline="always")
def excess_temperature(d, dT_front, ell):
    """Excess temperature over ambient at signed front distance ``d`` (negative inside)."""
    return dT_front * math.exp(-max(d, 0.0) / ell)


@njit(cache=True, inline="always")
def detection_probability(d, sigma, R_sen):
    """Eq 8, with d the distance to the fire front (0 inside), zero beyond ``R_sen``."""
    dd = max(d, 0.0)
    if dd > R_sen:
        return 0.0
    return math.exp(-dd * dd / (2.0 * sigma * sigma))
