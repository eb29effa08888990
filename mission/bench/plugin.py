"""The plug-in path's cost: a planner from ``module:Class`` runs in the per-tick loop (the world
compiled, the planner in Python, the seam's boundary check once per tick), beside the compiled
mission loop of MSCIDC in the same run (docs/performance.md, docs/planners.md).

Run from a checkout: the worked example ``examples.lawnmower:Lawnmower`` is not in the package.
"""
from __future__ import annotations

import time

import numpy as np

from mission.bench.core import mission_rate
from mission.bench.figure import Figure

__all__ = ["bench_plugin", "EXAMPLE"]

EXAMPLE = "examples.lawnmower:Lawnmower"
HORIZON_S = 3600.0        # every mission flown to this sim time or to its end, for every method


def _rate(scn, method, seeds, engine="compiled") -> tuple[float, float]:
    """(sim s per wall s, wall us per planner tick) over ``seeds``, after a warm-up mission."""
    rate = mission_rate(scn, method, None, seeds, engine, HORIZON_S)
    return rate, 1e6 * scn.section("simulation").float("planner_dt_s") / rate


def _check_cost_us(n: int, repeat: int = 20000) -> float:
    """Wall us of one boundary check (``command_problem``) of n vehicles' commands."""
    from mission.planner.protocol import command_problem
    from vehicle_sim.seam import Commands
    cmd = Commands(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, dtype=bool))
    t0 = time.perf_counter()
    for _ in range(repeat):
        command_problem(cmd, n)
    return 1e6 * (time.perf_counter() - t0) / repeat


def bench_plugin(scn, quick: bool) -> list[Figure]:
    seeds = [1, 2] if quick else [1, 2, 3, 4]
    note = f"seeds {seeds}, each to {HORIZON_S:g} s or its end"
    ms, ms_us = _rate(scn, "MSCIDC", seeds)
    lm, lm_us = _rate(scn, EXAMPLE, seeds)
    pt, pt_us = _rate(scn, "mission.planner.builtin:MSCIDC", seeds)
    n = scn.section("fleet").int("n_uavs", lo=1)
    return [
        Figure("plugin lawnmower (per tick)", lm, "sim-s/s", ms, "MSCIDC compiled loop",
               f"{lm_us:.0f} us/tick against {ms_us:.1f}; {note}"),
        Figure("plugin MSCIDC (per tick)", pt, "sim-s/s", ms, "MSCIDC compiled loop",
               f"the compiled planner as a plug-in: {pt_us:.0f} us/tick; {note}"),
        Figure("seam check per tick", _check_cost_us(n), "us", lm_us, "lawnmower tick",
               f"command_problem on {n} vehicles' commands"),
    ]
