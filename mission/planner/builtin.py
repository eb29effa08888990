"""The paper's five methods as registered planners (entry points ``swarmfire.planners`` in
pyproject.toml, the same way a plug-in registers).

Each is its compiled planner (``mscidc.MSCIDCPlanner``, ``baselines.DFCPlanner``) under the
protocol's constructor ``(params, swarm_sizes, rng)``; ``compiled_loop`` names its compiled
mission loop in ``mission.link.engine``.
"""
from __future__ import annotations

import numpy as np

from mission.planner.baselines import DFCPlanner
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams

__all__ = ["MSCIDC", "OMS_DFC", "Levy_DFC", "Normal_DFC", "Uniform_DFC", "BUILTINS"]


class MSCIDC(MSCIDCPlanner):
    """Algorithm 1: the swarms of the scenario's split (``swarms``), searching and mitigating."""
    swarms = True


class _DFC(DFCPlanner):
    """A baseline: independent UAVs (one group of ``sum(swarm_sizes)``), dynamic formation control."""
    walk = ""
    swarms = False

    def __init__(self, params: PlannerParams, swarm_sizes: list[int], rng: np.random.Generator):
        super().__init__(params, self.walk, sum(swarm_sizes), rng)


class OMS_DFC(_DFC):
    walk = "OMS"


class Levy_DFC(_DFC):
    walk = "Levy"


class Normal_DFC(_DFC):
    walk = "Normal"


class Uniform_DFC(_DFC):
    walk = "Uniform"


# name -> entry point target; the same table as pyproject.toml's [project.entry-points] (tested),
# used when the installed metadata predates it (an editable install made before this module).
BUILTINS = {"MSCIDC": "mission.planner.builtin:MSCIDC",
            "OMS-DFC": "mission.planner.builtin:OMS_DFC",
            "Levy-DFC": "mission.planner.builtin:Levy_DFC",
            "Normal-DFC": "mission.planner.builtin:Normal_DFC",
            "Uniform-DFC": "mission.planner.builtin:Uniform_DFC"}

