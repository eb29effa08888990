"""Reinforcement-learning environments over the planner seam (docs/env.md): a PettingZoo parallel
environment with one agent per UAV (``FireEnv``), a Gymnasium single-agent wrapper for centralised
control (``CentralisedFireEnv``), the seam planners as policies (``PlannerPolicy``) and the
batched env: B missions stepped in one compiled call (``BatchFireEnv``, its Gymnasium vector env
``FireVectorEnv``, ``BatchPlannerPolicy``).

A layer above ``mission.link`` (it flies the in-process runner's missions), beside ``mission.lab``.
Needs the ``rl`` extra: ``pip install 'swarmfire[rl]'``.
"""
try:
    import gymnasium  # noqa: F401
    import pettingzoo  # noqa: F401
except ImportError as exc:                     # pragma: no cover - depends on the installed extras
    raise ImportError(f"mission.env needs the rl extra (pip install 'swarmfire[rl]'): {exc}") from exc

from mission.env.parallel import FireEnv, parallel_env  # noqa: E402
from mission.env.policy import PlannerPolicy, actions_of, seam_observation  # noqa: E402
from mission.env.single import CentralisedFireEnv  # noqa: E402
from mission.env.batch import BatchFireEnv, BatchPlannerPolicy  # noqa: E402
from mission.env.vector import FireVectorEnv  # noqa: E402

ENV_ID = "swarmfire/Fire-v0"
if ENV_ID not in gymnasium.registry:       # gymnasium.make("swarmfire/Fire-v0", flatten=True, ...)
    gymnasium.register(id=ENV_ID, entry_point="mission.env.single:CentralisedFireEnv",
                       vector_entry_point="mission.env.vector:FireVectorEnv")

__all__ = ["ENV_ID", "FireEnv", "parallel_env", "CentralisedFireEnv", "PlannerPolicy", "actions_of",
           "seam_observation", "BatchFireEnv", "BatchPlannerPolicy", "FireVectorEnv"]
