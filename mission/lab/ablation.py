"""Ablation: named variants of a base scenario, each a dict of scenario overrides, flown with the
experiment's seeds (common random numbers) for a list of methods.

The issue-12 use: the base is the first reading (``paper_first_reading.toml``) and each variant
applies one departure of the second reading alone, so the table says what each departure does to
each method.  A variant is only ``{table: {key: value}}``; ``--variant`` on the command line adds
any other (e.g. the DFC rules of another branch) without code:

    swarmfire ablation --methods MSCIDC,OMS-DFC --runs 100
    swarmfire ablation --variant 'wide cone=search.k_phi_rad=6.2832' --variant 'both=quench.model=paper;search.brownian_leg=abs'
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mission.lab.experiment import COLUMNS, dash, fly_all, mission_seed, opt_repr, write_csv
from mission.link.runner import REPULSION_KEYS, run_mission
from vehicle_sim.scenario import ScenarioError, load_scenario

__all__ = ["ISSUE12_VARIANTS", "parse_variant", "run_ablation", "format_ablation",
           "first_reading_path", "summarise_ablation"]

Overrides = dict[str, dict[str, Any]]

# Each departure of issue 12 alone, applied to the first reading (docs/results.md, "Second reading"),
# then combinations; "second reading" is paper.toml's every flag (tests/test_readings.py).
_CONE = {"k_phi_rad": math.pi}                                              # departure 1
_LEGS = {"brownian_leg": "abs"}                                             # 2
_QUENCH = {"quench": {"model": "paper"}}                                    # 3
_DFC_RULES = {"baselines": {"dfc_rules": "oms", "dfc_footprint_m2": 1256.6}}  # 4
_1_2_3 = {"search": {**_CONE, **_LEGS}, **_QUENCH}
ISSUE12_VARIANTS: dict[str, Overrides] = {
    "first reading": {},
    "1 cone K_phi = pi": {"search": _CONE},
    "2 |N(0,1)| legs": {"search": _LEGS},
    "3 paper quench": _QUENCH,
    "4 DFC rules": _DFC_RULES,
    "5 OMS on the imager": {"baselines": {"oms_variant": "imager"}},
    "6 per-member waypoints": {"swarm": {"member_waypoints": "per_member"}},
    "6' leader": {"swarm": {"member_waypoints": "leader"}},
    "7 shared launch sites": {"fleet": {"baseline_start": "swarm_sites"}},
    "1+2+3": _1_2_3,
    "1+2+3+4": {**_1_2_3, **_DFC_RULES},
    "second reading, per-member": {**_1_2_3, "swarm": {"member_waypoints": "per_member"},
                                   **_DFC_RULES},
    "second reading": {**_1_2_3, "swarm": {"member_waypoints": "leader"}, **_DFC_RULES},
}


def first_reading_path() -> Path:
    return Path(__file__).parent.parent / "scenarios" / "paper_first_reading.toml"


def _value(text: str) -> Any:
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    for cast in (int, float):
        try:
            return cast(t)
        except ValueError:
            pass
    return t.strip("'\"")


def parse_variant(text: str) -> tuple[str, Overrides]:
    """``NAME=table.key=value[;table.key=value...]`` -> (NAME, overrides)."""
    name, sep, rest = text.partition("=")
    if not sep or not name.strip() or not rest.strip():
        raise ValueError(f"--variant: expected NAME=TABLE.KEY=VALUE[;TABLE.KEY=VALUE...], got {text!r}")
    out: Overrides = {}
    for item in rest.split(";"):
        lhs, sep, value = item.partition("=")
        table, dot, key = lhs.strip().partition(".")
        if not sep or not dot or not table or not key:
            raise ValueError(f"--variant {name!r}: expected TABLE.KEY=VALUE, got {item!r}")
        out.setdefault(table, {})[key] = _value(value)
    return name.strip(), out


def _check(base, name: str, overrides: Overrides) -> None:
    """Every overridden key must exist in the base scenario (a typo is an error, not a no-op)."""
    for table, values in overrides.items():
        for key in values:
            if key not in base.data.get(table, {}):
                raise ScenarioError(f"{base.path}: [{table}] {key}: no such parameter "
                                    f"(variant {name!r})")
    from vehicle_sim.scenario.models import PhysicsParams
    from mission.planner.params import PlannerParams
    scn = base.with_overrides(overrides)
    PlannerParams.from_scenario(scn, PhysicsParams.from_scenario(scn))


def _one(args) -> dict:
    base_path, name, overrides, method, swarms, run, seed = args
    scn = load_scenario(base_path).with_overrides(overrides)
    r = run_mission(scn, method, swarms, seed)
    # MSCIDC's repulsion counts (issue 22) are empty for a method without repulsion
    return {"variant": name, "method": method, "swarm_sizes": dash(r.swarm_sizes),
            "run": run, "seed": seed, "completed": int(r.completed),
            **{k: opt_repr(getattr(r, k)) for k in ("detection_time_s", "mission_time_s", "fer",
                                                    "dfc_buffer_s") + REPULSION_KEYS}}


def run_ablation(variants: dict[str, Overrides], methods: list[str], runs: int, seed: int,
                 out: str | Path, base_path: str | Path | None = None,
                 workers: int | None = None, progress: bool = True) -> list[dict]:
    """Fly every (variant, method, run); write ``out/ablation.csv``; return the rows."""
    base = load_scenario(base_path or first_reading_path())
    for name, ov in variants.items():
        _check(base, name, ov)
    fleet = base.section("fleet")
    t3 = fleet.int_list("table3_swarms")
    n = fleet.int("n_uavs", lo=1)
    jobs = [(str(base.path), name, ov, m, t3 if m == "MSCIDC" else [n], r, mission_seed(seed, r))
            for name, ov in variants.items() for m in methods for r in range(runs)]
    rows = fly_all(_one, jobs, "ablation", workers, progress, chunksize=4)
    write_csv(Path(out) / "ablation.csv", rows)
    return rows


def _mean_se(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    a = np.asarray(values, dtype=float)
    se = float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else float("nan")
    return float(a.mean()), se


def summarise_ablation(rows: list[dict]) -> list[dict]:
    """One row per (variant, method), in the order first seen: means (and standard errors) over
    the completed missions; detection and mission time in minutes."""
    out = []
    for v, m in dict.fromkeys((r["variant"], r["method"]) for r in rows):
        sel = [r for r in rows if (r["variant"], r["method"]) == (v, m)]
        done = [r for r in sel if int(r["completed"])]
        out.append({"variant": v, "method": m,
                    **{k: _mean_se([float(r[col]) / scale for r in done])
                       for k, (col, scale) in COLUMNS.items()},
                    "buffer_s": float(np.mean([float(r.get("dfc_buffer_s") or 0.0) for r in sel])),
                    "completed": len(done), "runs": len(sel)})
    return out


def format_ablation(rows: list[dict], markdown: bool = False) -> str:
    s = summarise_ablation(rows)
    if markdown:
        lines = ["| variant | method | detection (min) | mission (min) | FER | DFC buffer (s) "
                 "| completed |", "|---|---|---|---|---|---|---|"]
        for c in s:
            lines.append(f"| {c['variant']} | {c['method']} | {c['detection_min'][0]:.2f} "
                         f"(±{c['detection_min'][1]:.2f}) | {c['mission_min'][0]:.2f} "
                         f"(±{c['mission_min'][1]:.2f}) | {c['fer'][0]:.3f} (±{c['fer'][1]:.3f}) "
                         f"| {c['buffer_s']:.1f} | {c['completed']}/{c['runs']} |")
        return "\n".join(lines)
    lines = [f"{'variant':28s} {'method':12s} {'det (min)':>14s} {'mission (min)':>15s} "
             f"{'FER':>14s} {'done':>8s}"]
    for c in s:
        lines.append(f"{c['variant']:28s} {c['method']:12s} "
                     f"{c['detection_min'][0]:7.2f} ±{c['detection_min'][1]:5.2f} "
                     f"{c['mission_min'][0]:8.2f} ±{c['mission_min'][1]:5.2f} "
                     f"{c['fer'][0]:7.3f} ±{c['fer'][1]:5.3f} {c['completed']:4d}/{c['runs']}")
    return "\n".join(lines)

