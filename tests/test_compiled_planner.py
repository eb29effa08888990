"""The compiled planners and the compiled mission loop against the readable versions.

The readable planners (mission/planner/mscidc.py, baselines.py) are the specification; the
compiled ticks (mission/planner/compiled.py) and the compiled loop (mission/link/engine.py) must give
the same commands and the same missions bit for bit, including when vehicles are lost.
"""
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.planner.factory import METHODS
from mission.planner.baselines import DFCPlanner as FastDFCPlanner
from mission.planner.mscidc import MSCIDCPlanner as FastMSCIDCPlanner
from mission.link.runner import MissionSetup, run_mission
from vehicle_sim.world import _kernels
from vehicle_sim.world.ellipse import signed_distance_to_front
from vehicle_sim.seam import Observation, wire_commands, wire_observation
from vehicle_sim.world.core import World

SPLITS = {"MSCIDC": [2, 2, 2]}

# The second reading's flags (mission/scenarios/paper.toml); small.toml has the first reading's.
SECOND_READING = {"search": {"k_phi_rad": np.pi, "brownian_leg": "abs"},
                  "quench": {"model": "paper"}, "swarm": {"member_waypoints": "leader"}}
READINGS = ["second", "first"]
# the second reading with per-member waypoints in place of "leader" (MSCIDC only: the baselines do
# not read the flag)
PER_MEMBER = {**SECOND_READING, "swarm": {"member_waypoints": "per_member"}}


def _reading(scn, reading):
    if reading == "per_member":
        return scn.with_overrides(PER_MEMBER)
    return scn.with_overrides(SECOND_READING) if reading == "second" else scn


def _fly_both(scn, method, seed, ticks, kill_at=None, kill=()):
    """Fly the readable and the compiled planner side by side on the same (numba) world; yield
    both planners' commands and roles tick by tick."""
    setup = MissionSetup.build(scn, method, SPLITS.get(method), seed)
    runs = []
    for compiled_planner in (False, True):
        planner, p0, rng = setup.start(compiled=compiled_planner)
        world = World(scn, setup.physics, p0.shape[0])
        runs.append([planner, world, wire_observation(world.reset(p0, rng))])
    for tick in range(ticks):
        out = []
        for run in runs:
            planner, world, obs = run
            if kill_at is not None and tick == kill_at:
                world.alive[list(kill)] = False
            if kill_at is not None and tick >= kill_at:
                alive = obs.alive.copy()
                alive[list(kill)] = False
                obs = Observation(**{**obs.__dict__, "alive": alive})
            cmd = wire_commands(planner.step(obs))
            out.append((cmd, np.array(planner.role)))
            if not world.all_out:
                run[2] = wire_observation(world.step(cmd))
        yield out
        if all(r[1].all_out for r in runs):
            return


@pytest.mark.parametrize("method,reading", [(m, r) for r in READINGS for m in METHODS]
                         + [("MSCIDC", "per_member")])
def test_compiled_planner_gives_the_readable_planners_commands_bit_for_bit(small, method, reading):
    n = 0
    roles = set()
    for (c1, r1), (c2, r2) in _fly_both(_reading(small, reading), method, seed=3, ticks=4000):
        assert np.array_equal(c1.p_ref, c2.p_ref, equal_nan=True), f"tick {n}: p_ref"
        assert np.array_equal(c1.v_ff, c2.v_ff), f"tick {n}: v_ff"
        assert np.array_equal(c1.spray, c2.spray), f"tick {n}: spray"
        assert np.array_equal(r1, r2), f"tick {n}: roles"
        roles.update(r2.tolist())
        n += 1
    assert n > 100 and {0, 1, 2} <= roles          # it searched, approached and quenched


# the second reading's baselines: DFC's two rules (a footprint that binds on the small fires) and
# OMS's imager levels
BASELINE_READINGS = {"rules": {"dfc_rules": "oms", "dfc_footprint_m2": 1000.0},
            "imager": {"oms_variant": "imager"},
            "both": {"dfc_rules": "oms", "dfc_footprint_m2": 1000.0, "oms_variant": "imager"}}


@pytest.mark.parametrize("reading", sorted(BASELINE_READINGS))
@pytest.mark.parametrize("method", ["Levy-DFC", "OMS-DFC", "Normal-DFC"])
def test_compiled_dfc_equals_readable_under_the_second_reading(small, method, reading):
    scn = small.with_overrides({"baselines": BASELINE_READINGS[reading]})
    n = 0
    roles = set()
    for (c1, r1), (c2, r2) in _fly_both(scn, method, seed=3, ticks=4000):
        assert np.array_equal(c1.p_ref, c2.p_ref, equal_nan=True), f"tick {n}: p_ref"
        assert np.array_equal(c1.v_ff, c2.v_ff), f"tick {n}: v_ff"
        assert np.array_equal(c1.spray, c2.spray), f"tick {n}: spray"
        assert np.array_equal(r1, r2), f"tick {n}: roles"
        roles.update(r2.tolist())
        n += 1
    assert n > 100 and {0, 1, 2} <= roles      # small.toml's paper quench ends missions sooner
    kw = dict(record=True, record_every_s=7.0)
    a = run_mission(scn, method, None, seed=1, engine="compiled", **kw)
    b = run_mission(scn, method, None, seed=1, engine="readable", **kw)
    assert a.completed
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())     # dfc_buffer_s too


@pytest.mark.parametrize("method,reading", [(m, r) for r in READINGS for m in ("MSCIDC", "OMS-DFC")]
                         + [("MSCIDC", "per_member")])
def test_compiled_planner_equals_readable_when_vehicles_are_lost(small, method, reading):
    """Vehicles 0 and 3 stop answering at tick 150: both planners re-plan identically."""
    roles_seen = set()
    for (c1, r1), (c2, r2) in _fly_both(_reading(small, reading), method, seed=4, ticks=3000,
                                        kill_at=150, kill=(0, 3)):
        assert np.array_equal(c1.p_ref, c2.p_ref, equal_nan=True)
        assert np.array_equal(c1.v_ff, c2.v_ff) and np.array_equal(c1.spray, c2.spray)
        assert np.array_equal(r1, r2)
        roles_seen.update(r2.tolist())
    assert {0, 2} <= roles_seen         # it searched and it quenched


@pytest.mark.parametrize("method,reading", [(m, r) for r in READINGS for m in METHODS]
                         + [("MSCIDC", "per_member")])
def test_compiled_mission_loop_equals_the_per_tick_loop(small, method, reading):
    kw = dict(record=True, record_every_s=7.0)
    scn = _reading(small, reading)
    a = run_mission(scn, method, SPLITS.get(method), seed=6, engine="compiled", **kw)
    b = run_mission(scn, method, SPLITS.get(method), seed=6, engine="python", **kw)
    assert a.completed
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_compiled_loop_honours_the_time_cap(small):
    res = run_mission(small, "Uniform-DFC", None, seed=1, time_cap_s=20.0, engine="compiled")
    assert not res.completed and res.sim_time_s == pytest.approx(20.0)


def test_unknown_engine_is_refused(small):
    with pytest.raises(ValueError, match="engine"):
        run_mission(small, "MSCIDC", [2, 2, 2], engine="turbo")


def test_fast_planners_report_phases_like_the_readable_ones(small):
    setup = MissionSetup.build(small, "MSCIDC", [2, 2, 2], 1)
    planner, _, _ = setup.start()
    assert isinstance(planner, FastMSCIDCPlanner)
    assert planner.phase_counts() == (3, 0)
    with pytest.raises(ValueError, match="walk"):
        FastDFCPlanner(setup.planner_params, "Spiral", 4, np.random.default_rng(0))


@settings(max_examples=200, deadline=None)
@given(dx=st.floats(-3000, 3000), dy=st.floats(-3000, 3000), a=st.floats(5.0, 2000.0),
       ratio=st.floats(0.34, 1.0))
def test_compiled_front_distance_equals_numpy_twin(dx, dy, a, ratio):
    b = a * ratio
    d_np, t_np = signed_distance_to_front(np.array([dx]), np.array([dy]), a, b)
    d_nb, t_nb = _kernels.signed_distance(dx, dy, a, b)
    assert d_nb == pytest.approx(float(d_np[0]), rel=1e-12, abs=1e-9)
    assert np.cos(t_nb) == pytest.approx(np.cos(float(t_np[0])), abs=1e-9)


def test_kernel_cache_is_keyed_by_every_compiled_source(tmp_path, monkeypatch):
    """An edit of a kernel another compiled module inlines must not be served from a stale cache."""
    from vehicle_sim.world import _jit_cache
    for rel in _jit_cache._SOURCES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1\n")
    monkeypatch.setattr(_jit_cache, "_ROOT", tmp_path)
    before = _jit_cache._digest()
    (tmp_path / "vehicle_sim/world/_kernels.py").write_text("x = 2\n")
    assert _jit_cache._digest() != before
