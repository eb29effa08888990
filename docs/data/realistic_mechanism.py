# Run from the repository root: .venv/bin/python docs/data/realistic_mechanism.py [RUNS]
"""Mechanism of the realistic ranking: per method, over seeds (the experiment's run seeds), to
3600 s or the mission's end: UAVs committed per detected burning fire (on duty: approaching or
quenching), UAVs away on an errand, and UAVs searching, time-averaged over planner ticks."""
import sys
import numpy as np
from mission.lab.experiment import mission_seed
from mission.link.runner import MissionSetup
from mission.planner.common import SEARCH
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World

scn = load_scenario("mission/scenarios/realistic.toml")
CAP = scn.battery.capacity_mah
runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
for method in ("MSCIDC", "OMS-DFC", "Levy-DFC"):
    per_fire, away, search, calls = [], [], [], 0
    for r in range(runs):
        setup = MissionSetup.build(scn, method, None, mission_seed(1, r))
        pl, p0, rs = setup.start()
        w = World(scn, setup.physics, p0.shape[0])
        obs = wire_observation(w.reset(p0, rs), CAP)
        for t in range(3600):
            if w.all_out:
                break
            cmd = pl.step(obs)
            on = pl.pol.errand == 0
            F = pl.F
            det = [j for j in range(F.a.size) if not np.isnan(F.detected_at[j]) and not F.out[j] and w.fires.burning[j]]
            if det:
                committed = [int(np.sum(on & (pl.V.fire_of == j) & (pl.role != SEARCH))) for j in det]
                per_fire.append(np.mean(committed))
            away.append(int(np.sum(~on)))
            search.append(int(np.sum(on & (pl.role == SEARCH))))
            obs = wire_observation(w.step(wire_commands(cmd)), CAP)
    print(f"{method}: UAVs on duty per detected burning fire {np.mean(per_fire):.2f}, "
          f"away on an errand {np.mean(away):.2f}, searching {np.mean(search):.2f} (of 15; {runs} runs, to 3600 s)")
