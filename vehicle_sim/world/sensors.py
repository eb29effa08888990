"""Temperature detector and thermal imager (docs/parameters.md, "Sensors").

Temperature (the paper leaves the model open): the air at flight altitude exceeds ambient by
``dT_front`` over the burning area and decays exponentially with the distance d to the front, a
plume-like profile, T(d) = T_amb + sum_j dT_front exp(-max(d_j, 0) / ell_T); readings and dT/dt
(of the noiseless field between two readings) carry Gaussian noise.  Thermal imager, eq 8:
P_j^k = exp(-d_jk^2 / (2 sigma^2)) within the sensing radius R_sen; a fire is detected at P > gamma.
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
