"""Paper-path speed of one checkout, for a same-run ratio against another (issue 18: >= 0.95).

Run alternately from each checkout, e.g.
    (cd OTHER && PYTHONPATH=$PWD python docs/data/paper_path_speed.py base)
    (cd THIS && PYTHONPATH=$PWD python docs/data/paper_path_speed.py main)
a few rounds; it prints simulated seconds per CPU second of 12 compiled missions per method
(seeds 1-12, the paper scenario, after one warm-up mission that compiles or loads the kernels).
"""
import sys, time
from vehicle_sim.scenario import load_scenario
from mission.link.runner import run_mission
scn = load_scenario(None)
for m in ("MSCIDC", "OMS-DFC"):
    run_mission(scn, m, None, 999)          # compile / warm
for m in ("MSCIDC", "OMS-DFC"):
    t0 = time.process_time(); sim = 0.0
    for s in range(1, 13):
        r = run_mission(scn, m, None, s); sim += r.sim_time_s
    dt = time.process_time() - t0
    print(sys.argv[1], m, f"{sim / dt:.0f} sim-s per CPU s")
