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
A fire is detected when P > gamma.
"""
from __future__ import annotations

import numpy as np

__all__ = ["excess_temperature", "detection_probability"]


def excess_temperature(d: np.ndarray, dT_front: float, ell_m: float) -> np.ndarray:
    """Excess temperature over ambient at signed front distance ``d`` (negative inside)."""
    return dT_front * np.exp(-np.clip(d, 0.0, None) / ell_m)


def detection_probability(d: np.ndarray, sigma_m: float, sensing_radius_m: float) -> np.ndarray:
    """Eq 8, with d the distance to the fire front (0 inside), zero beyond ``R_sen``."""
    dd = np.clip(d, 0.0, None)
    return np.where(dd <= sensing_radius_m, np.exp(-dd * dd / (2.0 * sigma_m * sigma_m)), 0.0)
