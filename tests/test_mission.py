"""Whole missions in-process: completion, determinism, eq 13."""
import json

import numpy as np
import pytest

from mission.planner.factory import METHODS
from mission.link.runner import MissionSetup, run_mission
from vehicle_sim.seam import Commands
from vehicle_sim.world.core import World


@pytest.mark.parametrize("method", METHODS)
def test_short_mission_detects_and_quenches_every_fire(small, method):
    res = run_mission(small, method, [3, 3] if method == "MSCIDC" else None, seed=5)
    assert res.completed, res
    assert all(f.detection_time_s is not None and f.extinction_time_s is not None for f in res.fires)
    assert res.detection_time_s == max(f.detection_time_s for f in res.fires)
    assert res.mission_time_s == pytest.approx(max(f.extinction_time_s for f in res.fires))
    assert all(f.extinction_time_s > f.detection_time_s for f in res.fires)
    init = sum(f.initial_area_m2 for f in res.fires)
    assert res.fer == pytest.approx((res.burnt_area_m2 - init) / init)
    assert res.fer > 0.0


def test_same_seed_same_mission_byte_for_byte(small):
    a = json.dumps(run_mission(small, "MSCIDC", [2, 2, 2], seed=11, record=True).to_dict())
    b = json.dumps(run_mission(small, "MSCIDC", [2, 2, 2], seed=11, record=True).to_dict())
    c = json.dumps(run_mission(small, "MSCIDC", [2, 2, 2], seed=12, record=True).to_dict())
    assert a == b
    assert a != c


def test_time_cap_reports_incomplete(small):
    res = run_mission(small, "Uniform-DFC", None, seed=1, time_cap_s=20.0)
    assert not res.completed and res.mission_time_s is None
    assert res.sim_time_s == pytest.approx(20.0)


def test_quenching_uavs_on_front_extinguish_at_eq13_rate(paper):
    """Growth off, N UAVs spaced on fire 1's front and tracking it: Q_t = A / (N r_q) (eq 13).

    Only the last ~1% of the area, once the front is shorter than the N swaths, goes slower."""
    scn = paper.with_overrides({"fire_spread": {"alpha": 1e-12}})
    setup = MissionSetup.build(scn, "MSCIDC", [2, 2, 2], 1)
    prm = setup.physics
    n = 4
    w = World(scn, prm, n)
    c, a, b = scn.fire_centres[0], scn.fire_a0[0], scn.fire_b0[0]
    th = np.arange(n) * 2 * np.pi / n
    w.reset(np.stack([c[0] + a * np.cos(th), c[1] + b * np.sin(th)], 1), np.random.default_rng(0))
    f = w.fires
    area0 = f.area[0]
    while f.burning[0] and w.t < 3600:
        s = np.sqrt(max(f.area[0], 1.0) / area0)
        tgt = np.stack([c[0] + a * s * np.cos(th), c[1] + b * s * np.sin(th)], 1)
        w.step(Commands(tgt, np.zeros((n, 2)), np.ones(n, bool)))
    expected = area0 / (n * prm.quench_rate_m2ps)
    assert f.out_time[0] == pytest.approx(expected, rel=0.03)


def test_baseline_start_swarm_sites_shares_mscidcs_launch_sites(paper):
    from vehicle_sim.scenario import ScenarioError
    shared = paper.with_overrides({"fleet": {"baseline_start": "swarm_sites"}})
    for seed in (1, 7):
        _, p_mscidc, _ = MissionSetup.build(shared, "MSCIDC", None, seed).start()
        _, p_oms, _ = MissionSetup.build(shared, "OMS-DFC", None, seed).start()
        _, p_indep, _ = MissionSetup.build(paper, "OMS-DFC", None, seed).start()
        assert np.array_equal(p_oms, p_mscidc)           # the same 15 take-off points
        assert not np.array_equal(p_indep, p_mscidc)     # the default: each UAV on its own
    bad = paper.with_overrides({"fleet": {"baseline_start": "clustered"}})
    with pytest.raises(ScenarioError, match=r"\[fleet\] baseline_start.*swarm_sites.*'clustered'"):
        MissionSetup.build(bad, "OMS-DFC", None, 1)
