"""The batched env's compile cost (docs/performance.md, "The batched env"): CPU seconds of the
first FireEnv step (import included: the world tick, the objective) and then of the first
BatchFireEnv step (batch_step and its record helpers; with the paper scenario also the resource
policy's functions, which only the batch calls there), in a fresh process.

    SWARMFIRE_NUMBA_CACHE=$(mktemp -d) python docs/data/batch_env_compile.py   # cold, then
    SWARMFIRE_NUMBA_CACHE=<the same dir> python docs/data/batch_env_compile.py # warm

(``SWARMFIRE_NUMBA_CACHE``: the project's numba cache directory, vehicle_sim/world/_jit_cache.py,
which overrides ``NUMBA_CACHE_DIR``.)
"""
import time
import warnings

import numpy as np

c0 = time.process_time()
from mission.env import FireEnv  # noqa: E402
from mission.env.batch import BatchFireEnv  # noqa: E402
from vehicle_sim.scenario import load_scenario  # noqa: E402

warnings.filterwarnings("ignore")
scn = load_scenario()
env = FireEnv(scn, time_cap_s=5.0)
env.reset(seed=1)
env.step({a: env.action_space(a).sample() for a in env.possible_agents})
c1 = time.process_time()
batch = BatchFireEnv(2, scn, time_cap_s=5.0)
batch.reset(seed=1)
n = batch.n_agents
batch.step({"p_ref": np.zeros((2, n, 2)), "v_ff": np.zeros((2, n, 2)), "spray": np.zeros((2, n))})
c2 = time.process_time()
print(f"FireEnv import + first step: {c1 - c0:.1f} s CPU; first BatchFireEnv step: {c2 - c1:.1f} s CPU")
