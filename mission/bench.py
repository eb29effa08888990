"""Benchmarks (run on demand, never in the default tests): each prints its figure beside a baseline
measured in the same run, because these machines are noisy.

    engine      simulated seconds per wall second, one mission on one core (numba world) against
                the NumPy reference world in the same run
    scaling     cost of a search tick for 15, 150, 1500 UAVs on an area scaled to the same density
    montecarlo  wall time of N missions on all cores against one core, and identical results
    memory      peak resident memory growth per mission over a sequence of missions
    growth      cost against UAVs, fires, area and runs (``--plot-dir``: perf_growth.png)
    sitl-lockstep   the paper's 15 vehicles through all three MAVLink processes in lockstep,
                against the same run without the ground station (mission/bench_lockstep.py)
    sitl-realtime   250 vehicles in real time with 5 Hz setpoints (mission/bench_sitl.py)
"""
from __future__ import annotations

import inspect
import json
import os
import resource
import time
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["BENCHMARKS", "run_benchmarks"]


@dataclass
class Figure:
    name: str
    value: float
    unit: str
    baseline: float | None
    baseline_label: str
    note: str = ""

    def line(self) -> str:
        base = "" if self.baseline is None else f"   baseline ({self.baseline_label}): {self.baseline:,.1f} {self.unit}"
        ratio = "" if not self.baseline else f"   x{self.value / self.baseline:.2f}"
        return f"{self.name:32s} {self.value:12,.1f} {self.unit}{base}{ratio}  {self.note}"


def _mission_rate(scn, method, swarms, seeds, engine, cap):
    """Simulated seconds per wall second over whole missions (or up to ``cap`` s each), after a
    short warm-up so compilation and cache loading stay outside the clock."""
    from mission.runner import run_mission
    run_mission(scn, method, swarms, seeds[0], time_cap_s=5.0, engine=engine)
    sim = wall = 0.0
    for seed in seeds:
        t0 = time.perf_counter()
        res = run_mission(scn, method, swarms, seed, time_cap_s=cap, engine=engine)
        wall += time.perf_counter() - t0
        sim += res.sim_time_s
    return sim / wall


def bench_engine(scn, quick: bool) -> list[Figure]:
    """One mission on one core: the compiled loop (mission.engine) against the per-tick loop
    with the readable NumPy planner (session 1's engine) in the same run, same seeds."""
    seeds = [1, 2] if quick else [1, 2, 3, 4]
    sim = scn.section("simulation")
    out = []
    for method, swarms in (("MSCIDC", scn.section("fleet").int_list("table3_swarms")),
                           ("OMS-DFC", None)):
        fast = _mission_rate(scn, method, swarms, seeds, "compiled", None)
        ref = _mission_rate(scn, method, swarms, seeds[:1], "readable", 600.0)
        out.append(Figure(f"engine {method}", fast, "sim-s/s", ref, "readable planner, per tick",
                          f"whole missions, seeds {seeds}; dt {sim.float('physics_dt_s')} s, "
                          f"planner {sim.float('planner_dt_s')} s; target 20,000"))
    return out


def bench_scaling(scn, quick: bool) -> list[Figure]:
    """Search-phase tick cost against fleet size (area scaled for the same UAV density)."""
    from mission.planner.factory import initial_positions, make_planner
    from mission.planner.params import PlannerParams
    from vehicle_sim.models import PhysicsParams
    from vehicle_sim.scenario import parse_scenario
    from vehicle_sim.seam import wire_commands, wire_observation
    from vehicle_sim.world import World
    out = []
    base_cost = None
    for n in (15, 150, 1500):
        k = np.sqrt(n / 15)
        data = {t: (dict(v) if isinstance(v, dict) else v) for t, v in scn.data.items()}
        data["area"]["width_m"] = scn.width_m * k
        data["area"]["height_m"] = scn.height_m * k
        data["fires"] = [dict(f, x_m=f["x_m"] * k, y_m=f["y_m"] * k) for f in scn.data["fires"]]
        big = parse_scenario(data, f"{scn.path} scaled x{k:.2f}")
        phys = PhysicsParams.from_scenario(big)
        pp = PlannerParams.from_scenario(big, phys)
        swarms = [3, 2, 2, 2, 2, 2, 2] * (n // 15)
        rng = np.random.default_rng(0)
        p0 = initial_positions("MSCIDC", swarms, pp, 500.0, rng)
        planner = make_planner("MSCIDC", pp, swarms, np.random.default_rng(1))
        w = World(big, phys, n)
        obs = wire_observation(w.reset(p0, np.random.default_rng(2)))
        ticks = 60 if quick else 200
        obs = wire_observation(w.step(wire_commands(planner.step(obs))))
        t_plan = 0.0
        t0 = time.perf_counter()
        for _ in range(ticks):
            tp = time.perf_counter()
            cmd = planner.step(obs)
            t_plan += time.perf_counter() - tp
            obs = wire_observation(w.step(wire_commands(cmd)))
        per_uav = (time.perf_counter() - t0) / ticks / n * 1e6
        per_swarm = t_plan / ticks / len(swarms) * 1e6
        if base_cost is None:
            base_cost, base_swarm = per_uav, per_swarm
        out.append(Figure(f"search tick, {n} UAVs", per_uav, "us/UAV/tick", base_cost, "15 UAVs",
                          "flat or falling = linear or better"))
        # the planner alone, per swarm: flat = a swarm's tick does not grow with the others
        out.append(Figure(f"planner tick per swarm, {len(swarms)} swarms", per_swarm,
                          "us/swarm/tick", base_swarm, "7 swarms",
                          "swarms of 3,2,2,2,2,2,2 repeated; flat = no cost from the other swarms "
                          "beyond the encounter, merge and repulsion checks"))
    return out


def bench_montecarlo(scn, quick: bool) -> list[Figure]:
    import tempfile
    from mission.experiment import read_runs, run_experiment
    runs = 2 if quick else 10
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_experiment(f"{d}/one", runs=runs, seed=7, scenario_path=scn.path, workers=1, progress=False)
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_experiment(f"{d}/all", runs=runs, seed=7, scenario_path=scn.path, workers=os.cpu_count(), progress=False)
        many = time.perf_counter() - t0
        key = lambda r: (r["table"], r["method"], r["swarm_sizes"], r["run"])
        same = sorted(read_runs(__import__("pathlib").Path(f"{d}/one/runs.csv")), key=key) == \
            sorted(read_runs(__import__("pathlib").Path(f"{d}/all/runs.csv")), key=key)
    n = runs * 8
    return [Figure(f"monte-carlo {n} missions", many, "s wall", one, "1 worker",
                   f"{os.cpu_count()} workers; identical results: {same}; 800 missions extrapolate to "
                   f"{many / n * 800:.0f} s")]


def bench_memory(scn, quick: bool) -> list[Figure]:
    from mission.runner import run_mission
    swarms = scn.section("fleet").int_list("table3_swarms")
    rss = []
    for seed in range(3 if quick else 8):
        run_mission(scn, "MSCIDC", swarms, seed, time_cap_s=1500.0)
        rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    return [Figure("peak RSS after missions", rss[-1], "MiB", rss[0], "after the first mission",
                   f"growth over {len(rss) - 1} more missions: {rss[-1] - rss[0]:.1f} MiB")]


def _growth(scn, quick, plot_dir=None):
    from mission.bench_growth import bench_growth
    return bench_growth(scn, quick, plot_dir)


def _sitl_realtime(scn, quick):
    from mission.bench_sitl import bench_sitl_realtime
    return bench_sitl_realtime(scn, quick)


def _sitl_lockstep(scn, quick):
    from mission.bench_lockstep import bench_sitl_lockstep
    path = getattr(scn, "path", None)          # the children load the scenario by file name
    return bench_sitl_lockstep(scn, quick, path if path and os.path.isfile(path) else None)


BENCHMARKS = {"engine": bench_engine, "scaling": bench_scaling, "montecarlo": bench_montecarlo,
              "memory": bench_memory, "growth": _growth, "sitl-lockstep": _sitl_lockstep,
              "sitl-realtime": _sitl_realtime}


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
