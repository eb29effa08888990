"""The RL environment's speed (``swarmfire bench env``; docs/performance.md, "RL environment"):
env steps per second beside the compiled engine's planner ticks per second (one env step is one
planner period, as one tick), and the batched env (``mission.env.batch``, B = 1, 8, 64) in
agent-steps per second beside the engine's agent-ticks.  Sampled actions are drawn before the
clock starts (a seeded pool replayed in turn), so the figures are the environment's cost alone;
each is the median of short slices alternated round by round with the engine's (this machine's
speed moves by 2x within seconds when shared), with the median per-round ratio.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from mission.bench.figure import Figure

__all__ = ["bench_env"]


def _engine(scn, seed: int, cap: float, engine: str = "compiled") -> float:
    """Planner ticks per second of one mission (up to ``cap`` s), set-up included as in any run."""
    from mission.link.runner import run_mission
    t0 = time.perf_counter()
    res = run_mission(scn, "MSCIDC", None, seed, time_cap_s=cap, engine=engine)
    return res.sim_time_s / scn.section("simulation").float("planner_dt_s") / (time.perf_counter() - t0)


def _steps(env, n: int, act) -> float:
    """Steps per second of ``n`` steps of ``env`` from the start of mission seed 1 with
    ``act(obs)`` (the reset outside the clock, as an RL loop pays it once per episode)."""
    obs, _ = env.reset(seed=1)
    reset = getattr(act, "reset", None)
    if reset:
        reset()
    t0 = time.perf_counter()
    for _ in range(n):
        obs, *_ = env.step(act(obs))
    return n / (time.perf_counter() - t0)


class _Replay:
    """Actions sampled beforehand, replayed in turn (the policy costs nothing): 64 of the env's
    seeded action space (``flat``: one space, else one per agent)."""

    def __init__(self, env, flat: bool = False):
        spaces = [env.action_space] if flat else [env.action_space(a) for a in env.possible_agents]
        for space in spaces:
            space.seed(1)
        self.acts = [env.action_space.sample() if flat else
                     {a: env.action_space(a).sample() for a in env.possible_agents}
                     for _ in range(64)]
        self.k = 0

    def __call__(self, obs):
        self.k += 1
        return self.acts[self.k % len(self.acts)]


class _BatchSlice:
    """Agent-steps per second of ``steps`` batch steps of a batched env of B sub-envs from the
    start of seeds 1 ... B (reset outside the clock), with a pool of 16 action batches drawn
    beforehand from a seeded Generator, uniform over the action space (as ``sample()``)."""

    def __init__(self, scn, B: int, steps: int, vector: bool = False, threads: int | None = None):
        from mission.env import BatchFireEnv, FireVectorEnv
        self.env = (FireVectorEnv(B, flatten=True, scenario=scn, threads=threads) if vector
                    else BatchFireEnv(B, scn, threads=threads))
        batch = self.env.batch if vector else self.env
        self.steps, self.agents = steps, B * batch.n_agents
        rng = np.random.default_rng(1)
        if vector:
            self.env.action_space.seed(1)
            self.acts = [self.env.action_space.sample() for _ in range(16)]
        else:
            n, v = batch.n_agents, batch.envs[0].physics.max_speed_mps
            self.acts = [{"p_ref": rng.uniform(0.0, 1.0, (B, n, 2)) * [scn.width_m, scn.height_m],
                          "v_ff": rng.uniform(-v, v, (B, n, 2)),
                          "spray": rng.integers(0, 2, (B, n))} for _ in range(16)]

    def __call__(self) -> float:
        self.env.reset(seed=1)
        t0 = time.perf_counter()
        for k in range(self.steps):
            self.env.step(self.acts[k % 16])
        return self.steps * self.agents / (time.perf_counter() - t0)


def _batch_slices(scn, n: int) -> dict:
    """The batched env at B = 1, 8, 64 (each slice about 8 n sub-env steps; threads: one per
    core), at B = 64 on one thread, and its Gymnasium vector env (flat Box spaces) at B = 64."""
    out = {f"batched env B={B}, sampled": _BatchSlice(scn, B, max(20, 8 * n // B))
           for B in (1, 8, 64)}
    out["batched env B=64, 1 thread"] = _BatchSlice(scn, 64, max(20, 8 * n // 64), threads=1)
    out["vector env B=64 (flat), sampled"] = _BatchSlice(scn, 64, max(20, 8 * n // 64), True)
    return out


def bench_env(scn, quick: bool) -> list[Figure]:
    from mission.env import CentralisedFireEnv, FireEnv, PlannerPolicy
    from mission.link.runner import run_mission
    rounds = 3 if quick else 7
    n = 600 if quick else 1500                      # steps per slice, from the start of seed 1
    plain, swarm = FireEnv(scn), FireEnv(scn, share="swarm")
    flat = CentralisedFireEnv(scenario=scn, flatten=True)
    policy, replay, replay_swarm = PlannerPolicy(plain), _Replay(plain), _Replay(swarm)
    replay_flat = _Replay(flat, flat=True)
    n_agents = len(plain.possible_agents)
    slices = {
        "env steps, MSCIDC policy": lambda: _steps(plain, n, policy),
        "env steps, sampled actions": lambda: _steps(plain, n, replay),
        "env steps, share=swarm": lambda: _steps(swarm, n, replay_swarm),
        "gymnasium flat wrapper steps": lambda: _steps(flat, n, replay_flat),
        "per-tick runner (python engine)": lambda: _engine(scn, 1, float(n), "python"),
        "single env, sampled (agent-steps)": lambda: n_agents * _steps(plain, n, replay),
        **_batch_slices(scn, n),
    }
    _engine(scn, 1, 5.0)                            # warm-up: compilation outside the clock
    for fn in slices.values():
        fn()
    rates = {name: [] for name in slices}
    engine = []
    for _ in range(rounds):
        engine.append(_engine(scn, 1, float(n)))
        for name, fn in slices.items():
            rates[name].append(fn())
    # the whole mission through the env, once: the same mission as in-process
    env = FireEnv(scn)
    planner = _steps_to_end(env, PlannerPolicy(env))     # it books its repulsion counts
    same = env.mission_result(planner).to_dict() == run_mission(scn, "MSCIDC", None, 1).to_dict()
    return [_figure(name, r, engine, rounds, n, n_agents, same) for name, r in rates.items()]


def _figure(name, r, engine, rounds, n, n_agents, same) -> Figure:
    """Per-agent figures (the batch's, the single env's agent-steps) beside the engine's
    agent-ticks, the rest beside its ticks; the ratio is the median per-round one."""
    per_agent = "agent" in name or "batch" in name or "vector" in name
    eng = [e * n_agents for e in engine] if per_agent else engine
    ratio = statistics.median(x / e for x, e in zip(r, eng))
    unit = "agent-steps/s" if per_agent else ("ticks/s" if "runner" in name else "steps/s")
    note = (f"median of {rounds} slices alternated with the engine's; median per-slice ratio "
            f"x{ratio:.2f}")
    if "MSCIDC" in name:
        note += f"; whole mission seed 1 through the env = in-process: {same}"
    label = "compiled engine, agent-ticks/s" if per_agent else "compiled engine, ticks/s"
    return Figure(name, statistics.median(r), unit, statistics.median(eng), label + ", same rounds",
                  note)


def _steps_to_end(env, policy):
    """Fly seed 1 to its end with ``policy``; returns the planner that flew it."""
    obs, _ = env.reset(seed=1)
    policy.reset()
    while env.agents:
        obs, *_ = env.step(policy(obs))
    return policy.planner
