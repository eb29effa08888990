"""A seam planner (MSCIDC, a baseline) as a policy of the environment: the agents' observations
joined back into the seam's Observation, the planner's Commands split into one action per agent.

This is how the env is checked against the in-process runner (tests/test_env.py), and the example
of a hand-written policy in docs/env.md.  The planner is the one the in-process mission of the
env's seed flies: built by the same ``MissionSetup.start`` from the planner stream of the seed.
"""
from __future__ import annotations

import numpy as np

from vehicle_sim.seam import Commands, Observation

__all__ = ["seam_observation", "actions_of", "PlannerPolicy"]


def seam_observation(observations: dict[str, dict], agents: list[str]) -> Observation:
    """The fleet's Observation from the agents' own observations: each fire's profile comes from
    any agent that sees it (NaN where none does), as the seam's contract states."""
    rows = [observations[a] for a in agents]
    n = len(rows)

    def col(key):
        return np.array([r[key] for r in rows])

    def scalar(key, dtype=float):
        return np.fromiter((r[key][0] for r in rows), dtype, n)

    seen = col("fire_seen").astype(bool)                   # (n, n_f)
    n_f = seen.shape[1]
    first = np.argmax(seen, axis=0)                        # the first agent that sees fire j
    centre, fa, fb = np.full((n_f, 2), np.nan), np.full(n_f, np.nan), np.full(n_f, np.nan)
    for j in np.flatnonzero(seen.any(axis=0)):
        r = rows[first[j]]
        centre[j], fa[j], fb[j] = r["fire_centre"][j], r["fire_a"][j], r["fire_b"][j]
    extra = {}
    if "water_kg" in rows[0]:
        extra["water_kg"] = scalar("water_kg")
    if "battery_frac" in rows[0]:
        extra["battery_frac"] = scalar("battery_frac")
    if "docked" in rows[0]:
        extra["docked"] = scalar("docked").astype(np.int8)
    if "fire_theta" in rows[0]:
        theta = np.full(n_f, np.nan)
        for j in np.flatnonzero(seen.any(axis=0)):
            theta[j] = rows[first[j]]["fire_theta"][j]
        extra["fire_theta"] = theta
    return Observation(t=float(rows[0]["t"][0]), p=col("p"), v=col("v"), T=scalar("T"),
                       dTdt=scalar("dTdt"), P=col("P"), fire_centre=centre, fire_a=fa,
                       fire_b=fb, alive=scalar("alive", bool), **extra)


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
