"""Where the vehicles start (Sec. IV: "the swarms initiate the search from different locations").

Shared by the in-process runner and the SITL simulator so a seed places the fleet identically on
both links.  Draws only from the given generator (the mission's initial-positions stream).
"""
from __future__ import annotations

import numpy as np

__all__ = ["initial_positions"]


def initial_positions(method: str, swarm_sizes: list[int], width_m: float, height_m: float,
                      margin_m: float, swarm_radius_m: float, rng: np.random.Generator) -> np.ndarray:
    """Random start positions, shape (sum(swarm_sizes), 2), scenario frame.

    MSCIDC: each swarm's centre uniform in the area (``margin_m`` inside the boundary), members
    uniform in a disc of half the swarm radius around it.  Baselines (no swarms): every UAV uniform
    in the area.
    """
    lo = np.array([margin_m, margin_m])
    hi = np.array([width_m - margin_m, height_m - margin_m])
    n = sum(swarm_sizes)
    if method != "MSCIDC":
        return lo + rng.random((n, 2)) * (hi - lo)
    out = []
    for size in swarm_sizes:
        c = lo + rng.random(2) * (hi - lo)
        r = 0.5 * swarm_radius_m * np.sqrt(rng.random(size))
        ang = rng.uniform(0.0, 2.0 * np.pi, size)
        out.append(c + np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1))
    return np.concatenate(out)
