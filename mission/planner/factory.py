"""Planner construction and initial positions, by method name."""
from __future__ import annotations

import numpy as np

from mission.planner.baselines import IndependentDFCPlanner
from mission.planner.fast import FastDFCPlanner, FastMSCIDCPlanner
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams
from vehicle_sim import placement

__all__ = ["METHODS", "make_planner", "initial_positions"]

METHODS = ("MSCIDC", "OMS-DFC", "Levy-DFC", "Normal-DFC", "Uniform-DFC")


def make_planner(method: str, params: PlannerParams, swarm_sizes: list[int],
                 rng: np.random.Generator, compiled: bool = True):
    """The planner for ``method``: compiled (``fast``, the default, what every link flies) or the
    readable NumPy version it is tested against (``compiled=False``); both give the same commands
    bit for bit."""
    if method == "MSCIDC":
        cls = FastMSCIDCPlanner if compiled else MSCIDCPlanner
        return cls(params, swarm_sizes, rng)
    if method in METHODS:
        cls = FastDFCPlanner if compiled else IndependentDFCPlanner
        return cls(params, method.split("-")[0], sum(swarm_sizes), rng)
    raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")


def initial_positions(method: str, swarm_sizes: list[int], params: PlannerParams,
                      margin_m: float, rng: np.random.Generator) -> np.ndarray:
    """Start positions for a method (see ``vehicle_sim.placement``, shared with the SITL)."""
    return placement.initial_positions(method, swarm_sizes, params.width_m, params.height_m,
                                       margin_m, params.swarm_radius_m, rng)
