"""A PettingZoo parallel environment over the in-process world: one agent per UAV (docs/env.md).

``reset(seed=s)`` starts exactly the in-process mission of seed s (``MissionSetup``); ``step``
carries the agents' actions across the seam as the runner's per-tick loop does (float32 both
ways, one planner period per step), so a planner fed the env's observations flies its own
in-process mission bit for bit (tests/test_env.py).  Reward: minus the increment of the paper's
performance model (``mission.env.objective``), one team reward for every agent.  Termination:
every fire out; truncation: the time cap.  ``render()``: ``mission.lab.figures.draw_frame``.
"""
from __future__ import annotations

import copy

import numpy as np
from numba import njit
from pettingzoo import ParallelEnv

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.env import spaces as S  # noqa: E402
from mission.env.objective import ObjectiveWeights, objective, objective_value  # noqa: E402
from mission.link import engine  # noqa: E402
from mission.link.runner import MissionResult, MissionSetup, _result, observation_of  # noqa: E402
from mission.planner.resources import (  # noqa: E402
    policy_command, policy_params, policy_state, policy_update,
)
from vehicle_sim.scenario import Scenario, load_scenario  # noqa: E402
from vehicle_sim.seam import Observation, wire_observation  # noqa: E402
from vehicle_sim.world.core import World  # noqa: E402

__all__ = ["FireEnv", "parallel_env", "env_tick"]

# the index in engine.OBS_FIELDS of the fields the resource policy and the detections read
_P, _ALIVE, _WATER, _FRAC, _DOCKED, _POS = (
    engine.OBS_FIELDS.index(k) for k in ("P", "alive", "water_kg", "battery_frac", "docked", "p"))


@njit(cache=True, nogil=True, inline="always")    # inlined in the batch kernel: its speed
def env_tick(W, k, rng, pol, o, wp, pp, p_ref, v_ff, spray, detect, w):
    """``FireEnv.step`` once its actions are read, in place on the world record ``W``, the
    observation arrays ``o`` (``OBS_FIELDS``) and ``detect``: the resource policy's errands over
    the commands (on the observation of step k), one world tick (``engine.world_tick``, with the
    seam's float32 rounding both ways), the detections; returns (step count, J of Sec. II-F with
    the weights ``w``).  The batched env's kernel runs it for every sub-env."""
    if pp.on:
        back = np.empty(W.p.shape[0], dtype=np.int64)
        policy_update(pol, pp, k * wp.dt, o[_POS], o[_ALIVE], o[_WATER], o[_FRAC], o[_DOCKED],
                      back)
        policy_command(pol, p_ref, v_ff, spray)
    k = engine.world_tick(W, k, p_ref, v_ff, spray, rng, wp, o)
    t = k * wp.dt
    engine.detect_fires(t, o[_P], wp.gamma, detect)
    return k, objective_value(w[0], w[1], w[2], t, W.peak, detect, W.out_time)


class FireEnv(ParallelEnv):
    """``method`` sets whose mission the env reproduces (launch sites and fleet partition: MSCIDC's
    swarms, or one fleet for a baseline); ``swarm_sizes`` defaults to the scenario's Table III
    split.  ``mode``: "position" or "velocity" actions; ``share``: "none" or "swarm"
    (``mission.env.spaces``); ``render_mode``: None, "rgb_array" or "human"."""

    metadata = {"name": "swarmfire_v0", "render_modes": ["rgb_array", "human"], "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, scenario: Scenario | str | None = None, method: str = "MSCIDC",
                 swarm_sizes: list[int] | None = None, mode: str = "position",
                 share: str = "none", render_mode: str | None = None,
                 time_cap_s: float | None = None):
        if mode not in S.MODES:
            raise ValueError(f"mode must be one of {', '.join(S.MODES)}, got {mode!r}")
        if share not in S.SHARES:
            raise ValueError(f"share must be one of {', '.join(S.SHARES)}, got {share!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario, self.method, self.mode, self.share = scn, method, mode, share
        self.render_mode = render_mode
        self.weights = w = ObjectiveWeights.from_scenario(scn)
        self._w = np.array([w.w1, w.w2, w.w3])
        self.setup = MissionSetup.build(scn, method, swarm_sizes, 0)
        self.setup.start()                  # an unknown method fails here, before any episode
        self.physics = self.setup.physics
        self.time_cap_s = self.physics.time_cap_s if time_cap_s is None else float(time_cap_s)
        if not (np.isfinite(self.time_cap_s) and self.time_cap_s > 0.0):
            raise ValueError(f"time_cap_s must be a positive number of seconds, got {time_cap_s!r}")
        n = sum(self.setup.swarm_sizes)
        self.possible_agents = [f"uav_{k}" for k in range(n)]
        self.agents: list[str] = []
        self._swarm_rows = _swarm_rows(self.setup.swarm_sizes)
        self.world = World(scn, self.physics, n)
        self.features = S.features_of(scn, self.world.fires.moving)
        self._obs_space = S.observation_space(scn.n_fires, share, self._swarm_rows.shape[1],
                                              self.features)
        self._act_space = S.action_space(mode, scn.width_m, scn.height_m, self.physics.max_speed_mps)
        self._obs_spaces = {a: copy.deepcopy(self._obs_space) for a in self.possible_agents}
        self._act_spaces = {a: copy.deepcopy(self._act_space) for a in self.possible_agents}
        self._keys = tuple(self._obs_space.keys())
        # the global state (centralised critics): every agent's observation, flattened
        self.state_space = S.flat_space(self._obs_space, n)
        # the resource policy stays on (docs/env.md): with [resource_policy] it overrides the
        # actions of the UAVs on an errand, as it overrides a planner's commands
        self._pp = policy_params(self.setup.planner_params.resources)
        self._pol = policy_state(n)
        self._seeds = np.random.default_rng()
        self.seam: Observation | None = None
        self.fleet_obs: dict[str, np.ndarray] = {}
        self._fig = None

    # -- spaces (one object per agent, the same every call, each with its own sampling seed) -------
    def observation_space(self, agent: str):
        return self._obs_spaces[agent]

    def action_space(self, agent: str):
        return self._act_spaces[agent]

    def state(self) -> np.ndarray:
        """Every agent's current observation in one vector (``state_space``; the layout of
        ``CentralisedFireEnv(flatten=True)``)."""
        if self.seam is None:
            raise RuntimeError("state() before reset()")
        return S.flat(self.fleet_obs, self._keys)

    # -- the episode --------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """``seed`` is the mission seed (``swarmfire run --seed``); without one, the next mission
        seed is drawn from the env's own generator (seeded by the last explicit seed)."""
        if seed is not None:
            self._seeds = np.random.default_rng(int(seed))
        else:
            seed = int(self._seeds.integers(0, 2**31 - 1))
        self.setup.seed = int(seed)
        _, p0, rng_sense = self.setup.start()
        self.agents = list(self.possible_agents)
        cap_mah = None if self.scenario.battery is None else self.scenario.battery.capacity_mah
        self.seam = wire_observation(self.world.reset(p0, rng_sense), cap_mah)
        self._pol = policy_state(self.world.n)
        # the world's record and the observation arrays, stepped in place (``env_tick``)
        self._W, self._wp, self._o = self.world.state, self.world.wp, engine.obs_arrays(self.seam)
        self.detect = np.full(self.scenario.n_fires, np.nan)     # runner.run_mission's rule
        engine.detect_fires(float(self.seam.t), np.ascontiguousarray(self.seam.P, dtype=float),
                            self.physics.gamma, self.detect)
        f = self.world.fires
        self._J = objective(self.weights, self.seam.t, f.peak_area, self.detect, f.out_time)
        return self._observations(), self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset() first")
        cmd = S.commands(actions, self.possible_agents, self.seam, self.mode,
                         self.physics.planner_dt_s)
        w = self.world
        w._k, J = env_tick(self._W, w._k, w._rng, self._pol, self._o, self._wp, self._pp,
                           cmd.p_ref, cmd.v_ff, cmd.spray, self.detect, self._w)
        w.t = w._k * self.physics.physics_dt_s
        self.seam = observation_of(w.t, self._o, w)
        reward, self._J = self._J - J, J
        done = self.world.all_out
        capped = self.seam.t >= self.time_cap_s - 1e-9 and not done
        names = self.agents
        obs, infos = self._observations(), self._infos()
        rewards = dict.fromkeys(names, reward)
        terminations = dict.fromkeys(names, done)
        truncations = dict.fromkeys(names, capped)
        if done or capped:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def mission_result(self, planner=None) -> MissionResult:
        """The episode as ``run_mission`` reports a mission (detection, mission time, FER...).
        The env has no planner of its own (the agents act); pass the planner that drove them
        (e.g. ``PlannerPolicy.planner``) to book its DFC rule-2 buffer time (else 0) and
        MSCIDC's repulsion counts (else none)."""
        return _result(self.setup, self.world, self.detect, None, planner)

    # -- internals ----------------------------------------------------------------------------------
    def errands(self) -> np.ndarray:
        """(n,) the resource policy's errand per UAV (resources.ERRANDS; 0 on duty)."""
        return self._pol.errand.copy()

    def _observations(self) -> dict:
        # fleet_obs: every agent's observation stacked (key -> (n, ...)), for state() and the
        # flat wrapper; the per-agent dicts are row views of it
        self.fleet_obs = S.fleet_arrays(self.seam, self.physics.gamma, self.share, self._swarm_rows,
                                        self.features)
        return S.observations(self.fleet_obs, self.possible_agents)

    def _infos(self) -> dict:
        info = {"objective": self._J, "fires_detected": int(np.sum(~np.isnan(self.detect))),
                "fires_burning": int(np.sum(self.world.fires.burning)), "t": float(self.seam.t)}
        return {name: dict(info) for name in self.possible_agents}

    # -- render -------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None or self.seam is None:
            return None
        from mission.lab.figures import draw_frame
        swarm_of = np.repeat(np.arange(len(self.setup.swarm_sizes)), self.setup.swarm_sizes)
        f = self.world.fires
        args = (self.scenario, self.seam.t, self.seam.p, swarm_of, self.world.spraying, f.a, f.b,
                f.burning, self.detect)
        if self.render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
            fig = Figure(figsize=(5, 5), dpi=80)
            canvas = FigureCanvasAgg(fig)
            draw_frame(fig.add_subplot(), *args)
            canvas.draw()
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt
        if self._fig is None or not plt.fignum_exists(self._fig.number):
            self._fig = plt.figure(figsize=(6, 6))
        self._fig.clf()
        draw_frame(self._fig.add_subplot(), *args)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self):
        if self._fig is not None:
            import matplotlib.pyplot as plt
            plt.close(self._fig)
            self._fig = None


def _swarm_rows(sizes: list[int]) -> np.ndarray:
    """(n, max size) indices of each vehicle's launch-swarm members, -1 padding (contiguous blocks,
    as the planners and ``vehicle_sim.scenario.placement`` number them)."""
    rows = np.full((sum(sizes), max(sizes)), -1, dtype=np.int64)
    start = 0
    for size in sizes:
        rows[start:start + size, :size] = np.arange(start, start + size)
        start += size
    return rows


def parallel_env(**kwargs) -> FireEnv:
    """PettingZoo's constructor convention (``module.parallel_env(...)``)."""
    return FireEnv(**kwargs)
