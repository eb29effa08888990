"""A seam planner (MSCIDC, a baseline) as a policy of the environment: the agents' observations
joined back into the seam's Observation, the planner's Commands split into one action per agent.
The planner is the one the in-process mission of the env's seed flies (``MissionSetup.start``):
this is how the env is checked against the runner (tests/test_env.py).
"""
from __future__ import annotations

import numpy as np

from vehicle_sim.seam import Commands, Observation

__all__ = ["seam_observation", "actions_of", "PlannerPolicy"]


def seam_observation(observations: dict[str, dict], agents: list[str]) -> Observation:
    """The fleet's Observation from the agents' own observations: each fire's profile comes from
    any agent that sees it (NaN where none does), as the seam's contract states."""
    rows = [observations[a] for a in agents]
    obs = {key: np.array([r[key] for r in rows]) for key in rows[0]}     # key -> (n, ...)
    seen = obs["fire_seen"].astype(bool)                                  # (n, n_f)
    first, j = np.argmax(seen, axis=0), np.arange(seen.shape[1])   # the first agent seeing j
    some = seen.any(axis=0)
    extra = {key: obs[key][:, 0] for key in ("water_kg", "battery_frac") if key in obs}
    if "docked" in obs:
        extra["docked"] = obs["docked"][:, 0].astype(np.int8)
    if "fire_theta" in obs:
        extra["fire_theta"] = np.where(some, obs["fire_theta"][first, j], np.nan)
    return Observation(t=float(obs["t"][0, 0]), p=obs["p"], v=obs["v"], T=obs["T"][:, 0],
                       dTdt=obs["dTdt"][:, 0], P=obs["P"],
                       fire_centre=np.where(some[:, None], obs["fire_centre"][first, j], np.nan),
                       fire_a=np.where(some, obs["fire_a"][first, j], np.nan),
                       fire_b=np.where(some, obs["fire_b"][first, j], np.nan),
                       alive=obs["alive"][:, 0].astype(bool), **extra)


def actions_of(cmd: Commands, agents: list[str]) -> dict[str, dict]:
    """One position-mode action per agent from the seam's Commands."""
    return {a: {"p_ref": cmd.p_ref[k], "v_ff": cmd.v_ff[k], "spray": int(cmd.spray[k])}
            for k, a in enumerate(agents)}


class PlannerPolicy:
    """The env's mission planner as a policy: ``policy.reset()`` after every ``env.reset``, then
    ``actions = policy(observations)``.  Position mode only: the planners command setpoints."""

    def __init__(self, env):
        if env.mode != "position":
            raise ValueError("PlannerPolicy needs an env in position mode (the planners command "
                             f"setpoints), got mode={env.mode!r}")
        self.env = env
        self.planner = None

    def reset(self) -> None:
        self.planner, _, _ = self.env.setup.start()

    def __call__(self, observations: dict[str, dict]) -> dict[str, dict]:
        agents = self.env.possible_agents
        return actions_of(self.planner.step(seam_observation(observations, agents)), agents)
