"""Every scenario at compiled speed: the compiled planners with the resource policy and the
wind-driven fires, and the compiled mission loop with tanks, batteries, failsafes and wind,
against their references (issue 18, "keep the oracle while you cut").

* planner: the readable planners (mscidc.py, baselines.py with resources.py's policy) and the
  compiled ticks (compiled.py, compiled_resources.py), flown side by side on the same world,
  give the same commands and roles tick for tick, bit for bit;
* loop: the compiled loop (mission.link.engine) gives the per-tick loop's mission bit for bit;
* archive: rows of docs/data/realistic-20-runs.csv (flown on the per-tick loop with the
  readable planners before this change) re-flown on the compiled loop, bit for bit.
"""
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mission.lab.experiment import Job, _job_row
from mission.link.runner import MissionSetup, run_mission
from mission.planner import resources as cr
from mission.planner.factory import METHODS
from mission.planner._readable.resources import ResourcePolicy, nearest_site
from mission.bench.realistic import realistic_scenario_path
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World

from conftest import DATA

ARCHIVE = Path(__file__).resolve().parents[1] / "docs" / "data" / "realistic-20-repulsion-runs.csv"


@pytest.fixture(scope="module")
def real():
    return load_scenario(realistic_scenario_path())


@pytest.fixture(scope="module")
def wind():
    return load_scenario(DATA / "wind_small.toml")


def _fly_both(scn, method, seed, ticks):
    """The readable and the compiled planner on two copies of the same (numba) world; yields
    both planners' commands and roles each tick."""
    setup = MissionSetup.build(scn, method, None, seed)
    cap = None if scn.battery is None else scn.battery.capacity_mah
    runs = []
    for compiled_planner in (False, True):
        planner, p0, rng = setup.start(compiled=compiled_planner)
        world = World(scn, setup.physics, p0.shape[0])
        runs.append([planner, world, wire_observation(world.reset(p0, rng), cap)])
    for _ in range(ticks):
        out = []
        for run in runs:
            planner, world, obs = run
            cmd = wire_commands(planner.step(obs))
            out.append((cmd, np.array(planner.role)))
            if not world.all_out:
                run[2] = wire_observation(world.step(cmd), cap)
        yield out, runs[0][1]
        if all(r[1].all_out for r in runs):
            return


def _assert_same_commands(scn, method, seed, ticks):
    n, roles, world = 0, set(), None
    for ((c1, r1), (c2, r2)), world in _fly_both(scn, method, seed, ticks):
        assert np.array_equal(c1.p_ref, c2.p_ref, equal_nan=True), f"tick {n}: p_ref"
        assert np.array_equal(c1.v_ff, c2.v_ff), f"tick {n}: v_ff"
        assert np.array_equal(c1.spray, c2.spray), f"tick {n}: spray"
        assert np.array_equal(r1, r2), f"tick {n}: roles"
        roles.update(r2.tolist())
        n += 1
    assert n > 100 and {0, 1, 2} <= roles          # it searched, approached and quenched
    return world


@pytest.mark.parametrize("method", ["MSCIDC", "OMS-DFC"])
def test_compiled_planner_with_the_policy_gives_the_readable_commands(real, method):
    """The realistic scenario (wind, tanks, batteries, the policy): refills and swaps happen."""
    world = _assert_same_commands(real, method, seed=1, ticks=1200)
    assert world.refills.sum() > 0 and world.swaps.sum() > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4])
@pytest.mark.parametrize("method", METHODS)
def test_compiled_planner_with_the_policy_every_method_and_seed(real, method, seed):
    _assert_same_commands(real, method, seed=seed, ticks=3000)


@pytest.mark.parametrize("method", METHODS)
def test_compiled_planner_on_rotated_moving_fires(wind, method):
    _assert_same_commands(wind, method, seed=1, ticks=3000)


@pytest.mark.parametrize("method,seed", [("MSCIDC", 2), ("OMS-DFC", 1), ("Levy-DFC", 3)])
def test_compiled_loop_equals_the_per_tick_loop_with_resources_and_wind(real, method, seed):
    kw = dict(record=True, record_every_s=7.0, time_cap_s=1200.0)
    a = run_mission(real, method, None, seed, engine="compiled", **kw)
    b = run_mission(real, method, None, seed, engine="readable", **kw)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.refills > 0 and "fire_centre_m" in a.timeline


@pytest.mark.parametrize("method", ["MSCIDC", "Normal-DFC"])
@pytest.mark.parametrize("seed", [1, 2])
def test_compiled_loop_equals_the_per_tick_loop_on_the_wind(wind, method, seed):
    kw = dict(record=True, record_every_s=7.0)
    a = run_mission(wind, method, None, seed, engine="compiled", **kw)
    b = run_mission(wind, method, None, seed, engine="readable", **kw)
    assert a.completed and json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_compiled_loop_equals_the_per_tick_loop_with_resources_only():
    scn = load_scenario(DATA / "resources_small.toml")
    for method in ("MSCIDC", "OMS-DFC"):
        a = run_mission(scn, method, None, 2, engine="compiled", time_cap_s=600.0)
        b = run_mission(scn, method, None, 2, engine="readable", time_cap_s=600.0)
        assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def _archived_rows():
    with open(ARCHIVE) as fh:
        return list(csv.DictReader(fh))


def _refly(row, real):
    sizes = tuple(int(x) for x in row["swarm_sizes"].split("-"))
    job = Job(row["table"], row["method"], sizes, int(row["run"]), int(row["seed"]))
    got = {k: v for k, v in _job_row(real, job).items() if k in row}   # the archive's columns
    return {k: str(v) for k, v in got.items()}, {k: row[k] for k in got}


def test_archived_realistic_runs_refly_on_the_compiled_loop(real):
    """One archived mission of each method (the first run), re-flown bit for bit (the columns
    the archive has)."""
    rows = [r for r in _archived_rows() if r["run"] == "0"]
    assert {r["method"] for r in rows} == set(METHODS)
    for row in rows:
        got, want = _refly(row, real)
        assert got == want, row["method"]


@pytest.mark.slow
def test_every_archived_realistic_run_reflies_on_the_compiled_loop(real):
    for row in _archived_rows():
        got, want = _refly(row, real)
        assert got == want, (row["method"], row["run"])


# -- the policy's pieces against resources.py ------------------------------------------------------
def test_compiled_policy_pieces_equal_the_readable_ones(real):
    from mission.planner.params import PlannerParams
    rp = PlannerParams.from_scenario(real).resources
    pp = cr.policy_params(rp)
    rng = np.random.default_rng(5)
    p = rng.uniform(0.0, 5000.0, (40, 2))
    water = rng.uniform(0.0, 20.0, 40)
    idx, dist = nearest_site(p, rp.bases)
    for k in range(40):
        i, d = cr.nearest_site(p[k, 0], p[k, 1], pp.bases)
        assert i == idx[k] and d == dist[k]
        need = ResourcePolicy(rp, 1)._battery_need(np.array([d]), np.array([water[k]]))[0]
        assert cr.battery_need(d, water[k], pp) == need


def test_policy_off_without_a_resource_policy_table(small):
    from mission.planner.params import PlannerParams
    assert not cr.policy_params(PlannerParams.from_scenario(small).resources).on
