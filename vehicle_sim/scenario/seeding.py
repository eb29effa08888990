"""The seeding convention shared by every link (in-process runner and SITL).

``SeedSequence(seed)`` spawns three independent streams, for the initial positions, the planner
and the sensor noise, so the same seed gives the same mission whichever link carries it, and two
methods flown with the same seed share the sensor-noise stream (common random numbers).
"""
from __future__ import annotations

import numpy as np

__all__ = ["mission_streams"]


def mission_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """(initial positions, planner, sensor noise) generators for one mission seed."""
    init, plan, sense = np.random.SeedSequence(int(seed)).spawn(3)
    return np.random.default_rng(init), np.random.default_rng(plan), np.random.default_rng(sense)
