"""A Gymnasium vector env (1.x API) over the batched environment: ``num_envs`` copies of
``CentralisedFireEnv`` stepped in one compiled call (``mission.env.batch``).

* Spaces: ``single_observation_space`` / ``single_action_space`` are ``CentralisedFireEnv``'s
  (``flatten=False``, the default as there: Dicts keyed by agent; ``flatten=True``: one Box
  each way); ``observation_space`` / ``action_space`` are Gymnasium's ``batch_space`` of them
  (Box (B, size), or a Dict of (B, ...) leaves).
* Seeding: ``reset(seed=s)`` gives sub-env i mission seed s + i (as Gymnasium's SyncVectorEnv
  seeds its copies); ``reset(seed=[s_0, ..., s_{B-1}])`` one seed per sub-env; ``reset()``
  without seed: each sub-env draws its next mission seed from its own generator
  (``FireEnv.reset()``).  Sub-env i is then ``CentralisedFireEnv().reset(seed=s_i)``'s mission
  bit for bit under the same actions (tests/test_batch_env.py).
* Autoreset: next-step (``metadata["autoreset_mode"]``, Gymnasium's default): the step that ends
  a sub-env returns its last observation; the next step resets it, ignores its action and
  returns its first observation with reward 0.  ``options={"reset_mask": mask}`` resets only the
  masked sub-envs.
* Infos: ``objective``, ``fires_detected``, ``fires_burning``, ``t`` (and ``seed`` after a
  reset), each (B,) with Gymnasium's ``_key`` mask beside it (all true: every sub-env reports).
"""
from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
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
        if "render_mode" in kwargs and kwargs["render_mode"] is not None:
            raise ValueError("FireVectorEnv does not render (render_mode must be None); render "
                             "one CentralisedFireEnv of the same seed instead")
        kwargs.pop("render_mode", None)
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
        self._k = 3 if self.batch.mode == "velocity" else 5

    def reset(self, *, seed=None, options: dict | None = None):
        one = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
        super().reset(seed=int(seed) if one else None)          # np_random, Gymnasium's own
        fleet, infos = self.batch.reset(seed=seed, options=options)
        return self._observation(fleet), self._infos(infos, seeds=True)

    def step(self, actions):
        fleet, rewards, terms, truncs, infos = self.batch.step(self._actions(actions))
        return self._observation(fleet), rewards, terms, truncs, self._infos(infos)

    def mission_result(self, i: int):
        """Sub-env i's mission (``BatchFireEnv.mission_result``), before its autoreset."""
        return self.batch.mission_result(i)

    def close_extras(self, **kwargs) -> None:
        self.batch.close()

    # -- conversions ----------------------------------------------------------------------------
    def _observation(self, fleet: dict):
        if self.flatten:                               # CentralisedFireEnv's layout, row by row
            return S.flat(fleet, self.flat_keys)
        return self.batch.by_agent(fleet)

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
        rows = a.reshape(B, n, k)
        spray = rows[..., -1] > 0.5                    # CentralisedFireEnv: on above 0.5
        if k == 3:
            return {"v": rows[..., 0:2], "spray": spray}
        return {"p_ref": rows[..., 0:2], "v_ff": rows[..., 2:4], "spray": spray}

    def _infos(self, infos: dict, seeds: bool = False) -> dict:
        out = dict(infos)
        if seeds:
            out["seed"] = self.batch.seeds.copy()
        for key in list(out):
            out[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return out
