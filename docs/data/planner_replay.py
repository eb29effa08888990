"""The planner tick alone: CPU time per tick of ``mscidc_tick`` / ``dfc_tick`` replayed over a
recorded mission, its commands compared with the recording bit for bit (docs/performance.md,
session 8).

Record once (any checkout: the mission on the per-tick loop, every tick's observation and
commands and the planner's initial records, as plain arrays by field name), then replay in each
checkout to compare:

    PYTHONPATH=$PWD python docs/data/planner_replay.py record MSCIDC 1 /tmp/rec_mscidc.npz
    PYTHONPATH=$PWD python docs/data/planner_replay.py replay MSCIDC 1 /tmp/rec_mscidc.npz [reps]

(method: MSCIDC or a baseline, e.g. OMS-DFC; the paper scenario, or a scenario path as a fifth
argument to ``record``.)  It prints the minimum and median CPU time per tick over ``reps`` replays
(default 20) after one that compiles and is checked.
"""
import sys
import time

import numpy as np
from numba import njit

from mission.planner import baselines as B, common as c, mscidc as M, resources as res
from mission.planner.params import PlannerParams, tick_params
from mission.planner.swarm import Swarms
from vehicle_sim.scenario import load_scenario

RECORDS = {"V": c.Vehicles, "S": Swarms, "F": c.Fires, "pol": res.PolicyState}


def record(method, seed, out, path=None):
    from mission.link.runner import run_mission
    ticks, init = [], {}
    cls = M.MSCIDCPlanner if method == "MSCIDC" else B.DFCPlanner
    step0 = cls.step

    def step(self, obs):
        if not init:
            for name in RECORDS:
                rec = getattr(self, name, None)
                for f in (rec._fields if rec is not None else ()):
                    if isinstance(getattr(rec, f), np.ndarray):
                        init[f"init.{name}.{f}"] = getattr(rec, f).copy()
            init["rng"] = np.array(repr(self.rng.bit_generator.state))
        cmd = step0(self, obs)
        ticks.append((c.seen(obs), cmd))
        return cmd
    cls.step = step
    try:
        run_mission(load_scenario(path), method, None, seed, engine="python")
    finally:
        cls.step = step0
    arrays = {f"obs.{f}": np.array([getattr(s, f) for s, _ in ticks]) for f in c.Seen._fields}
    for f in ("p_ref", "v_ff", "spray"):
        arrays[f"cmd.{f}"] = np.array([getattr(cmd, f) for _, cmd in ticks])
    np.savez(out, scenario=np.array(str(path)), **arrays, **init)
    print(f"recorded {len(ticks)} ticks of {method} seed {seed} into {out}")


def _initial(z, name, fresh):
    """The recorded record ``name`` over a freshly built one (fields this checkout's record has
    and the recording lacks, e.g. work arrays, stay fresh)."""
    vals = {f: z[f"init.{name}.{f}"].copy() if f"init.{name}.{f}" in z else getattr(fresh, f)
            for f in fresh._fields}
    return type(fresh)(**vals)


@njit
def _seen(obs, i):
    """Tick ``i``'s observation: the recorded arrays, in ``c.Seen``'s field order."""
    t, p, v, T, dT, P, fc, fa, fb, al, fth, wk, bf, dk = obs
    return c.Seen(t[i], p[i], v[i], T[i], dT[i], P[i], fc[i], fa[i], fb[i], al[i], fth[i],
                  wk[i], bf[i], dk[i])


@njit
def _replay_mscidc(V, S, F, obs, rng, tp, pol, pp, P_ref, V_ff, Spray):
    for i in range(obs[0].shape[0]):
        M.mscidc_tick(V, S, F, _seen(obs, i), rng, tp, pol, pp, P_ref[i], V_ff[i], Spray[i])


@njit
def _replay_dfc(V, F, obs, walk, rng, tp, pol, pp, P_ref, V_ff, Spray):
    for i in range(obs[0].shape[0]):
        B.dfc_tick(V, F, _seen(obs, i), walk, rng, tp, pol, pp, P_ref[i], V_ff[i], Spray[i])


def replay(method, seed, src, reps=20):
    z = dict(np.load(src))
    path = str(z["scenario"])
    scn = load_scenario(None if path == "None" else path)
    prm = PlannerParams.from_scenario(scn)
    tp, pp = tick_params(prm), res.policy_params(prm.resources)
    obs = tuple(np.ascontiguousarray(z[f"obs.{f}"]) for f in c.Seen._fields)
    n_t, n = obs[1].shape[0], obs[1].shape[1]
    sizes = np.diff(z["init.S.bounds"]).tolist() if "init.S.bounds" in z else [n]
    times = []
    for rep in range(reps + 1):
        V = _initial(z, "V", c.vehicles(n))
        F = _initial(z, "F", c.fires(prm.n_fires, n, len(sizes)))
        pol = _initial(z, "pol", res.policy_state(n))
        rng = np.random.default_rng()
        rng.bit_generator.state = eval(str(z["rng"]))          # noqa: S307 (our own repr)
        out = (np.empty((n_t, n, 2)), np.empty((n_t, n, 2)), np.empty((n_t, n), dtype=np.bool_))
        t0 = time.process_time()
        if method == "MSCIDC":
            from mission.planner.swarm import swarms
            S = _initial(z, "S", swarms(sizes))
            _replay_mscidc(V, S, F, obs, rng, tp, pol, pp, *out)
        else:
            walk = B.WALK_CODES[method.split("-")[0]]
            _replay_dfc(V, F, obs, walk, rng, tp, pol, pp, *out)
        dt = time.process_time() - t0
        if rep == 0:
            same = all(np.array_equal(a, z[f"cmd.{f}"], equal_nan=True)
                       for a, f in zip(out, ("p_ref", "v_ff", "spray")))
            print(f"{method} seed {seed}: {n_t} ticks, commands equal the recording bit for bit: "
                  f"{same}")
        else:
            times.append(dt / n_t * 1e6)
    times.sort()
    print(f"{method} planner tick: min {times[0]:.2f} us, median {times[len(times) // 2]:.2f} us "
          f"per tick (CPU, {reps} replays)")


if __name__ == "__main__":
    mode, method, seed, f = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    if mode == "record":
        record(method, seed, f, sys.argv[5] if len(sys.argv) > 5 else None)
    else:
        replay(method, seed, f, int(sys.argv[5]) if len(sys.argv) > 5 else 20)
