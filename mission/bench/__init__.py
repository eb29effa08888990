"""Benchmarks (run on demand, never in the default tests): each prints its figure beside a baseline
measured in the same run, because these machines are noisy.  ``BENCHMARKS`` names the function
of each (``MODULE:FUNCTION`` in this package, imported when it runs: some need an extra, the rl
one or a MAVLink client); its docstring says what it measures, docs/performance.md what it gave.
"""
from __future__ import annotations

import importlib
import inspect
import json
import os
from dataclasses import asdict

from mission.bench.figure import Figure

__all__ = ["BENCHMARKS", "run_benchmarks", "Figure"]

BENCHMARKS = {"engine": "core:bench_engine", "scaling": "core:bench_scaling",
              "montecarlo": "core:bench_montecarlo", "memory": "core:bench_memory",
              "growth": "growth:bench_growth", "sitl-lockstep": "lockstep:bench_sitl_lockstep",
              "sitl-realtime": "sitl:bench_sitl_realtime",
              "sitl-flavours": "lockstep:bench_sitl_flavours",
              "sitl-clients": "clients:bench_sitl_clients", "plugin": "plugin:bench_plugin",
              "realistic": "realistic:bench_realistic", "env": "env:bench_env",
              "harness": "harness:bench_harness"}


def _run(name: str, scn, quick: bool, plot_dir: str | None) -> list[Figure]:
    """One benchmark; those that take them also get ``plot_dir`` and the scenario's file (their
    child processes load the scenario by name; None for one not read from a file)."""
    module, func = BENCHMARKS[name].split(":")
    bench = getattr(importlib.import_module(f"mission.bench.{module}"), func)
    takes = inspect.signature(bench).parameters
    kw = {"plot_dir": plot_dir} if "plot_dir" in takes else {}
    if "scenario_path" in takes:
        path = getattr(scn, "path", None)
        kw["scenario_path"] = path if path and os.path.isfile(path) else None
    return bench(scn, quick, **kw)


def run_benchmarks(names: list[str], scenario_path: str | None = None, quick: bool = False,
                   json_path: str | None = None, plot_dir: str | None = None) -> list[Figure]:
    from vehicle_sim.scenario import load_scenario
    scn = load_scenario(scenario_path)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise ValueError(f"unknown benchmark(s) {unknown}; expected {', '.join(BENCHMARKS)}")
    figures = []
    for name in names or list(BENCHMARKS):
        for fig in _run(name, scn, quick, plot_dir):
            print(fig.line(), flush=True)
            figures.append(fig)
    if json_path:
        with open(json_path, "w") as fh:
            json.dump({"machine": {"cpus": os.cpu_count(), "uname": " ".join(os.uname())},
                       "figures": [asdict(f) for f in figures]}, fh, indent=2)
    return figures
