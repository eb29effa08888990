"""The batched environment (mission/env/batch.py, mission/env/vector.py; docs/env.md): B missions
stepped in one compiled call equal B single FireEnv / CentralisedFireEnv missions bit for bit
(observations, rewards, terminations, truncations, infos), across next-step autoresets, on the
paper and the realistic scenario and for any number of threads; the Gymnasium vector API (batched
spaces, seeding, autoreset mode, reset_mask, make_vec, a vector wrapper); the planners per sub-env;
bad input refused by name."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("pettingzoo")
import gymnasium  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402
from gymnasium.vector.utils import batch_space  # noqa: E402

from mission.env import (BatchFireEnv, BatchPlannerPolicy, CentralisedFireEnv, FireEnv,  # noqa: E402
                         FireVectorEnv)
from mission.link.runner import run_mission  # noqa: E402
from vehicle_sim.scenario import load_scenario  # noqa: E402

pytestmark = [pytest.mark.filterwarnings("ignore:.*Box (action|observation) space:UserWarning")]


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


@pytest.fixture(scope="module")
def realistic():
    from mission.bench.realistic import realistic_scenario_path
    return load_scenario(realistic_scenario_path())


def _actions(rng, B, n, mode, width, spray_p=0.5):
    spray = (rng.random((B, n)) < spray_p).astype(int)
    if mode == "velocity":
        return {"v": rng.uniform(-12.0, 12.0, (B, n, 2)), "spray": spray}
    return {"p_ref": rng.uniform(0.0, width, (B, n, 2)), "v_ff": rng.uniform(-5.0, 5.0, (B, n, 2)),
            "spray": spray}


def _single_action(act, b, k, mode):
    keys = ("v",) if mode == "velocity" else ("p_ref", "v_ff")
    out = {key: act[key][b, k] for key in keys}
    out["spray"] = int(act["spray"][b, k])
    return out


def _assert_same(batch, fleet, infos, b, obs, info, env=None):
    """Row b of the batch's arrays is the single env's per-agent observation and info.  With
    ``env``: against its stacked arrays (``FireEnv.fleet_obs``, whose rows the per-agent
    observations are, tests/test_env.py), the cheaper check used on every step."""
    if env is not None:
        assert env.fleet_obs.keys() == fleet.keys()
        for key, want in env.fleet_obs.items():
            assert fleet[key][b].dtype == want.dtype, key
            assert np.array_equal(fleet[key][b], want, equal_nan=True), (b, key)
    else:
        for k, agent in enumerate(batch.possible_agents):
            assert obs[agent].keys() == fleet.keys()
            for key, want in obs[agent].items():
                got = fleet[key][b, k]
                assert got.dtype == np.asarray(want).dtype, key
                assert np.array_equal(got, want, equal_nan=True), (b, agent, key, got, want)
    for key, want in info["uav_0"].items():
        assert infos[key][b] == want, (b, key)


def _fly_against_singles(scn, seeds, steps, cap, mode="position", share="none", threads=None,
                         spray_p=0.5):
    """Step a batch of len(seeds) and one FireEnv per seed with the same actions; compare every
    step.  The singles reset themselves (FireEnv.reset(), the next seed) where the batch
    autoresets.  Returns the number of episode ends seen."""
    B = len(seeds)
    batch = BatchFireEnv(B, scn, mode=mode, share=share, time_cap_s=cap, threads=threads)
    singles = [FireEnv(scn, mode=mode, share=share, time_cap_s=cap) for _ in seeds]
    fleet, infos = batch.reset(seed=seeds)
    for b, (env, s) in enumerate(zip(singles, seeds)):
        _assert_same(batch, fleet, infos, b, *env.reset(seed=s))
    rng = np.random.default_rng(7)
    ends = 0
    for _ in range(steps):
        act = _actions(rng, B, batch.n_agents, mode, scn.width_m, spray_p)
        fleet, rew, term, trunc, infos = batch.step(act)
        for b, env in enumerate(singles):
            if not env.agents:                               # the batch autoresets sub-env b
                assert rew[b] == 0.0 and not term[b] and not trunc[b]
                _assert_same(batch, fleet, infos, b, *env.reset())
                continue
            acts = {a: _single_action(act, b, k, mode) for k, a in enumerate(env.possible_agents)}
            obs, r, te, tr, info = env.step(acts)
            assert (r["uav_0"], te["uav_0"], tr["uav_0"]) == (rew[b], term[b], trunc[b]), b
            end = te["uav_0"] or tr["uav_0"]
            _assert_same(batch, fleet, infos, b, obs, info, None if end else env)
            ends += bool(end)
    batch.close()
    return ends


def test_batch_of_seeds_is_the_single_missions_paper(paper):
    """Three seeds, random position actions, a 25 s cap: two episodes each, autoreset between."""
    assert _fly_against_singles(paper, [1, 2, 30], steps=40, cap=25.0) == 3


def test_batch_velocity_mode_and_swarm_share(paper):
    assert _fly_against_singles(paper, [5, 6], steps=24, cap=20.0, mode="velocity",
                                share="swarm") == 2


def test_batch_of_seeds_is_the_single_missions_realistic(realistic):
    """Resources and wind on: tanks emptied by spraying, the resource policy's errands, refills."""
    assert _fly_against_singles(realistic, [3, 4], steps=260, cap=240.0, spray_p=0.9) == 2


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.integers(0, 2**31 - 2), min_size=1, max_size=4),
       st.sampled_from(["position", "velocity"]), st.integers(1, 3))
def test_any_seeds_any_threads_are_the_single_missions(paper, seeds, mode, threads):
    """Property: any seeds (repeats allowed), either action mode, 1-3 threads, across one
    autoreset (a 4 s cap, 6 steps)."""
    ends = _fly_against_singles(paper, seeds, steps=6, cap=4.0, mode=mode, threads=threads)
    assert ends == len(seeds)


def test_batch_realistic_exercises_the_resource_policy(realistic):
    batch = BatchFireEnv(2, realistic, time_cap_s=300.0)
    fleet, _ = batch.reset(seed=[1, 2])
    hold = {"p_ref": fleet["p"].copy(), "v_ff": np.zeros_like(fleet["p"]),
            "spray": np.ones(fleet["p"].shape[:2])}
    docked = set()
    for _ in range(300):
        fleet, *_ = batch.step(hold)
        docked.update(np.unique(fleet["docked"]).tolist())
    assert 1.0 in docked                                     # refilling at a source
    assert all(env.world.refills.sum() > 0 for env in batch.envs)


def test_threads_do_not_change_the_result(paper):
    """Sub-envs share nothing writable: 1, 2 or 3 threads give the same batch bit for bit."""
    runs = []
    for threads in (1, 2, 3):
        batch = BatchFireEnv(5, paper, time_cap_s=15.0, threads=threads)
        assert batch.threads == threads
        fleet, _ = batch.reset(seed=11)
        rng = np.random.default_rng(3)
        got = []
        for _ in range(20):
            fleet, rew, term, trunc, infos = batch.step(_actions(rng, 5, batch.n_agents,
                                                                 "position", paper.width_m))
            got.append((fleet["p"].copy(), fleet["T"].copy(), rew, term, trunc,
                        infos["objective"]))
        batch.close()
        runs.append(got)
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            for x, y in zip(a, b):
                assert np.array_equal(x, y)


def _planners_through_batch(scn, method, seeds, cap):
    batch = BatchFireEnv(len(seeds), scn, method=method, time_cap_s=cap)
    policy = BatchPlannerPolicy(batch)
    batch.reset(seed=seeds)
    results = {}
    for _ in range(21_601):                                  # the paper's cap in planner periods
        _, _, term, trunc, _ = batch.step(policy())
        for b in np.flatnonzero(term | trunc):
            results.setdefault(int(b), batch.mission_result(b, policy.planners[b]).to_dict())
        if len(results) == len(seeds):
            break
    batch.close()
    for b, s in enumerate(seeds):
        assert results[b] == run_mission(scn, method, None, s, time_cap_s=cap).to_dict(), b


@pytest.mark.parametrize("method", ["MSCIDC", "OMS-DFC"])
def test_planners_per_sub_env_fly_the_in_process_missions(paper, method):
    """A planner per sub-env (BatchPlannerPolicy) flies each seed's whole in-process mission; the
    sub-env that ends first autoresets and flies on while the other finishes."""
    _planners_through_batch(paper, method, [1, 2], None)


# -- the Gymnasium vector env ---------------------------------------------------------------------
@pytest.mark.parametrize("flatten", [True, False])
def test_vector_env_is_the_centralised_env(paper, flatten):
    """Sub-env i of FireVectorEnv is CentralisedFireEnv of seed s + i, step for step, with the same
    actions; its spaces are Gymnasium's batch_space of the single env's."""
    B, cap = 3, 12.0
    venv = FireVectorEnv(B, flatten=flatten, scenario=paper, time_cap_s=cap)
    singles = [CentralisedFireEnv(flatten=flatten, scenario=paper, time_cap_s=cap)
               for _ in range(B)]
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.single_observation_space == singles[0].observation_space
    assert venv.single_action_space == singles[0].action_space
    assert venv.observation_space == batch_space(singles[0].observation_space, B)
    assert venv.action_space == batch_space(singles[0].action_space, B)
    obs, info = venv.reset(seed=20)
    assert info["seed"].tolist() == [20, 21, 22] and info["_seed"].all()
    assert venv.observation_space.contains(obs)
    want = [env.reset(seed=20 + i) for i, env in enumerate(singles)]
    _assert_vector_row(obs, info, [w[0] for w in want], [w[1] for w in want], flatten)
    venv.action_space.seed(5)
    for step in range(int(cap) + 1):
        act = venv.action_space.sample()
        obs, rew, term, trunc, info = venv.step(act)
        assert venv.observation_space.contains(obs)
        if step == int(cap):                                 # the step after the cap: autoreset
            assert not rew.any() and not term.any() and not trunc.any()
            assert (info["t"] == 0.0).all()
            continue
        rows = [_row(act, i, flatten) for i in range(B)]
        got = [env.step(a) for env, a in zip(singles, rows)]
        assert rew.tolist() == [g[1] for g in got]
        assert term.tolist() == [g[2] for g in got] and trunc.tolist() == [g[3] for g in got]
        _assert_vector_row(obs, info, [g[0] for g in got], [g[4] for g in got], flatten)
    assert trunc.dtype == bool and rew.dtype == np.float64
    venv.close()


def _row(act, i, flatten):
    if flatten:
        return act[i]
    return {a: {k: v[i] for k, v in d.items()} for a, d in act.items()}


def _assert_vector_row(obs, info, want_obs, want_info, flatten):
    for i, (wo, wi) in enumerate(zip(want_obs, want_info)):
        if flatten:
            assert np.array_equal(obs[i], wo)
        else:
            for a, d in wo.items():
                for k, v in d.items():
                    assert np.array_equal(obs[a][k][i], v), (i, a, k)
        for key in ("objective", "fires_detected", "fires_burning", "t"):
            assert info[key][i] == wi[key] and info[f"_{key}"][i]


def test_vector_env_seeding(paper):
    venv = FireVectorEnv(2, flatten=True, scenario=paper, time_cap_s=5.0)
    a, ia = venv.reset(seed=[8, 3])
    b, ib = venv.reset(seed=[8, 3])
    assert ia["seed"].tolist() == [8, 3] and np.array_equal(a, b)
    c, _ = venv.reset(seed=[3, 8])
    assert np.array_equal(c[0], a[1]) and np.array_equal(c[1], a[0])
    venv.reset(seed=7)
    _, i1 = venv.reset()
    venv.reset(seed=7)
    _, i2 = venv.reset()                  # without a seed: each sub-env's next, from its last one
    assert i1["seed"].tolist() == i2["seed"].tolist()
    want = [int(np.random.default_rng(s).integers(0, 2**31 - 1)) for s in (7, 8)]
    assert i1["seed"].tolist() == want    # CentralisedFireEnv.reset()'s rule per sub-env
    venv.close()


def test_vector_env_is_gymnasiums_sync_vector_env(paper):
    """Gymnasium's own vector implementation of the single env (SyncVectorEnv of
    CentralisedFireEnv, next-step autoreset) is the reference: the same observations, rewards,
    flags and infos (seeds at the resets included) step for step, across two autoresets."""
    from gymnasium.utils.env_checker import data_equivalence
    from gymnasium.vector import SyncVectorEnv
    B, cap = 3, 5.0
    ours = FireVectorEnv(B, flatten=True, scenario=paper, time_cap_s=cap)
    ref = SyncVectorEnv([lambda: CentralisedFireEnv(flatten=True, scenario=paper, time_cap_s=cap)
                         for _ in range(B)], autoreset_mode=AutoresetMode.NEXT_STEP)
    assert ours.observation_space == ref.observation_space
    assert ours.action_space == ref.action_space
    got, want = ours.reset(seed=40), ref.reset(seed=40)
    assert data_equivalence(got, want, exact=True)
    ours.action_space.seed(2)
    for _ in range(13):                           # 5 steps, autoreset, 5 steps, autoreset, ...
        act = ours.action_space.sample()
        got, want = ours.step(act), ref.step(act)
        assert data_equivalence(got, want, exact=True), (got[1:], want[1:])
    ours.close()
    ref.close()


def test_vector_env_reset_mask(paper):
    venv = FireVectorEnv(3, flatten=True, scenario=paper, time_cap_s=30.0)
    obs0, _ = venv.reset(seed=1)
    venv.action_space.seed(0)
    for _ in range(4):
        obs, *_ = venv.step(venv.action_space.sample())
    mask = np.array([False, True, False])
    obs2, info = venv.reset(seed=[None, 2, None], options={"reset_mask": mask})
    assert np.array_equal(obs2[1], obs0[1]) and info["t"].tolist() == [4.0, 0.0, 4.0]
    assert np.array_equal(obs2[[0, 2]], obs[[0, 2]])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": [1, 0, 1]})
    venv.close()


def test_make_vec_and_a_vector_wrapper(paper):
    """gymnasium.make_vec uses the vector entry point; Gymnasium's own episode statistics wrapper
    (which relies on next-step autoreset) reads the episodes' returns and lengths."""
    from gymnasium.wrappers.vector import RecordEpisodeStatistics
    venv = gymnasium.make_vec("swarmfire/Fire-v0", num_envs=2, flatten=True, time_cap_s=6.0)
    assert isinstance(venv.unwrapped, FireVectorEnv)
    env = RecordEpisodeStatistics(venv)
    env.reset(seed=4)
    env.action_space.seed(1)
    total = np.zeros(2)
    for _ in range(6):
        _, rew, term, trunc, info = env.step(env.action_space.sample())
        total += rew
    assert trunc.all() and "episode" in info
    assert np.allclose(info["episode"]["r"], total) and info["episode"]["l"].tolist() == [6, 6]
    env.close()


# -- bad input --------------------------------------------------------------------------------------
def test_bad_input_is_refused_by_name(paper):
    with pytest.raises(ValueError, match="num_envs"):
        BatchFireEnv(0, paper)
    with pytest.raises(ValueError, match="threads"):
        BatchFireEnv(2, paper, threads=0)
    with pytest.raises(ValueError, match="mode"):
        BatchFireEnv(2, paper, mode="thrust")
    batch = BatchFireEnv(2, paper, time_cap_s=10.0)
    with pytest.raises(RuntimeError, match="reset"):
        batch.step({})
    with pytest.raises(ValueError, match="seed"):
        batch.reset(seed=[1, 2, 3])
    fleet, _ = batch.reset(seed=1)
    n = batch.n_agents
    good = {"p_ref": np.zeros((2, n, 2)), "v_ff": np.zeros((2, n, 2)), "spray": np.zeros((2, n))}
    with pytest.raises(ValueError, match=r"'p_ref' must have shape \(2, 15, 2\)"):
        batch.step(dict(good, p_ref=np.zeros((2, n))))
    bad = good["v_ff"].copy()
    bad[1, 4, 0] = np.nan
    with pytest.raises(ValueError, match="'v_ff' of sub-env 1, agent 'uav_4' is not finite"):
        batch.step(dict(good, v_ff=bad))
    with pytest.raises(ValueError, match="keys"):
        batch.step({"p_ref": good["p_ref"]})
    with pytest.raises(ValueError, match="spray"):
        batch.step(dict(good, spray=np.zeros(2)))
    batch.close()
    venv = FireVectorEnv(2, flatten=True, scenario=paper, time_cap_s=10.0)
    venv.reset(seed=1)
    with pytest.raises(ValueError, match=r"shape \(2, 75\)"):
        venv.step(np.zeros((2, 74)))
    with pytest.raises(ValueError, match="render_mode"):
        FireVectorEnv(2, render_mode="rgb_array")
    venv.close()


def test_pettingzoo_keyed_batch(paper):
    """by_agent / from_agents: the PettingZoo keying of the same arrays."""
    batch = BatchFireEnv(2, paper, time_cap_s=10.0)
    fleet, _ = batch.reset(seed=2)
    per_agent = batch.by_agent(fleet)
    assert list(per_agent) == batch.possible_agents
    assert per_agent["uav_3"]["p"].shape == (2, 2)
    assert np.array_equal(per_agent["uav_3"]["P"], fleet["P"][:, 3])
    one = {"p_ref": np.ones((2, 2)), "v_ff": np.zeros((2, 2)), "spray": np.ones(2)}
    arrays = batch.from_agents({a: one for a in batch.possible_agents})
    assert arrays["p_ref"].shape == (2, batch.n_agents, 2)
    batch.step(arrays)
    with pytest.raises(ValueError, match="every agent"):
        batch.from_agents({"uav_0": one})
    assert batch.state().shape == (2, batch.envs[0].state_space.shape[0])
    batch.close()
