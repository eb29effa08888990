"""The in-process benchmarks: the engine, its scaling, the Monte-Carlo and memory.

Registered with the others in ``mission.bench`` (its docstring lists them all)."""
from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from mission.bench.figure import Figure

__all__ = ["bench_engine", "bench_scaling", "bench_montecarlo", "bench_memory"]


def timed_missions(scn, method, swarms, seeds, engine, cap) -> tuple[float, float, float]:
    """(simulated, wall, CPU seconds) of whole missions (or up to ``cap`` s each), after a short
    warm-up so compilation and cache loading stay outside the clock."""
    from mission.link.runner import run_mission
    run_mission(scn, method, swarms, seeds[0], time_cap_s=5.0, engine=engine)
    sim = wall = cpu = 0.0
    for seed in seeds:
        t0, c0 = time.perf_counter(), time.process_time()
        sim += run_mission(scn, method, swarms, seed, time_cap_s=cap, engine=engine).sim_time_s
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return sim, wall, cpu


def mission_rate(scn, method, swarms, seeds, engine, cap) -> float:
    """Simulated seconds per wall second (``timed_missions``)."""
    sim, wall, _ = timed_missions(scn, method, swarms, seeds, engine, cap)
    return sim / wall


def bench_engine(scn, quick: bool) -> list[Figure]:
    """One mission on one core: the compiled loop (mission.link.engine) against the per-tick loop
    (the same planner's step from Python, as the other links fly it) in the same run, same
    seeds."""
    seeds = [1, 2] if quick else [1, 2, 3, 4]
    sim = scn.section("simulation")
    out = []
    for method, swarms in (("MSCIDC", scn.section("fleet").int_list("table3_swarms")),
                           ("OMS-DFC", None)):
        fast = mission_rate(scn, method, swarms, seeds, "compiled", None)
        ref = mission_rate(scn, method, swarms, seeds[:1], "python", 600.0)
        out.append(Figure(f"engine {method}", fast, "sim-s/s", ref, "per-tick loop",
                          f"whole missions, seeds {seeds}; dt {sim.float('physics_dt_s')} s, "
                          f"planner {sim.float('planner_dt_s')} s; target 20,000"))
    return out


def bench_scaling(scn, quick: bool) -> list[Figure]:
    """Search-phase tick cost against fleet size (area scaled for the same UAV density)."""
    from mission.planner.factory import initial_positions, make_planner
    from mission.planner.params import PlannerParams
    from vehicle_sim.scenario.models import PhysicsParams
    from mission.bench.growth import scaled_scenario
    from vehicle_sim.seam import wire_commands, wire_observation
    from vehicle_sim.world.core import World
    out = []
    base_cost = None
    for n in (15, 150, 1500):
        k = np.sqrt(n / 15)
        big = scaled_scenario(scn, k, f"scaled x{k:.2f}")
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
    """Wall time of N missions on all cores against one core, and identical results."""
    from mission.lab.experiment import read_runs, run_experiment
    runs = 2 if quick else 10

    def experiment(out: Path, workers: int) -> tuple[float, list]:
        t0 = time.perf_counter()
        run_experiment(out, runs=runs, seed=7, scenario_path=scn.path, workers=workers,
                       progress=False)
        wall = time.perf_counter() - t0
        return wall, sorted(read_runs(out / "runs.csv"),
                            key=lambda r: (r["table"], r["method"], r["swarm_sizes"], r["run"]))
    with tempfile.TemporaryDirectory() as d:
        one, rows_one = experiment(Path(d) / "one", 1)
        many, rows_all = experiment(Path(d) / "all", os.cpu_count())
    same = rows_one == rows_all
    n = runs * 8
    return [Figure(f"monte-carlo {n} missions", many, "s wall", one, "1 worker",
                   f"{os.cpu_count()} workers; identical results: {same}; 800 missions extrapolate to "
                   f"{many / n * 800:.0f} s")]


def bench_memory(scn, quick: bool) -> list[Figure]:
    """Peak resident memory growth per mission over a sequence of missions."""
    from mission.link.runner import run_mission
    swarms = scn.section("fleet").int_list("table3_swarms")
    rss = []
    for seed in range(3 if quick else 8):
        run_mission(scn, "MSCIDC", swarms, seed, time_cap_s=1500.0)
        rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    return [Figure("peak RSS after missions", rss[-1], "MiB", rss[0], "after the first mission",
                   f"growth over {len(rss) - 1} more missions: {rss[-1] - rss[0]:.1f} MiB")]


