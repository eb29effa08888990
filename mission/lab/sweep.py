"""Sensitivity sweeps: the same Monte-Carlo seeds flown with one scenario parameter varied.

Used to explain where our figures differ from the paper's (docs/results.md): every method flies
every value, so no value is chosen for one method and not the others.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mission.lab.experiment import dash, fly_all, mission_seed, write_csv
from mission.link.runner import run_mission
from vehicle_sim.scenario import ScenarioError, load_scenario

__all__ = ["parse_setting", "run_sweep", "format_sweep"]


def _number_or_name(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text.strip().strip("'\"")


def parse_setting(text: str) -> tuple[str, str, list[float]]:
    """``table.key=v1,v2,...`` -> (table, key, values).  Values are numbers, or names for a
    string field (a reading flag such as ``quench.model=paper,coupled``)."""
    try:
        lhs, rhs = text.split("=", 1)
        table, key = lhs.strip().split(".", 1)
        values = [_number_or_name(v) for v in rhs.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--set: expected TABLE.KEY=V1,V2,..., got {text!r}") from None
    if not values:
        raise ValueError(f"--set: no values in {text!r}")
    return table, key, values


def _one(args) -> dict:
    scenario_path, table, key, value, method, swarms, run, seed = args
    base = load_scenario(scenario_path)
    if key not in base.data.get(table, {}):
        raise ScenarioError(f"{base.path}: [{table}] {key}: no such parameter to sweep")
    if isinstance(value, str):
        scn = base.with_overrides({table: {key: value}})
    else:
        cast = int if isinstance(base.data[table][key], int) and float(value).is_integer() else float
        scn = base.with_overrides({table: {key: cast(value)}})
    r = run_mission(scn, method, swarms, seed)
    return {"parameter": f"{table}.{key}", "value": value, "method": method,
            "swarm_sizes": dash(r.swarm_sizes), "run": run, "seed": seed,
            "completed": int(r.completed),
            "detection_time_s": r.detection_time_s if r.detection_time_s is not None else "",
            "mission_time_s": r.mission_time_s if r.mission_time_s is not None else "",
            "fer": r.fer}


def run_sweep(setting: str, methods: list[str], runs: int, seed: int, out: str | Path,
              scenario_path: str | None = None, workers: int | None = None,
              progress: bool = True) -> list[dict]:
    table, key, values = parse_setting(setting)
    scn = load_scenario(scenario_path)
    t3 = scn.section("fleet").int_list("table3_swarms")
    jobs = [(str(scn.path), table, key, v, m, t3, r, mission_seed(seed, r))
            for v in values for m in methods for r in range(runs)]
    rows = fly_all(_one, jobs, "sweep", workers, progress)
    write_csv(Path(out) / f"sweep_{table}.{key}.csv", rows)
    return rows


def format_sweep(rows: list[dict]) -> str:
    lines = [f"{'parameter':34s} {'value':>10s} {'method':12s} {'det (min)':>9s} {'mission (min)':>13s} "
             f"{'FER':>6s} {'done':>6s}"]
    for p, v, m in sorted({(r["parameter"], r["value"], r["method"]) for r in rows}):
        sel = [r for r in rows if (r["parameter"], r["value"], r["method"]) == (p, v, m)]
        done = [r for r in sel if r["completed"]]
        det = np.mean([r["detection_time_s"] for r in done]) / 60 if done else float("nan")
        mis = np.mean([r["mission_time_s"] for r in done]) / 60 if done else float("nan")
        fer = np.mean([r["fer"] for r in done]) if done else float("nan")
        shown = f"{v:10.4g}" if not isinstance(v, str) else f"{v:>10s}"
        lines.append(f"{p:34s} {shown} {m:12s} {det:9.2f} {mis:13.2f} {fer:6.3f} {len(done):3d}/{len(sel)}")
    return "\n".join(lines)
