"""SITL in lockstep (target 4): ``swarmfire bench sitl-lockstep [--quick]`` (docs/performance.md,
"Target 4").

The paper's scenario (15 vehicles, MSCIDC's 7 swarms) as ``swarmfire sitl`` deploys it, three
processes in lockstep.  The figure is the mission layer's own sim s per wall s over the mission
phase (take-off and the set-up tick excluded), alternated with the same-run baseline without the
ground station (what the full GCS telemetry costs); also the CPU of all processes per sim s, what
the GCS received and lost, and (full run only) the wall time of the whole paper mission against
the target's 45 s for the paper's 70 minutes.

    python -m mission.bench.lockstep [--quick] [--json FILE]
"""
from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mission.bench.figure import Figure
from mission.bench.sitl import load_avg

__all__ = ["lockstep_run", "bench_sitl_lockstep", "bench_sitl_flavours"]

TARGET_SIM_S_PER_WALL_S = 100.0


def children_cpu_s() -> float:
    """User + system CPU seconds of every finished child process (and theirs): a run's CPU
    cost, which on a shared machine says more than its wall time."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def lockstep_run(seed: int = 1, time_cap_s: float | None = 600.0, gcs: bool = True,
                 scenario_path: str | None = None, wall_timeout_s: float = 900.0,
                 autopilot: str = "px4") -> dict:
    """One ``swarmfire sitl`` mission in lockstep; its mission-layer figures, the wall and CPU
    time of the whole run (all three processes) and, with the GCS, what the GCS received."""
    with tempfile.TemporaryDirectory(prefix="swarmfire-bench-ls-") as tmp:
        out, summ = Path(tmp) / "mission.json", Path(tmp) / "gcs.json"
        argv = [sys.executable, "-m", "mission.cli", "sitl", "--seed", str(seed), "--quiet",
                "--mission-out", str(out), "--wall-timeout", str(wall_timeout_s),
                "--autopilot", autopilot]
        if time_cap_s is not None:
            argv += ["--time-cap", str(time_cap_s)]
        if scenario_path is not None:
            argv += ["--scenario", str(scenario_path)]
        argv += ["--summary", str(summ)] if gcs else ["--no-gcs"]
        cpu0, wall0 = children_cpu_s(), time.monotonic()
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=wall_timeout_s + 120)
        wall, cpu = time.monotonic() - wall0, children_cpu_s() - cpu0
        if proc.returncode not in (0, 3) or not out.exists():    # 3: ended at the time cap
            raise RuntimeError(f"swarmfire sitl failed (rc {proc.returncode}):\n"
                               f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        res = json.loads(out.read_text(encoding="utf-8"))
        link = res["link"]
        row = {"gcs": gcs, "seed": seed, "time_cap_s": time_cap_s, "autopilot": autopilot,
               "completed": res["completed"], "sim_time_s": res.get("sim_time_s"),
               "mission_time_s": res["mission_time_s"], "fer": res["fer"],
               "sim_s_per_wall_s": link["sim_s_per_wall_s"], "mission_wall_s": link["mission_wall_s"],
               "run_wall_s": round(wall, 3), "cpu_s": round(cpu, 3),
               "mission_rx_frames": link["rx_frames"], "ticks": link["planner_ticks"]}
        if gcs and summ.exists():
            s = json.loads(summ.read_text(encoding="utf-8"))
            g = s.get("gcs", {})
            row.update(gcs_messages=g.get("messages"), gcs_datagrams=g.get("datagrams"),
                       gcs_lost_by_seq=sum(int(v.get("lost") or 0) for v in s.get("fleet", [])),
                       gcs_completed=s.get("completed"))
        return row


def _cpu_per_sim_ms(run: dict, short_run: dict, cap: float, short: float) -> float:
    """CPU of all processes per simulated second, net of start-up (a short run's CPU)."""
    return 1000.0 * (run["cpu_s"] - short_run["cpu_s"]) / (cap - short)


def bench_sitl_lockstep(scn=None, quick: bool = False, scenario_path: str | None = None) -> list:
    reps, cap = (1, 300.0) if quick else (3, 600.0)
    print(f"  sitl-lockstep: {reps} x (with GCS, without) alternated, {cap:.0f} sim s each "
          f"(load average {load_avg()})", flush=True)
    short = 30.0        # warms the caches; its CPU is the start-up's, taken off below
    start = {g: lockstep_run(seed=1, time_cap_s=short, gcs=g, scenario_path=scenario_path)
             for g in (False, True)}
    full, bare = [], []
    for _ in range(reps):
        full.append(lockstep_run(seed=1, time_cap_s=cap, gcs=True, scenario_path=scenario_path))
        bare.append(lockstep_run(seed=1, time_cap_s=cap, gcs=False, scenario_path=scenario_path))
    rate = statistics.median([r["sim_s_per_wall_s"] for r in full])
    base = statistics.median([r["sim_s_per_wall_s"] for r in bare])
    same = all(r["fer"] == full[0]["fer"] for r in full + bare)
    f0 = full[-1]
    figs = [
        Figure("sitl lockstep, 3 processes", rate, "sim s/wall s", base, "same, no GCS",
               f"runs {', '.join(str(r['sim_s_per_wall_s']) for r in full)} (no GCS "
               f"{', '.join(str(r['sim_s_per_wall_s']) for r in bare)}); target "
               f"{TARGET_SIM_S_PER_WALL_S:.0f}; identical results {same}; load avg {load_avg()}"),
        Figure("sitl lockstep CPU per sim s", _cpu_per_sim_ms(f0, start[True], cap, short), "ms",
               _cpu_per_sim_ms(bare[-1], start[False], cap, short), "same, no GCS",
               f"all processes, start-up taken off (a {short:.0f}-s run's CPU); GCS received "
               f"{f0.get('gcs_messages')} "
               f"frames in {f0.get('gcs_datagrams')} datagrams, lost by seq "
               f"{f0.get('gcs_lost_by_seq')}; mission layer parsed {f0['mission_rx_frames']}"),
    ]
    if not quick:
        whole = lockstep_run(seed=1, time_cap_s=None, gcs=True, scenario_path=scenario_path)
        figs.append(Figure("sitl lockstep, whole paper mission", whole["mission_wall_s"], "wall s",
                           whole["mission_time_s"] / TARGET_SIM_S_PER_WALL_S, "at 100x real time",
                           f"seed 1, mission {whole['mission_time_s']:.0f} sim s, completed "
                           f"{whole['completed']}, GCS completed {whole.get('gcs_completed')}, "
                           f"{whole['sim_s_per_wall_s']} sim s/wall s; run incl. start-up "
                           f"{whole['run_wall_s']:.1f} s"))
    return figs


def bench_sitl_flavours(scn=None, quick: bool = False, scenario_path: str | None = None) -> list:
    """The paper's 15-vehicle mission in lockstep on each autopilot flavour, alternated in one
    run (``swarmfire bench sitl-flavours``): ArduPilot's sim s per wall s beside PX4's, with the
    GCS, and whether the results are identical (they must be: lockstep is exact on both)."""
    reps, cap = (1, 300.0) if quick else (3, 600.0)
    print(f"  sitl-flavours: {reps} x (px4, ardupilot) alternated, {cap:.0f} sim s each "
          f"(load average {load_avg()})", flush=True)
    lockstep_run(seed=1, time_cap_s=30.0, gcs=True, scenario_path=scenario_path)   # warm caches
    runs = {"px4": [], "ardupilot": []}
    for _ in range(reps):
        for ap in ("px4", "ardupilot"):
            runs[ap].append(lockstep_run(seed=1, time_cap_s=cap, gcs=True,
                                         scenario_path=scenario_path, autopilot=ap))
    rate = {ap: statistics.median([r["sim_s_per_wall_s"] for r in rs]) for ap, rs in runs.items()}
    every = runs["px4"] + runs["ardupilot"]
    same = all((r["fer"], r["mission_time_s"], r["ticks"]) ==
               (every[0]["fer"], every[0]["mission_time_s"], every[0]["ticks"]) for r in every)
    return [Figure("sitl lockstep on ArduPilot", rate["ardupilot"], "sim s/wall s", rate["px4"],
                   "same run on PX4",
                   f"15 vehicles, {cap:.0f} sim s, with GCS; ardupilot runs "
                   f"{', '.join(str(r['sim_s_per_wall_s']) for r in runs['ardupilot'])}, px4 runs "
                   f"{', '.join(str(r['sim_s_per_wall_s']) for r in runs['px4'])}; identical "
                   f"results {same}; load avg {load_avg()}")]


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m mission.bench.lockstep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--json", default=None, metavar="FILE")
    a = ap.parse_args(argv)
    figs = bench_sitl_lockstep(None, a.quick, a.scenario)
    for f in figs:
        print(f.line(), flush=True)
    if a.json:
        from dataclasses import asdict
        Path(a.json).write_text(json.dumps([asdict(f) for f in figs], indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
