"""Planner construction and initial positions, by method name (``registry``)."""
from __future__ import annotations

import numpy as np

from mission.planner.builtin import BUILTINS
from mission.planner.params import PlannerParams
from mission.planner.protocol import CheckedPlanner, Planner, PlannerError
from mission.planner.registry import PlannerSpec, resolve
from vehicle_sim.scenario import placement

__all__ = ["METHODS", "make_planner", "build_planner", "initial_positions"]

METHODS = tuple(BUILTINS)      # the paper's five, in the order of Table III's discussion


def make_planner(method: str, params: PlannerParams, swarm_sizes: list[int],
                 rng: np.random.Generator):
    """The planner ``method`` names (a registered name or ``module:Class``).  A built-in is its
    compiled planner (``mission.planner.builtin``), what every link flies.  A plug-in is built
    from ``(params, swarm_sizes, rng)`` and wrapped in the seam's boundary check
    (``CheckedPlanner``)."""
    return build_planner(resolve(method), params, swarm_sizes, rng)


def build_planner(spec: PlannerSpec, params: PlannerParams, swarm_sizes: list[int],
                  rng: np.random.Generator):
    if spec.builtin:
        return spec.factory(params, list(swarm_sizes), rng)
    try:
        planner = spec.factory(params, list(swarm_sizes), rng)
    except Exception as exc:
        raise PlannerError(f"planner {spec.name!r}: {spec.target}(params, swarm_sizes, rng) "
                           f"raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(planner, Planner):
        raise PlannerError(f"planner {spec.name!r}: {spec.target}(...) gave a "
                           f"{type(planner).__name__}, which has no step(obs) method")
    return CheckedPlanner(planner, spec.name)


def initial_positions(method: str, swarm_sizes: list[int], params: PlannerParams,
                      margin_m: float, rng: np.random.Generator) -> np.ndarray:
    """Start positions for a method (see ``vehicle_sim.scenario.placement``, shared with the SITL):
    MSCIDC's swarm placement for ``"MSCIDC"``, independent UAVs for any other name."""
    return placement.initial_positions(method, swarm_sizes, params.width_m, params.height_m,
                                       margin_m, params.swarm_radius_m, rng)
