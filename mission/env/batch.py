"""B missions of one scenario stepped in one compiled call: the batched environment (docs/env.md,
"The batched environment").

Each sub-env is a ``FireEnv`` (its reset, seeding, world and resource policy are FireEnv's own);
what is batched is the step.  ``batch_step`` loops over the B sub-envs' records and, for each,
runs what ``FireEnv.step`` runs, in the same order, with the same compiled functions: the resource
policy's errands (``mission.planner.resources``), one world tick (``engine.world_tick``), the
detections and the Sec. II-F objective (``engine.detect_fires``, ``objective_value``), the
reward, terminated and truncated.  Sub-envs share nothing writable and each draws its sensor noise
from its own Generator, so sub-env b is FireEnv's mission of its seed bit for bit whatever the
threads (tests/test_batch_env.py).  Observations are built after the call, for all B at once, by
FireEnv's own ``spaces.fleet_arrays``.

Arrays have a leading axis B and an agent axis in number order: ``obs``: key -> (B, n, ...);
actions {"p_ref": (B, n, 2), "v_ff": (B, n, 2), "spray": (B, n)} (position mode) or {"v": (B, n,
2), "spray": (B, n)} (velocity); rewards, terminations, truncations, infos: (B,).  Autoreset,
Gymnasium's next-step mode: the step after the one that ends sub-env b resets it (its next seed
from its own generator), ignores its action and returns its first observation with reward 0;
``mission_result(b)`` between the two gives the mission.
"""
from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numba
import numpy as np
from numba import njit
from numba.typed import List

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.env import spaces as S  # noqa: E402
from mission.env.parallel import FireEnv, env_tick  # noqa: E402
from mission.link import engine  # noqa: E402
from mission.link.runner import MissionResult, observation_of  # noqa: E402
from vehicle_sim.scenario import Scenario, load_scenario  # noqa: E402
from vehicle_sim.seam import Observation  # noqa: E402

__all__ = ["BatchFireEnv", "BatchPlannerPolicy", "batch_step"]

_POS = engine.OBS_FIELDS.index("p")


# The records of the sub-envs, one typed-list item (world record, sense Generator, resource-policy
# state, observation arrays) per sub-env.  Made and written by compiled functions: numba compiles
# a typed list's Python-side methods per item type on first use, uncached (seconds every start).
@njit(cache=True)
def _records(rec, n):
    """A typed list of n copies of ``rec``, for ``_put`` to overwrite."""
    out = List()
    for _ in range(n):
        out.append(rec)
    return out


@njit(cache=True)
def _put(records, b, rec):
    records[b] = rec


@njit(cache=True, nogil=True)
def batch_step(records, ks, wp, pp, p_ref, v_ff, spray, active, detect, J, w, cap, reward, done,
               capped, burning, lo, hi):
    """FireEnv.step for each active sub-env b in [lo, hi), on its records (``records[b]``: world
    record, sense Generator, resource-policy state, observation arrays), in place: ``ks``,
    ``J``, ``detect`` and the outputs ``reward``, ``done``, ``capped``, ``burning`` (fires still
    burning).  ``p_ref``, ``v_ff``, ``spray``: (B, n, ...) commands, rounded to float32 in place
    as the seam does.  Releases the GIL: threads may step disjoint ranges."""
    for b in range(lo, hi):
        reward[b], done[b], capped[b] = 0.0, False, False
        if not active[b]:
            continue
        W, rng, pol, o = records[b]
        k, J_new = env_tick(W, ks[b], rng, pol, o, wp, pp, p_ref[b], v_ff[b], spray[b], detect[b],
                            w)
        ks[b], reward[b], J[b] = k, J[b] - J_new, J_new
        done[b] = not W.burning.any()
        capped[b] = k * wp.dt >= cap - 1e-9 and not done[b]
        burning[b] = W.burning.sum()


class BatchFireEnv:
    """``num_envs`` sub-envs, each ``FireEnv(scenario, method, swarm_sizes, mode, share,
    time_cap_s=time_cap_s)``; see the module docstring for the arrays."""

    def __init__(self, num_envs: int, scenario: Scenario | str | None = None,
                 method: str = "MSCIDC", swarm_sizes: list[int] | None = None,
                 mode: str = "position", share: str = "none", time_cap_s: float | None = None,
                 threads: int | None = None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.envs = [FireEnv(scn, method, swarm_sizes, mode, share, None, time_cap_s)
                     for _ in range(int(num_envs))]
        e0 = self.envs[0]
        self.num_envs, self.scenario, self.mode, self.share = int(num_envs), scn, mode, share
        self.possible_agents = list(e0.possible_agents)
        self.n_agents = len(self.possible_agents)
        self.time_cap_s = e0.time_cap_s
        self.single_observation_space = e0.observation_space(self.possible_agents[0])
        self.single_action_space = e0.action_space(self.possible_agents[0])
        self._w, self._pp, self._wp = e0._w, e0._pp, None
        self._obs = None                                    # (B, ...) per OBS_FIELDS, at reset
        self._entry = None                                  # batch_step's entry point
        self.threads = _threads(threads, self.num_envs)
        # contiguous chunks of sub-envs, four per thread (at least one sub-env each)
        parts = min(self.num_envs, 4 * self.threads) if self.threads > 1 else 1
        edges = np.linspace(0, self.num_envs, parts + 1).round().astype(int)
        self._chunks = list(zip(edges[:-1].tolist(), edges[1:].tolist()))
        self._pool = (ThreadPoolExecutor(self.threads - 1, thread_name_prefix="swarmfire-batch")
                      if self.threads > 1 else None)
        B = self.num_envs
        self._ks = np.zeros(B, dtype=np.int64)
        self._J = np.zeros(B)
        self._detect = np.full((B, scn.n_fires), np.nan)
        self._reward, self._burning = np.zeros(B), np.zeros(B, dtype=np.int64)
        self._term, self._trunc = np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)
        self.episodes = np.zeros(B, dtype=np.int64)        # resets per sub-env (policies watch it)
        self.seeds = np.zeros(B, dtype=np.int64)           # the mission seed of each sub-env

    # -- reset ----------------------------------------------------------------------------------
    def reset(self, seed=None, options: dict | None = None):
        """``seed``: None (each sub-env draws its next mission seed from its own generator), an
        int s (sub-env b flies mission seed s + b, Gymnasium's vector convention) or a sequence
        of B ints / Nones.  ``options={"reset_mask": (B,) bool}`` resets only those sub-envs."""
        seeds, mask = self._seeds_of(seed), self._mask_of(options)
        for b in np.flatnonzero(mask):
            self.envs[b].reset(seed=seeds[b])
            self._load(int(b))
        self._term[mask] = False
        self._trunc[mask] = False
        return self._fleet(), self._infos()

    def _mask_of(self, options: dict | None) -> np.ndarray:
        """The sub-envs a reset resets: all, or ``options["reset_mask"]`` (checked)."""
        if not options or "reset_mask" not in options:
            return np.ones(self.num_envs, dtype=bool)
        mask = np.asarray(options["reset_mask"])
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(f"options['reset_mask'] must be a ({self.num_envs},) bool array, "
                             f"got {mask!r}")
        if self._obs is None and not mask.all():
            raise ValueError("the first reset must reset every sub-env (reset_mask all true)")
        return mask

    def autoreset_seed(self, b: int) -> int | None:
        """The seed sub-env b's autoreset passes to ``FireEnv.reset``: None, i.e. FireEnv's rule
        (the next seed from its own generator).  FireVectorEnv overrides it with Gymnasium's."""
        return None

    def _seeds_of(self, seed) -> list:
        B = self.num_envs
        if seed is None:
            return [None] * B
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + b for b in range(B)]
        seeds = list(seed)
        if len(seeds) != B or not all(s is None or (isinstance(s, (int, np.integer))
                                                    and not isinstance(s, bool)) for s in seeds):
            raise ValueError(f"seed must be None, an int or {B} ints (one per sub-env), got "
                             f"{seed!r}")
        return [None if s is None else int(s) for s in seeds]

    def _load(self, b: int) -> None:
        """Sub-env b's records after its FireEnv.reset, into the batch (its detection times stay
        the env's own array: a row view of the batch's)."""
        e = self.envs[b]
        first = self._obs is None
        if first:
            self._obs = tuple(np.zeros((self.num_envs, *x.shape), dtype=x.dtype)
                              for x in engine.obs_arrays(e.seam))
            self._wp = e._wp
        for row, x in zip(self._obs, engine.obs_arrays(e.seam)):
            row[b] = x
        rec = (e._W, e.world._rng, e._pol, tuple(row[b] for row in self._obs))
        if first:
            self._records = _records(rec, self.num_envs)
        _put(self._records, b, rec)
        self._ks[b] = e.world._k
        self._detect[b] = e.detect
        e.detect = self._detect[b]
        self._J[b] = e._J
        self._burning[b] = int(e.world.fires.burning.sum())
        self.episodes[b] += 1
        self.seeds[b] = e.setup.seed

    # -- step -----------------------------------------------------------------------------------
    def step(self, actions: dict):
        if self._obs is None:
            raise RuntimeError("step() before reset()")
        p_ref, v_ff, spray = self._commands(actions)
        resetting = self._term | self._trunc               # next-step autoreset
        args = (self._records, self._ks, self._wp, self._pp, p_ref, v_ff, spray, ~resetting,
                self._detect, self._J, self._w, float(self.time_cap_s), self._reward, self._term,
                self._trunc, self._burning)
        self._run(args)
        for b in np.flatnonzero(resetting):
            self.envs[b].reset(seed=self.autoreset_seed(int(b)))
            self._load(int(b))
        return (self._fleet(), self._reward.copy(), self._term.copy(), self._trunc.copy(),
                self._infos())

    def _run(self, args) -> None:
        """``batch_step`` over the sub-envs in chunks that ``threads`` threads take in turn (the
        calling thread one of them; a thread the machine does not schedule for a while delays
        only its current chunk).  Its compiled entry point is called directly: that skips the
        dispatcher's per-call typing of the nested records (about 1.5 ms a call at B = 64)."""
        if self._entry is None:
            batch_step(*args, 0, self.num_envs)           # compiles or loads it
            sig = tuple(numba.typeof(a) for a in (*args, 0, self.num_envs))
            self._entry = batch_step.overloads[sig].entry_point
            return
        if self._pool is None:
            self._entry(*args, 0, self.num_envs)
            return
        chunks, entry = self._chunks, self._entry
        turn = itertools.count()                         # next() is atomic under the GIL

        def work():
            c = next(turn)
            while c < len(chunks):
                entry(*args, *chunks[c])
                c = next(turn)

        jobs = [self._pool.submit(work) for _ in range(self.threads - 1)]
        work()
        for job in jobs:
            job.result()

    def _commands(self, actions: dict):
        """(p_ref, v_ff, spray) buffers from the action arrays, checked: a missing key, a wrong
        shape or a non-finite value is refused naming it (and the first bad sub-env and agent)."""
        B, n = self.num_envs, self.n_agents
        keys = S.ACTION_KEYS[self.mode]
        if not isinstance(actions, dict) or set(actions) != set(keys):
            got = sorted(actions) if isinstance(actions, dict) else type(actions).__name__
            raise ValueError(f"{self.mode} actions must be a dict with keys {list(keys)} of "
                             f"(B, n, ...) arrays, got {got}")
        vecs = [_checked(actions[k], k, (B, n, 2), self.possible_agents) for k in keys[:-1]]
        spray = _checked(actions["spray"], "spray", (B, n), self.possible_agents) != 0.0
        if self.mode == "velocity":                        # spaces.commands' setpoint
            v = vecs[0]
            return self._obs[_POS] + v * (0.5 * self.envs[0].physics.planner_dt_s), v, spray
        return vecs[0], vecs[1], spray

    # -- observations and infos -----------------------------------------------------------------
    def _fleet(self) -> dict[str, np.ndarray]:
        stacked = SimpleNamespace(t=self._ks * self._wp.dt,
                                  **{k: x.copy() for k, x in zip(engine.OBS_FIELDS, self._obs)})
        e = self.envs[0]
        self.fleet_obs = S.fleet_arrays(stacked, e.physics.gamma, self.share, e._swarm_rows,
                                        e.features)
        return self.fleet_obs

    def _infos(self) -> dict[str, np.ndarray]:
        return {"objective": self._J.copy(),
                "fires_detected": np.sum(~np.isnan(self._detect), axis=1),
                "fires_burning": self._burning.copy(), "t": self._ks * self._wp.dt}

    def by_agent(self, fleet: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        """The batch's observations keyed as PettingZoo's: agent -> key -> (B, ...)."""
        return {a: {key: arr[:, k] for key, arr in fleet.items()}
                for k, a in enumerate(self.possible_agents)}

    def from_agents(self, actions: dict[str, dict]) -> dict[str, np.ndarray]:
        """PettingZoo-keyed actions (agent -> key -> (B, ...)) as the batch's arrays."""
        try:
            keys = actions[self.possible_agents[0]].keys()
            return {key: np.stack([np.asarray(actions[a][key]) for a in self.possible_agents],
                                  axis=1) for key in keys}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"actions must map every agent to its (B, ...) arrays: "
                             f"{type(exc).__name__}: {exc}") from None

    def state(self) -> np.ndarray:
        """(B, state size): each sub-env's ``FireEnv.state()``."""
        if self._obs is None:
            raise RuntimeError("state() before reset()")
        return S.flat(self.fleet_obs, tuple(self.single_observation_space.keys()))

    # -- per sub-env ----------------------------------------------------------------------------
    def seam(self, b: int) -> Observation:
        """Sub-env b's current observation as the seam's (what a planner is given)."""
        e = self.envs[b]
        return observation_of(float(self._ks[b] * self._wp.dt), tuple(x[b] for x in self._obs),
                              e.world)

    def mission_result(self, b: int, planner=None) -> MissionResult:
        """Sub-env b's mission as ``run_mission`` reports it (``FireEnv.mission_result``): call it
        after the step that ended b, before the next step autoresets it."""
        e = self.envs[b]
        e.world._k = int(self._ks[b])
        e.world.t = e.world._k * e.physics.physics_dt_s
        return e.mission_result(planner)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        for e in self.envs:
            e.close()


def _threads(threads: int | None, num_envs: int) -> int:
    """The threads that step the batch: by default one per core this process may use."""
    if threads is None:
        threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
            (os.cpu_count() or 1)
    elif isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive integer or None, got {threads!r}")
    return max(1, min(int(threads), num_envs))


def _checked(x, key: str, shape: tuple, agents: list[str]) -> np.ndarray:
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action {key!r} is not numeric: {exc}") from None
    if a.shape != shape:
        raise ValueError(f"action {key!r} must have shape {shape} (sub-envs, agents"
                         f"{', 2' if len(shape) == 3 else ''}), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        b, k = np.argwhere(bad)[0][:2]
        raise ValueError(f"action {key!r} of sub-env {b}, agent {agents[k]!r} is not finite: "
                         f"{a[b, k]!r}")
    return a


class BatchPlannerPolicy:
    """The sub-envs' own mission planners (MSCIDC, a DFC baseline) as a policy of the batch:
    ``actions = policy()`` after each reset or step.  Each sub-env's planner is the one its
    in-process mission flies (``MissionSetup.start`` of its seed), rebuilt when the sub-env
    resets; it is given the sub-env's seam observation.  A Python call per sub-env and step: a
    reference and a baseline, not the fast path.  Position mode only."""

    def __init__(self, env: BatchFireEnv):
        if env.mode != "position":
            raise ValueError("BatchPlannerPolicy needs position mode (the planners command "
                             f"setpoints), got mode={env.mode!r}")
        self.env = env
        self.planners = [None] * env.num_envs
        self._episode = np.zeros(env.num_envs, dtype=np.int64)

    def __call__(self) -> dict[str, np.ndarray]:
        env = self.env
        B, n = env.num_envs, env.n_agents
        p_ref, v_ff, spray = np.zeros((B, n, 2)), np.zeros((B, n, 2)), np.zeros((B, n), bool)
        for b in range(B):
            if self._episode[b] != env.episodes[b]:        # a new mission in sub-env b
                self.planners[b], _, _ = env.envs[b].setup.start()
                self._episode[b] = env.episodes[b]
            cmd = self.planners[b].step(env.seam(b))
            p_ref[b], v_ff[b], spray[b] = cmd.p_ref, cmd.v_ff, cmd.spray
        return {"p_ref": p_ref, "v_ff": v_ff, "spray": spray}
