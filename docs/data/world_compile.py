"""Cold compile of the world as a process that uses both seams compiles it: World.reset/World.step
(the SITL's and the per-tick runner's) and world_tick (the compiled loop's, the env's), on the
paper's and the realistic scenario's world.  Run it with an empty cache from a checkout's root:

    SWARMFIRE_NUMBA_CACHE=$(mktemp -d) PYTHONPATH=$PWD python docs/data/world_compile.py
"""
import time
t0 = time.process_time()
import numpy as np
from vehicle_sim.scenario import load_scenario
from vehicle_sim.world.core import World
from vehicle_sim.seam import Commands, wire_observation
from mission.link.runner import MissionSetup
from mission.link import engine
def one(path):
    scn = load_scenario(path)
    setup = MissionSetup.build(scn, "OMS-DFC", None, 1)
    planner, p0, rng = setup.start()
    w = World(scn, setup.physics, p0.shape[0])
    obs = w.reset(p0, rng)
    n = p0.shape[0]
    w.step(Commands(p_ref=p0.copy(), v_ff=np.zeros((n, 2)), spray=np.zeros(n, dtype=bool)))
    arrays = engine.obs_arrays(wire_observation(obs, None if scn.battery is None else scn.battery.capacity_mah))
    engine.world_tick(w.state, w._k, p0.copy(), np.zeros((n, 2)), np.zeros(n, dtype=bool), rng, w.wp, arrays)
t1 = time.process_time()
one(None); one("mission/scenarios/realistic.toml")
print(f"world compile, both seams: {time.process_time() - t1:.1f} s CPU (imports {t1 - t0:.1f} s)")
