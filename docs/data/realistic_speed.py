"""Realistic-scenario speed of one checkout (compiled loop only), sim-s per CPU s, seeds 1-8 to 1800 s."""
import sys, time
from vehicle_sim.scenario import load_scenario
from mission.link.runner import run_mission
scn = load_scenario("mission/scenarios/realistic.toml")
for m in ("MSCIDC", "OMS-DFC"):
    run_mission(scn, m, None, 1, time_cap_s=5.0)
for m in ("MSCIDC", "OMS-DFC"):
    t0 = time.process_time(); sim = 0.0
    for s in range(1, 9):
        r = run_mission(scn, m, None, s, time_cap_s=1800.0); sim += r.sim_time_s
    dt = time.process_time() - t0
    print(sys.argv[1], "realistic", m, f"{sim / dt:.0f} sim-s per CPU s")
