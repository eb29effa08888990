"""The two rules of OMS's DFC (baselines.dfc_rules = "oms", mission/planner/dfc.py) and the OMS
variants (baselines.oms_variant): the rules as properties, and on a flown mission."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.planner.common import APPROACH, SEARCH
from mission.planner.dfc import buffer_fraction, effective_sprayers, may_join, sprayers_on
from mission.planner.params import PlannerParams
from mission.link.runner import MissionSetup, run_mission
from vehicle_sim.scenario import ScenarioError
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World

areas = st.floats(min_value=1.0, max_value=1e7, allow_nan=False)
footprints = st.floats(min_value=1.0, max_value=1e5, allow_nan=False)


@given(areas, footprints, st.integers(min_value=1, max_value=60))
def test_rule1_admits_at_most_max_one_floor_of_area_over_footprint(area, fp, candidates):
    """UAVs arriving one by one: never more than max(1, floor(A_f / A_fp)) are admitted, and
    every one that fits is (the rule wastes no room)."""
    n = 0
    for _ in range(candidates):
        if may_join(n, area, fp):
            n += 1
    assert n <= max(1, math.floor(area / fp))
    assert n == min(candidates, max(1, math.floor(area / fp))) or (n + 1) * fp > area


@given(areas, footprints, st.integers(min_value=1, max_value=60))
def test_rule2_buffer_is_nonnegative_and_zero_while_the_fire_holds_every_footprint(area, fp, n):
    b = buffer_fraction(n, area, fp)
    assert 0.0 <= b < 1.0
    if area >= n * fp:
        assert b == 0.0 and effective_sprayers(n, area, fp) == n
    else:
        assert 1.0 <= effective_sprayers(n, area, fp) <= n
        if area >= fp:                     # (N A_fp - A_f) / (N A_fp), the overlapped share
            assert b == pytest.approx((n * fp - area) / (n * fp))


@given(st.floats(min_value=1.0, max_value=30.0), st.integers(min_value=1, max_value=500))
def test_sprayers_on_averages_the_effective_count(n_eff, ticks):
    rem, total = 0.0, 0
    for _ in range(ticks):
        k, rem = sprayers_on(rem, n_eff)
        assert 0 <= k <= math.ceil(n_eff) and 0.0 <= rem < 1.0
        total += k
    assert abs(total - ticks * n_eff) < 1.0 + 1e-9 * ticks * n_eff


def _rules(scn, footprint_m2=1000.0, **extra):
    return scn.with_overrides({"baselines": {"dfc_rules": "oms", "dfc_footprint_m2": footprint_m2,
                                             **extra}})


def _fly_checked(scn, method, seed):
    """The planner on the world, checking the rules at every tick: whenever a UAV takes up a
    fire the fire's known area holds every committed UAV's footprint (or it is the first);
    sprayers never exceed the formation; the buffer accrues only while the fire is smaller than
    N footprints.  Returns (joins, ticks with overlap, buffer_s)."""
    setup = MissionSetup.build(scn, method, None, seed)
    planner, p0, rng = setup.start()
    V, F = planner.V, planner.F
    fp = setup.planner_params.dfc_footprint_m2
    world = World(scn, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    joins = overlap_ticks = 0
    for _ in range(8000):
        before = V.role.copy()
        buf_before = F.buffer.copy()
        cmd = planner.step(obs)
        area = np.where(np.isfinite(F.a), np.pi * F.a * F.b, 0.0)      # the known areas
        for k in np.flatnonzero((before == SEARCH) & (V.role == APPROACH)):
            j = V.fire_of[k]
            n = int(np.sum((V.fire_of == j) & V.alive))
            assert n == 1 or n * fp <= area[j]
            joins += 1
        for j in range(F.a.size):
            q = F.quen[j, :F.nq[j]]
            assert int(cmd.spray[q].sum()) <= len(q)
            if F.buffer[j] > buf_before[j]:
                assert len(q) >= 2 and area[j] < len(q) * fp
                overlap_ticks += 1
        if world.all_out:
            break
        obs = wire_observation(world.step(wire_commands(cmd)))
    assert world.all_out
    return joins, overlap_ticks, planner.buffer_s


@pytest.mark.parametrize("method", ["Levy-DFC", "OMS-DFC"])
def test_flown_missions_obey_rule1_at_every_join_and_account_rule2(small, method):
    """Over a few seeds the rules hold at every tick, and some mission books buffer time."""
    booked = 0
    for seed in range(1, 7):
        joins, overlap, buffer_s = _fly_checked(_rules(small), method, seed)
        assert joins >= 2
        assert (overlap > 0) == (buffer_s > 0.0)
        booked += overlap > 0
    assert booked >= 1


def test_a_footprint_larger_than_any_fire_admits_one_uav_per_fire(small):
    """A_fp = 10 km2: rule 1 lets exactly the first UAV on each fire, so footprints never overlap
    and no buffer is booked; every fire still goes out."""
    for seed in (1, 2):
        joins, overlap, buffer_s = _fly_checked(_rules(small, 1e7), "Levy-DFC", seed)
        assert joins == small.n_fires and overlap == 0 and buffer_s == 0.0


def test_rules_off_is_the_first_reading(small):
    """With dfc_rules = "none" every quencher sprays and no buffer is booked."""
    a = run_mission(small, "Levy-DFC", None, seed=2)
    b = run_mission(small.with_overrides({"baselines": {"dfc_rules": "none"}}), "Levy-DFC", None,
                    seed=2)
    assert a.to_dict() == b.to_dict() and a.dfc_buffer_s == 0.0


def test_mscidc_has_no_buffer(small):
    assert run_mission(_rules(small), "MSCIDC", [2, 2, 2], seed=2).dfc_buffer_s == 0.0


@pytest.mark.parametrize("key, value, match", [
    ("dfc_rules", "sometimes", "dfc_rules"),
    ("oms_variant", "telepathy", "oms_variant"),
    ("dfc_footprint_m2", -5.0, "dfc_footprint_m2"),
])
def test_bad_baseline_readings_are_refused_by_name(small, key, value, match):
    ov = {"dfc_rules": "oms", "dfc_footprint_m2": 1000.0, key: value}
    with pytest.raises(ScenarioError, match=match):
        PlannerParams.from_scenario(small.with_overrides({"baselines": ov}))


def test_rules_without_a_footprint_are_refused(small):
    scn = small.with_overrides({"baselines": {"dfc_rules": "oms"}})
    del scn.data["baselines"]["dfc_footprint_m2"]     # small.toml carries schema 2's A_fp
    with pytest.raises(ScenarioError, match="dfc_footprint_m2"):
        PlannerParams.from_scenario(scn)
