"""Realistic-scenario speed of one checkout, for a same-run ratio against another (issue 18).

Run alternately from each checkout (as docs/data/paper_path_speed.py), e.g.
    (cd OTHER && PYTHONPATH=$PWD python /path/to/docs/data/realistic_speed.py base)
    (cd THIS && PYTHONPATH=$PWD python docs/data/realistic_speed.py branch)
It prints simulated seconds per CPU second of mission/scenarios/realistic.toml on the compiled
loop, MSCIDC and OMS-DFC, seeds 1-8 each to 1800 s or its end, after a 5 s warm-up mission
(``swarmfire bench realistic`` flies seeds 1-4 and adds the per-tick loop).
"""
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
