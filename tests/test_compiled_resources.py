"""Every scenario at compiled speed: the planners with the resource policy and the wind-driven
fires, and the compiled mission loop with tanks, batteries, failsafes and wind (issue 18).

* loop: the compiled loop (mission.link.engine) gives the per-tick loop's mission bit for bit
  (the planner object's step, what the other links fly);
* archive: rows of docs/data/realistic-20-repulsion-runs.csv re-flown bit for bit (flown before
  the readable twins were cut: they are the oracle now);
* the policy's pieces: hand-checked.
"""
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mission.lab.experiment import Job, _job_row
from mission.link.runner import run_mission
from mission.planner import resources as cr
from mission.planner.factory import METHODS
from mission.bench.realistic import realistic_scenario_path
from vehicle_sim.scenario import load_scenario

from conftest import DATA

ARCHIVE = Path(__file__).resolve().parents[1] / "docs" / "data" / "realistic-20-repulsion-runs.csv"


@pytest.fixture(scope="module")
def real():
    return load_scenario(realistic_scenario_path())


@pytest.fixture(scope="module")
def wind():
    return load_scenario(DATA / "wind_small.toml")


@pytest.mark.parametrize("method,seed", [("MSCIDC", 2), ("OMS-DFC", 1), ("Levy-DFC", 3)])
def test_compiled_loop_equals_the_per_tick_loop_with_resources_and_wind(real, method, seed):
    kw = dict(record=True, record_every_s=7.0, time_cap_s=1200.0)
    a = run_mission(real, method, None, seed, engine="compiled", **kw)
    b = run_mission(real, method, None, seed, engine="python", **kw)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.refills > 0 and "fire_centre_m" in a.timeline


@pytest.mark.parametrize("method,seed", [("MSCIDC", 1), ("MSCIDC", 2), ("Normal-DFC", 1),
                                         ("OMS-DFC", 1), ("Uniform-DFC", 2)])
def test_compiled_loop_equals_the_per_tick_loop_on_the_wind(wind, method, seed):
    kw = dict(record=True, record_every_s=7.0)
    a = run_mission(wind, method, None, seed, engine="compiled", **kw)
    b = run_mission(wind, method, None, seed, engine="python", **kw)
    assert a.completed and json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_compiled_loop_equals_the_per_tick_loop_with_resources_only():
    scn = load_scenario(DATA / "resources_small.toml")
    for method in ("MSCIDC", "OMS-DFC"):
        a = run_mission(scn, method, None, 2, engine="compiled", time_cap_s=600.0)
        b = run_mission(scn, method, None, 2, engine="python", time_cap_s=600.0)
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


# -- the policy's pieces, hand-checked ------------------------------------------------------------
def test_policy_pieces_hand_checked(real):
    from mission.planner.params import PlannerParams
    from vehicle_sim.world.power import power_w
    rp = PlannerParams.from_scenario(real).resources
    pp = cr.policy_params(rp)
    rng = np.random.default_rng(5)
    for _ in range(40):
        x, y, water = *rng.uniform(0.0, 5000.0, 2), rng.uniform(0.0, 20.0)
        i, d = cr.nearest_site(x, y, pp.bases)
        dists = [math.hypot(x - bx, y - by) for bx, by in rp.bases]
        assert i == int(np.argmin(dists))
        assert d == pytest.approx(min(dists), rel=1e-15)     # libm's hypot, not Python's
        P = power_w(rp.cruise_speed_mps, rp.power_w.airframe_mass_kg + water,
                    rp.power_w.disc_area_m2, rp.power_w.drag_area_m2, rp.power_w.efficiency,
                    rp.power_w.avionics_w, rp.power_w.rho)
        need = rp.failsafe_frac + rp.battery_reserve_frac + \
            P * d / rp.cruise_speed_mps / rp.battery_capacity_j
        assert cr.battery_need(d, water, pp) == pytest.approx(need, rel=1e-12)


def test_policy_off_without_a_resource_policy_table(small):
    from mission.planner.params import PlannerParams
    assert not cr.policy_params(PlannerParams.from_scenario(small).resources).on
