"""A Gymnasium single-agent wrapper: centralised control of the whole fleet as one agent, with
the parallel env's team reward (docs/env.md, "The single-agent wrapper").

``flatten=False``: ``Dict`` spaces keyed by UAV, each the parallel env's per-agent space.
``flatten=True``: one ``Box`` each way: the observation per UAV in number order, its keys in
sorted order (``flat_keys``), each raveled C-order; the action (n_uavs * k,), per UAV
``[p_ref_x, p_ref_y, v_ff_x, v_ff_y, spray]`` (k = 5, position mode) or ``[v_x, v_y, spray]``
(k = 3, velocity mode), the sprayer on where ``spray > 0.5``.  ``reset()`` without a seed draws
the next mission seed from the wrapper's ``np_random`` (Gymnasium's seeding).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mission.env import spaces as S
from mission.env.parallel import FireEnv

__all__ = ["CentralisedFireEnv"]


class CentralisedFireEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, flatten: bool = False, render_mode: str | None = None, **kwargs):
        self.par = FireEnv(render_mode=render_mode, **kwargs)
        self.render_mode = render_mode
        self.flatten = flatten
        self.agents = list(self.par.possible_agents)
        self._dict_obs = spaces.Dict({a: self.par.observation_space(a) for a in self.agents})
        self._dict_act = spaces.Dict({a: self.par.action_space(a) for a in self.agents})
        one = self.par.observation_space(self.agents[0])
        self.flat_keys = tuple(one.keys())
        if flatten:
            self.observation_space = S.flat_space(one, len(self.agents))
            self.action_space = self._flat_action_space()
        else:
            self.observation_space, self.action_space = self._dict_obs, self._dict_act

    def _flat_action_space(self) -> spaces.Box:
        one = self.par.action_space(self.agents[0])
        keys = S.ACTION_KEYS[self.par.mode]
        lo = [[0.0] if k == "spray" else one[k].low for k in keys]     # spray: on above 0.5
        hi = [[1.0] if k == "spray" else one[k].high for k in keys]
        n = len(self.agents)
        return spaces.Box(np.tile(np.concatenate(lo), n), np.tile(np.concatenate(hi), n),
                          dtype=np.float64)

    def _actions(self, action) -> dict:
        if not self.flatten:
            return action
        a = np.asarray(action, dtype=float)
        n, k = len(self.agents), S.FLAT_WIDTH[self.par.mode]
        if a.shape != (n * k,):
            raise ValueError(f"flat action must have shape ({n * k},), got {a.shape}")
        arrays = S.flat_actions(a.reshape(n, k), self.par.mode)
        return {name: {key: x[i] for key, x in arrays.items()}
                for i, name in enumerate(self.agents)}

    def _observation(self, obs: dict):
        return S.flat(self.par.fleet_obs, self.flat_keys) if self.flatten else obs   # same values

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        obs, infos = self.par.reset(seed=seed)
        return self._observation(obs), dict(infos[self.agents[0]], seed=int(seed))

    def step(self, action):
        obs, rewards, terms, truncs, infos = self.par.step(self._actions(action))
        a0 = self.agents[0]
        return (self._observation(obs), float(rewards[a0]), bool(terms[a0]), bool(truncs[a0]),
                infos[a0])

    def render(self):
        return self.par.render()

    def close(self):
        self.par.close()

    def mission_result(self):
        return self.par.mission_result()
