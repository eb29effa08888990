"""Benchmarks (run on demand, never in the default tests): each prints its figure beside a baseline
measured in the same run, because these machines are noisy.

    engine      simulated seconds per wall second, one mission on one core (numba world) against
                the NumPy reference world in the same run
    scaling     cost of a search tick for 15, 150, 1500 UAVs on an area scaled to the same density
    montecarlo  wall time of N missions on all cores against one core, and identical results
    memory      peak resident memory growth per mission over a sequence of missions
    growth      cost against UAVs, fires, area and runs (``--plot-dir``: perf_growth.png)
    sitl-lockstep   the paper's 15 vehicles through all three MAVLink processes in lockstep,
                against the same run without the ground station (mission/bench/lockstep.py)
    sitl-realtime   250 vehicles in real time with 5 Hz setpoints (mission/bench/sitl.py)
    sitl-flavours   the paper's 15 vehicles in lockstep on ArduPilot beside PX4, same run
    sitl-clients    MAVProxy, DroneKit (ArduPilot) and MAVSDK (PX4): time to arm, take off and
                    reach a target; MAVProxy's connect to parameters loaded (mission/bench/clients.py)
    plugin      the plug-in path (per-tick loop, boundary check) for the worked example and for
                MSCIDC as a plug-in, beside MSCIDC's compiled loop (mission/bench/plugin.py)
    realistic   the realistic scenario (resources and wind) on the compiled loop beside the
                paper's on the same loop, and the per-tick readable path (mission/bench/realistic.py)
    harness     the testing API (vehicle_sim.testing): fixture start-up to the first HEARTBEAT in
                process (1 vehicle) and as a subprocess (10), and 100 pytest tests flying
                arm-takeoff-goto-land on 3 lockstep vehicles, serial and under pytest-xdist -n 4
                with identical results (mission/bench/harness.py)
    env         the RL environment's steps per second beside the compiled engine's ticks per
                second, same run, same seeds (mission/bench/env.py; needs the rl extra)
"""
from __future__ import annotations

import importlib
import inspect
import json
import os
from dataclasses import asdict

from mission.bench.core import bench_engine, bench_memory, bench_montecarlo, bench_scaling
from mission.bench.figure import Figure

__all__ = ["BENCHMARKS", "run_benchmarks", "Figure"]


def _growth(scn, quick, plot_dir=None):
    from mission.bench.growth import bench_growth
    return bench_growth(scn, quick, plot_dir)


def _later(module: str, name: str, scenario_file: bool = False):
    """``mission.bench.MODULE.NAME``, imported when it runs (some need an extra: the rl one, a
    MAVLink client); ``scenario_file``: it also gets the scenario's file, as its child
    processes load the scenario by name (None for one not read from a file)."""
    def bench(scn, quick):
        run = getattr(importlib.import_module(f"mission.bench.{module}"), name)
        if not scenario_file:
            return run(scn, quick)
        path = getattr(scn, "path", None)
        return run(scn, quick, path if path and os.path.isfile(path) else None)
    return bench


BENCHMARKS = {"engine": bench_engine, "scaling": bench_scaling, "montecarlo": bench_montecarlo,
              "memory": bench_memory, "growth": _growth,
              "sitl-lockstep": _later("lockstep", "bench_sitl_lockstep", scenario_file=True),
              "sitl-realtime": _later("sitl", "bench_sitl_realtime"),
              "sitl-flavours": _later("lockstep", "bench_sitl_flavours", scenario_file=True),
              "sitl-clients": _later("clients", "bench_sitl_clients"),
              "plugin": _later("plugin", "bench_plugin"),
              "realistic": _later("realistic", "bench_realistic"),
              "env": _later("env", "bench_env"), "harness": _later("harness", "bench_harness")}


def run_benchmarks(names: list[str], scenario_path: str | None = None, quick: bool = False,
                   json_path: str | None = None, plot_dir: str | None = None) -> list[Figure]:
    from vehicle_sim.scenario import load_scenario
    scn = load_scenario(scenario_path)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise ValueError(f"unknown benchmark(s) {unknown}; expected {', '.join(BENCHMARKS)}")
    figures = []
    for name in names or list(BENCHMARKS):
        bench = BENCHMARKS[name]
        takes_plots = "plot_dir" in inspect.signature(bench).parameters
        for fig in (bench(scn, quick, plot_dir) if takes_plots else bench(scn, quick)):
            print(fig.line(), flush=True)
            figures.append(fig)
    if json_path:
        with open(json_path, "w") as fh:
            json.dump({"machine": {"cpus": os.cpu_count(), "uname": " ".join(os.uname())},
                       "figures": [asdict(f) for f in figures]}, fh, indent=2)
    return figures
