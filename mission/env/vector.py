"""A Gymnasium vector env (1.x API) over the batched environment: ``num_envs`` copies of
``CentralisedFireEnv`` stepped in one compiled call (``mission.env.batch``; docs/env.md, "The
Gymnasium vector env").

Spaces: ``CentralisedFireEnv``'s as ``single_*_space``, Gymnasium's ``batch_space`` of them as
``*_space``.  Seeding as Gymnasium's ``SyncVectorEnv`` of ``CentralisedFireEnv`` seeds its copies
(seed s: sub-env i flies s + i; without a seed, sub-env i's next seed from its own ``np_random``),
so this env equals that SyncVectorEnv step for step, autoresets included
(tests/test_batch_env.py).  Autoreset: next-step.  Infos: ``objective``, ``fires_detected``,
``fires_burning``, ``t``, each with Gymnasium's ``_key`` mask, and ``seed`` where sub-envs were
reset (masked to them, 0 elsewhere).
"""
from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from mission.env import spaces as S
from mission.env.batch import BatchFireEnv
from mission.env.single import CentralisedFireEnv

__all__ = ["FireVectorEnv"]


class FireVectorEnv(VectorEnv):
    """``FireVectorEnv(num_envs, flatten=False, threads=None, **FireEnv kwargs)``; also
    ``gymnasium.make_vec("swarmfire/Fire-v0", num_envs, **kwargs)`` (its vector entry point)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, flatten: bool = False, threads: int | None = None,
                 **kwargs):
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("FireVectorEnv does not render (render_mode must be None); render "
                             "one CentralisedFireEnv of the same seed instead")
        self.batch = BatchFireEnv(num_envs, threads=threads, **kwargs)
        one = CentralisedFireEnv(flatten=flatten, scenario=self.batch.scenario,
                                 **{k: v for k, v in kwargs.items() if k != "scenario"})
        self.num_envs, self.flatten = self.batch.num_envs, flatten
        self.agents, self.flat_keys = one.agents, one.flat_keys
        self.single_observation_space = one.observation_space
        self.single_action_space = one.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._k = S.FLAT_WIDTH[self.batch.mode]
        self._np_randoms: list = [None] * self.num_envs      # each sub-env's, as CentralisedFireEnv's
        self.batch.autoreset_seed = lambda b: self._seed(b, None)

    def reset(self, *, seed=None, options: dict | None = None):
        one = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
        super().reset(seed=int(seed) if one else None)          # np_random, Gymnasium's own
        seeds = self.batch._seeds_of(seed)                      # checked, one entry per sub-env
        mask = self.batch._mask_of(options)
        drawn = [self._seed(i, s) if mask[i] else None for i, s in enumerate(seeds)]
        before = self.batch.episodes.copy()
        fleet, infos = self.batch.reset(seed=drawn, options=options)
        return self._observation(fleet), self._infos(infos, self.batch.episodes != before)

    def step(self, actions):
        before = self.batch.episodes.copy()
        fleet, rewards, terms, truncs, infos = self.batch.step(self._actions(actions))
        return (self._observation(fleet), rewards, terms, truncs,
                self._infos(infos, self.batch.episodes != before))

    def _seed(self, i: int, seed: int | None) -> int:
        """CentralisedFireEnv.reset's rule for sub-env i: an explicit seed reseeds its np_random;
        without one, the mission seed is drawn from it."""
        if seed is not None:
            self._np_randoms[i], _ = seeding.np_random(int(seed))
            return int(seed)
        if self._np_randoms[i] is None:
            self._np_randoms[i], _ = seeding.np_random()
        return int(self._np_randoms[i].integers(0, 2**31 - 1))

    def mission_result(self, i: int):
        """Sub-env i's mission (``BatchFireEnv.mission_result``), before its autoreset."""
        return self.batch.mission_result(i)

    def close_extras(self, **kwargs) -> None:
        self.batch.close()

    # -- conversions ----------------------------------------------------------------------------
    def _observation(self, fleet: dict):               # flat: CentralisedFireEnv's, row by row
        return S.flat(fleet, self.flat_keys) if self.flatten else self.batch.by_agent(fleet)

    def _actions(self, actions) -> dict[str, np.ndarray]:
        B, n, k = self.num_envs, len(self.agents), self._k
        if not self.flatten:
            return self.batch.from_agents(actions)
        try:
            a = np.asarray(actions, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"actions must be a ({B}, {n * k}) array: {exc}") from None
        if a.shape != (B, n * k):
            raise ValueError(f"actions must have shape ({B}, {n * k}) (sub-envs, agents x "
                             f"{k}), got {a.shape}")
        return S.flat_actions(a.reshape(B, n, k), self.batch.mode)

    def _infos(self, infos: dict, reset: np.ndarray) -> dict:
        out = {**infos, **{f"_{key}": np.ones(self.num_envs, dtype=bool) for key in infos}}
        if reset.any():
            out["seed"] = np.where(reset, self.batch.seeds, 0)
            out["_seed"] = reset
        return out
