"""Cold compile and warm start of the whole core (issue 18: cold <= 60 s CPU, warm <= 2 s CPU).

MSCIDC and OMS-DFC, 5 s of the paper and of the realistic scenario each (both planners, the world
tick with every branch, the resource policy), in a process that imports the package; the CPU
time of the whole process.  Cold: an empty cache; warm: the same command again.

    D=$(mktemp -d)
    SWARMFIRE_NUMBA_CACHE=$D PYTHONPATH=$PWD python docs/data/cold_compile.py -v   # cold
    SWARMFIRE_NUMBA_CACHE=$D PYTHONPATH=$PWD python docs/data/cold_compile.py      # warm

``-v`` lists the compiled functions by compile time (numba's ``numba:compile`` events; a
function's time includes the functions it compiled first, so the list is inclusive), each with
how many signatures it was compiled for.
"""
import collections
import sys
import time

t_cpu0 = time.process_time()
t_w0 = time.perf_counter()
from numba.core import event  # noqa: E402

times: collections.Counter = collections.Counter()
counts: collections.Counter = collections.Counter()


class _Listener(event.Listener):
    def __init__(self):
        self.started = {}

    def on_start(self, ev):
        self.started[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.process_time()

    def on_end(self, ev):
        d = ev.data["dispatcher"]
        t0 = self.started.pop((id(d), str(ev.data["args"])), None)
        if t0 is not None:
            name = d.py_func.__module__ + "." + d.py_func.__qualname__
            times[name] += time.process_time() - t0
            counts[name] += 1


event.register("numba:compile", _Listener())
from vehicle_sim.scenario import load_scenario  # noqa: E402
from mission.link.runner import run_mission  # noqa: E402

for path in (None, "mission/scenarios/realistic.toml"):
    scn = load_scenario(path)
    for m in ("MSCIDC", "OMS-DFC"):
        run_mission(scn, m, None, 1, time_cap_s=5.0)
print(f"TOTAL cpu {time.process_time() - t_cpu0:.1f} s wall {time.perf_counter() - t_w0:.1f} s")
if "-v" in sys.argv:
    for name, t in times.most_common(40):
        print(f"{t:8.2f} s  x{counts[name]}  {name}")
