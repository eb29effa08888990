"""The RL environment (mission/env, docs/env.md): PettingZoo's and Gymnasium's own API checks, the
seam planners flown through the env against the in-process runner bit for bit, the reward against
the Sec. II-F objective, seeding, truncation, the swarm share, velocity actions and bad input."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("pettingzoo")
from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from mission.env import CentralisedFireEnv, FireEnv, PlannerPolicy  # noqa: E402
from mission.env.objective import ObjectiveWeights, objective, quench_times  # noqa: E402
from mission.link.runner import run_mission  # noqa: E402
from vehicle_sim.scenario import ScenarioError, load_scenario  # noqa: E402


MAX_STEPS = 21_600                 # the paper scenario's time cap in planner periods

# Gymnasium's checker advises normalised Box bounds; the observation bounds are the physical ones
# (unbounded where the model is: positions, noisy temperatures) and the actions are in SI units.
pytestmark = [pytest.mark.filterwarnings("ignore:.*Box (action|observation) space:UserWarning"),
              pytest.mark.filterwarnings("ignore:.*alternative render modes:UserWarning")]


@pytest.fixture(scope="module")
def scn():
    return load_scenario()


def _episode(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    policy.reset()
    ret, steps = 0.0, 0
    while env.agents and steps < MAX_STEPS:
        obs, rew, term, trunc, _ = env.step(policy(obs))
        ret += rew["uav_0"]
        steps += 1
    return ret, steps


@pytest.mark.parametrize("method", ["MSCIDC", "OMS-DFC"])
def test_planner_through_env_is_the_in_process_mission(scn, method):
    """The mission's own planner, fed only the env's per-agent observations, flies the in-process
    mission of the same seed bit for bit (per-tick loop and compiled engine alike)."""
    env = FireEnv(scn, method=method)
    policy = PlannerPolicy(env)
    _, steps = _episode(env, policy, seed=1)
    got = env.mission_result(policy.planner).to_dict()
    for engine in ("python", "compiled"):
        assert got == run_mission(scn, method, None, 1, engine=engine).to_dict()
    assert got["completed"] and steps == round(got["sim_time_s"])


def test_return_is_the_drop_of_the_objective(scn):
    """Rewards telescope: the episode's return is J(0) - J(end) of Sec. II-F, with J(end) computed
    here from the mission's own result (burnt areas, detection and extinction times)."""
    env = FireEnv(scn)
    obs, info = env.reset(seed=2)
    j0 = info["uav_0"]["objective"]
    ret, _ = _episode(env, PlannerPolicy(env), seed=2)
    res = env.mission_result()
    w = ObjectiveWeights.from_scenario(scn)
    j_end = sum(w.w1 * f.burnt_area_m2 + w.w3 * (f.extinction_time_s - f.detection_time_s)
                for f in res.fires)
    assert j0 == pytest.approx(w.w2 * res.initial_area_m2, rel=1e-12)   # nothing seen at t = 0
    assert ret == pytest.approx(j0 - j_end, rel=1e-9)
    assert ret < 0                       # the fires grew before they were put out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(1.0, 1e6), st.one_of(st.none(), st.floats(0.0, 500.0)),
                          st.one_of(st.none(), st.floats(0.0, 500.0))), min_size=1, max_size=6),
       st.floats(0.0, 1000.0), st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(0.0, 200.0))
def test_objective_terms(fires, t, w1, w2, w3):
    """J = w1 (burnt, detected) + w2 (burnt, undetected) + w3 (quench time so far, detected);
    quench time never negative, never beyond t - detection, frozen at extinction."""
    burnt = np.array([f[0] for f in fires])
    det = np.array([np.nan if f[1] is None or f[1] > t else f[1] for f in fires])
    out = np.array([np.nan if f[2] is None or np.isnan(d) or f[2] < d or f[2] > t else f[2]
                    for f, d in zip(fires, det)])
    q = quench_times(t, det, out)
    seen = ~np.isnan(det)
    assert np.all(q >= 0.0) and np.all(q[~seen] == 0.0)
    assert np.all(q[seen] <= t - det[seen] + 1e-9)
    ended = seen & ~np.isnan(out)
    assert np.allclose(q[ended], out[ended] - det[ended])
    w = ObjectiveWeights(w1, w2, w3)
    want = w1 * burnt[seen].sum() + w2 * burnt[~seen].sum() + w3 * q.sum()
    assert objective(w, t, burnt, det, out) == pytest.approx(want, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("kw", [{}, {"mode": "velocity", "share": "swarm"}])
def test_parallel_api(scn, kw):
    parallel_api_test(FireEnv(scn, **kw), num_cycles=100)


def test_parallel_seed(scn):
    """PettingZoo's determinism check: same seed, same seeded action samples, same episode."""
    # 25 cycles, not 100: the check's cost is PettingZoo's element-wise allclose over every
    # agent's dict (100 cycles: 17 s, 3 of them ours); tests/test_batch_env.py checks whole
    # missions bit for bit against FireEnv, and test_planner_through_env_* against run_mission
    parallel_seed_test(lambda: FireEnv(scn, share="swarm"), num_cycles=25)


def test_state_is_the_flat_fleet_observation(scn):
    env = FireEnv(scn)
    obs, _ = env.reset(seed=4)
    flat = CentralisedFireEnv(scenario=scn, flatten=True)
    want, _ = flat.reset(seed=4)
    state = env.state()
    assert state in env.state_space
    np.testing.assert_array_equal(state, want)


def test_human_render_draws_without_a_window(scn):
    """render_mode="human" under the headless Agg backend: draws every step, closes cleanly."""
    import matplotlib
    matplotlib.use("Agg")
    env = FireEnv(scn, render_mode="human", time_cap_s=2.0)
    env.reset(seed=1)
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env._fig is not None and env._fig.axes
    env.close()
    assert env._fig is None


@pytest.mark.parametrize("kw", [{}, {"flatten": True},
                                {"flatten": True, "mode": "velocity", "share": "swarm"}])
def test_gymnasium_check_env(scn, kw):
    check_env(CentralisedFireEnv(scenario=scn, **kw), skip_render_check=True)


def test_flat_layout(scn):
    """flatten=True: per UAV in number order, Gymnasium's own flattening of its observation; the
    flat action row of UAV k is [p_ref, v_ff, spray > 0.5]."""
    from gymnasium import spaces
    env = CentralisedFireEnv(scenario=scn, flatten=True, share="swarm")
    flat, _ = env.reset(seed=3)
    per = env.par._observations()
    want = np.concatenate([spaces.flatten(env.par.observation_space(a), per[a])
                           for a in env.par.possible_agents])
    np.testing.assert_array_equal(flat, want)
    act = np.tile([1000.0, 2000.0, 1.0, -1.0, 0.7], len(env.agents))
    act[5 * 14 + 4] = 0.2
    cmd = env._actions(act)
    assert cmd["uav_14"]["spray"] == 0 and cmd["uav_0"]["spray"] == 1
    np.testing.assert_array_equal(cmd["uav_3"]["p_ref"], [1000.0, 2000.0])
    np.testing.assert_array_equal(cmd["uav_3"]["v_ff"], [1.0, -1.0])


def test_gymnasium_make(scn):
    """The wrapper is registered: gymnasium.make builds it, and check_env can then also try the
    other render modes through the spec."""
    import gymnasium
    from mission.env import ENV_ID
    env = gymnasium.make(ENV_ID, scenario=scn, flatten=True, render_mode="rgb_array")
    check_env(env.unwrapped)
    obs, info = env.reset(seed=5)
    assert info["seed"] == 5 and obs.shape == env.observation_space.shape
    env.close()


def test_render_rgb_array(scn):
    env = CentralisedFireEnv(scenario=scn, render_mode="rgb_array")
    check_env(env)
    env.reset(seed=1)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    grey = (img[..., 0] == img[..., 1]) & (img[..., 1] == img[..., 2])
    assert not grey.all()                # the swarms' colours are drawn
    assert FireEnv(scn).render() is None


def test_reset_seed_is_the_mission_seed(scn):
    """reset(seed=s) twice gives the same start; reset() continues a stream set by the seed."""
    env = FireEnv(scn)

    def next_seeds():
        out = []
        for _ in range(3):
            env.reset()
            out.append(env.setup.seed)
        return out

    a, _ = env.reset(seed=7)
    seeds_a = next_seeds()
    b, _ = env.reset(seed=7)
    assert next_seeds() == seeds_a and len(set(seeds_a)) == 3
    for agent in env.possible_agents:
        for key in a[agent]:
            np.testing.assert_array_equal(a[agent][key], b[agent][key])
    c, _ = env.reset(seed=8)
    assert not np.array_equal(c["uav_0"]["p"], a["uav_0"]["p"])


def test_truncation_at_the_time_cap(scn):
    env = FireEnv(scn, time_cap_s=5.0)
    env.reset(seed=1)
    for k in range(5):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        _, _, term, trunc, _ = env.step(acts)
        assert not any(term.values()) and all(trunc.values()) == (k == 4)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(acts)
    res = env.mission_result()
    assert not res.completed and res.sim_time_s == pytest.approx(5.0)


def test_swarm_share(scn):
    """share="swarm": each agent sees its launch swarm's rows and the fires any member sees."""
    env = FireEnv(scn, share="swarm")
    policy = PlannerPolicy(env)
    obs, _ = env.reset(seed=1)
    policy.reset()
    sizes = env.setup.swarm_sizes
    swarm_of = np.repeat(np.arange(len(sizes)), sizes)
    for _ in range(3000):
        if any(o["fire_seen"].any() for o in obs.values()):
            break
        obs, *_ = env.step(policy(obs))
    else:
        pytest.fail("no fire seen in 3000 s")
    names = env.possible_agents
    for k, name in enumerate(names):
        o = obs[name]
        mates = np.flatnonzero(swarm_of == swarm_of[k])
        assert o["swarm_member"].sum() == mates.size
        np.testing.assert_array_equal(o["swarm_p"][:mates.size], env.seam.p[mates])
        want = np.any([obs[names[m]]["fire_seen"] for m in mates], axis=0)
        np.testing.assert_array_equal(o["swarm_fire_seen"].astype(bool), want)
        assert np.all(o["swarm_fire_a"][~want] == 0.0) and np.all(o["swarm_fire_a"][want] > 0.0)


def test_velocity_actions_fly_at_the_commanded_speed(scn):
    """mode="velocity": after the lag of eq 5 the vehicle covers v dt per period, within 5%."""
    env = FireEnv(scn, mode="velocity")
    for vx in (5.0, 10.0, 20.0):
        env.reset(seed=1)
        ps = []
        for _ in range(30):
            obs, *_ = env.step({a: {"v": np.array([vx, 0.0]), "spray": 0} for a in env.agents})
            ps.append(obs["uav_0"]["p"])
        speed = (ps[29] - ps[9]) / 20.0
        assert speed[0] == pytest.approx(vx, rel=0.05) and abs(speed[1]) < 1e-6


def test_bad_input_is_refused_with_its_name(scn):
    with pytest.raises(ValueError, match="mode"):
        FireEnv(scn, mode="thrust")
    with pytest.raises(ValueError, match="share"):
        FireEnv(scn, share="fleet")
    with pytest.raises(ValueError, match="render_mode"):
        FireEnv(scn, render_mode="ascii")
    with pytest.raises(ValueError, match="Gradient-Descent"):
        FireEnv(scn, method="Gradient-Descent")
    with pytest.raises(ValueError, match="time_cap_s"):
        FireEnv(scn, time_cap_s=0.0)
    env = FireEnv(scn)
    env.reset(seed=1)
    acts = {a: env.action_space(a).sample() for a in env.agents}
    missing = dict(acts)
    missing.pop("uav_3")
    with pytest.raises(ValueError, match="uav_3"):
        env.step(missing)
    acts["uav_5"] = dict(acts["uav_5"], p_ref=np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="uav_5.*p_ref"):
        env.step(acts)
    acts["uav_5"] = {"v": np.zeros(2), "spray": 1}
    with pytest.raises(ValueError, match="uav_5.*position"):
        env.step(acts)
    flat = CentralisedFireEnv(scenario=scn, flatten=True)
    flat.reset(seed=1)
    with pytest.raises(ValueError, match="shape"):
        flat.step(np.zeros(3))
    no_weights = scn.with_overrides({})
    del no_weights.data["objective"]
    with pytest.raises(ScenarioError, match=r"\[objective\]"):
        FireEnv(no_weights)
    with pytest.raises(ScenarioError, match="w3_m2_per_s"):
        FireEnv(scn.with_overrides({"objective": {"w3_m2_per_s": -1.0}}))


def test_the_docs_examples_run():
    """The example loops of docs/env.md run as written (a long MSCIDC mission included)."""
    import re
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "env.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 4
    for code in blocks:
        exec(compile(code, "docs/env.md", "exec"), {})


@pytest.mark.parametrize("method", ["MSCIDC", "OMS-DFC"])
def test_realistic_scenario_through_the_env_is_the_in_process_mission(method):
    """Resources and wind in the env: the planner fed only the agents' observations (tank,
    battery, docked and fire orientation included) flies the in-process mission bit for bit,
    the env's resource policy agreeing with the planner's own."""
    from mission.bench.realistic import realistic_scenario_path
    real = load_scenario(realistic_scenario_path())
    env = FireEnv(real, method=method, time_cap_s=900.0)
    policy = PlannerPolicy(env)
    obs, _ = env.reset(seed=3)
    assert {"water_kg", "battery_frac", "docked", "fire_theta"} <= set(obs["uav_0"])
    assert env.observation_space("uav_0").contains(obs["uav_0"])
    policy.reset()
    while env.agents:
        obs, *_ = env.step(policy(obs))
    got = env.mission_result(policy.planner).to_dict()
    assert got == run_mission(real, method, None, 3, time_cap_s=900.0).to_dict()
    assert got["refills"] > 0


@pytest.mark.parametrize("path", ["mission/scenarios/realistic.toml", "tests/data/wind_small.toml"])
def test_resource_and_wind_scenarios_pass_the_api_checks(path):
    """FireEnv and CentralisedFireEnv on the realistic scenario (tanks, batteries, wind) and on
    the wind-only one: PettingZoo's API test and Gymnasium's env checker, the optional keys
    present where the scenario has them."""
    from pathlib import Path
    full = str(Path(__file__).resolve().parents[1] / path)
    env = FireEnv(full, time_cap_s=40.0)
    obs, _ = env.reset(seed=2)
    want = {"fire_theta"} | ({"water_kg", "battery_frac", "docked"} if "realistic" in path
                             else set())
    assert want <= set(obs["uav_0"]) and env.observation_space("uav_0").contains(obs["uav_0"])
    parallel_api_test(env, num_cycles=50)
    for flatten in (False, True):
        check_env(CentralisedFireEnv(scenario=full, flatten=flatten, time_cap_s=20.0),
                  skip_render_check=True)


def test_the_resource_policy_stays_on_under_any_actions():
    """Agents that spray where they are empty their tanks; the policy sends them to a source
    (the errand overrides their actions) and the world refills them."""
    from mission.bench.realistic import realistic_scenario_path
    env = FireEnv(str(realistic_scenario_path()), time_cap_s=300.0)
    obs, _ = env.reset(seed=1)
    hold = {a: {"p_ref": o["p"].copy(), "v_ff": np.zeros(2), "spray": 1} for a, o in obs.items()}
    errands = set()
    while env.agents:
        obs, *_ = env.step(hold)
        errands.update(env.errands().tolist())
    assert 1 in errands and env.world.refills.sum() > 0
