"""The realistic scenario (issue 14, Must 5): every table present and validated, every method
flies it with the resource policy on the per-tick loop, deterministically; the experiment counts
refills, swaps and failsafe losses per mission."""
import csv

import numpy as np
import pytest

from mission.lab.experiment import CSV_FIELDS, RESOURCE_FIELDS, format_tables, run_experiment
from mission.link.runner import MissionSetup, run_mission
from mission.planner.baselines import DFCPlanner
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams
from mission.bench.realistic import realistic_scenario_path
from vehicle_sim.scenario import load_scenario

from conftest import DATA


@pytest.fixture(scope="module")
def real():
    return load_scenario(realistic_scenario_path())


def test_realistic_scenario_has_every_table(real):
    assert real.water is not None and len(real.water.sources) == 2
    assert real.battery is not None and len(real.battery.bases) == 1
    assert real.wind is not None and real.section("fleet").int("n_uavs") == 15
    rp = PlannerParams.from_scenario(real).resources
    assert rp is not None and rp.water_limited and rp.battery_limited
    assert rp.failsafe_frac == real.battery.low_frac
    assert PlannerParams.from_scenario(load_scenario()).resources is None    # paper: off


@pytest.mark.parametrize("method,cls", [("MSCIDC", MSCIDCPlanner), ("OMS-DFC", DFCPlanner)])
def test_every_link_builds_the_compiled_planner_with_the_policy(real, method, cls):
    """The planner every link flies carries the policy (resources.PolicyParams)."""
    planner, _, _ = MissionSetup.build(real, method, None, 1).start()
    assert isinstance(planner, cls) and planner.compiled_loop is not None
    assert planner.pp.on and planner.pp.battery_limited and planner.pp.water_limited


def test_realistic_mission_is_deterministic_and_uses_resources(real):
    a = run_mission(real, "MSCIDC", None, 3, time_cap_s=900.0).to_dict()
    b = run_mission(real, "MSCIDC", None, 3, time_cap_s=900.0).to_dict()
    assert a == b
    assert a["refills"] > 0                          # tanks of 20 L: quenching needs refills


def test_experiment_counts_resources_per_mission(tmp_path):
    text = (DATA / "resources_small.toml").read_text()
    text += "\n[resource_policy]\nbattery_reserve_frac = 0.05\ncall_in_below_frac = 0.5\n"
    path = tmp_path / "rs.toml"
    path.write_text(text)
    scn = load_scenario(path)
    scn_short = scn.with_overrides({"simulation": {"time_cap_s": 600.0}})
    path.write_text(text.replace("time_cap_s = 1800.0", "time_cap_s = 600.0"))
    summary = run_experiment(tmp_path / "out", runs=1, seed=1, scenario_path=str(path),
                             workers=1, progress=False, methods=("MSCIDC", "OMS-DFC"))
    with open(tmp_path / "out" / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == CSV_FIELDS and set(RESOURCE_FIELDS) <= set(rows[0])
    by = {(r["method"], r["swarm_sizes"]): r for r in rows}
    one = run_mission(scn_short, "OMS-DFC", None, int(by[("OMS-DFC", "4")]["seed"])).to_dict()
    assert int(by[("OMS-DFC", "4")]["refills"]) == int(np.sum(one["refills"]))
    assert int(by[("OMS-DFC", "4")]["swaps"]) == int(np.sum(one["swaps"]))
    assert summary["resources"] is True
    text = format_tables(summary)
    assert "refills  swaps   lost" in text
