"""Every scenario at compiled speed (issue 18; docs/performance.md, "Resources and wind"): the
realistic scenario (``mission/scenarios/realistic.toml``: resources and wind) on the compiled
loop beside the paper's (the one ``swarmfire bench --scenario`` names) on the same loop, same
run, same seeds, and the per-tick loop (the planner's step from Python, as the other links fly
it) for reference.  Each figure is sim-s per wall second; the note adds the rate per CPU second
of this process (the machines are shared: CPU time is what one core delivers).
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from mission.bench.core import timed_missions
from mission.bench.figure import Figure

__all__ = ["bench_realistic", "realistic_scenario_path", "HORIZON_S"]

HORIZON_S = 1800.0        # every mission flown to this sim time or to its end, on both scenarios


def realistic_scenario_path() -> Path:
    return Path(str(resources.files("mission").joinpath("scenarios/realistic.toml")))


def _rate(scn, method, seeds, engine) -> tuple[float, float, float]:
    """(sim s per wall s, sim s per CPU s, sim s flown) over ``seeds``, after a short warm-up."""
    sim, wall, cpu = timed_missions(scn, method, None, seeds, engine, HORIZON_S)
    return sim / wall, sim / cpu, sim


def bench_realistic(scn, quick: bool) -> list[Figure]:
    from vehicle_sim.scenario import load_scenario
    real = load_scenario(realistic_scenario_path())
    seeds = [1, 2] if quick else [1, 2, 3, 4]
    note = f"seeds {seeds}, each to {HORIZON_S:g} s or its end"
    out = []
    for method in ("MSCIDC", "OMS-DFC"):
        paper, paper_cpu, _ = _rate(scn, method, seeds, "compiled")
        fast, fast_cpu, sim = _rate(real, method, seeds, "compiled")
        tick, _, _ = _rate(real, method, seeds[:1], "python")
        out.append(Figure(f"realistic {method} (compiled)", fast, "sim-s/s", paper,
                          f"{scn.name}, compiled",
                          f"per CPU s: {fast_cpu:,.0f} vs {paper_cpu:,.0f}; {sim:.0f} sim s; "
                          f"per-tick loop {tick:,.0f} sim-s/s (x{fast / tick:.0f}); "
                          f"{note}"))
    return out
