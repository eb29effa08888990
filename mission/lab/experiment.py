"""Monte-Carlo experiments of the paper: Table II (MSCIDC, each swarm split of the scenario's
[fleet]) and Table III (five methods on the scenario's fleet; the paper's: 15 UAVs).  The paper's
values stand beside ours only for a scenario that declares itself the paper's
(``[scenario] reproduces = "paper"``).

Results are appended to ``DIR/runs.csv`` one mission at a time as they finish, so an interrupted
experiment keeps everything it computed and resumes by skipping the missions already in the file;
``DIR/summary.json`` is rebuilt from the file, so a resumed run gives the same tables as an
uninterrupted one.  Mission seeds are derived from the experiment seed and the run index only, so
every method and swarm configuration flies run r with the same seed (common random numbers).

``methods`` adds plug-in planners to Table III as extra rows on the same seeds; a mission whose
planner fails the seam's check goes to ``DIR/failures.csv`` instead (both: docs/planners.md).
"""
from __future__ import annotations

import csv
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mission.planner.factory import METHODS
from mission.planner.protocol import PlannerError
from mission.planner.registry import resolve
from mission.link.runner import run_mission
from vehicle_sim.scenario import Scenario, load_scenario

__all__ = ["PAPER_TABLE2", "PAPER_TABLE3", "Job", "plan_jobs", "run_experiment", "summarise",
           "format_tables", "fleet_titles", "shows_paper", "mission_seed", "CSV_FIELDS",
           "progress_bar", "fly_all", "write_csv", "table3_methods", "opt_repr", "dash", "fmt"]

# The paper's values: (mean detection time [min], mean mission time [min], mean FER)
PAPER_TABLE2 = {"3": (41.82, 107.01, 1.029), "5": (31.03, 81.19, 0.642),
                "6": (27.59, 83.27, 0.550), "7": (24.13, 71.56, 0.477)}
PAPER_TABLE3 = {"Uniform-DFC": (66.10, 217.47, 1.808), "Normal-DFC": (56.63, 192.39, 1.518),
                "Levy-DFC": (52.59, 184.14, 1.398), "OMS-DFC": (52.63, 180.11, 1.319),
                "MSCIDC": (24.13, 71.56, 0.477)}
METRICS = ("detection_min", "mission_min", "fer")
PAPER_METHODS = tuple(PAPER_TABLE3)         # Table III's rows in the paper's order
METRIC_TITLES = {"detection_min": "detection (min)", "mission_min": "mission (min)", "fer": "FER"}
# each metric's runs.csv column and its unit's divisor (times in minutes)
COLUMNS = {"detection_min": ("detection_time_s", 60.0), "mission_min": ("mission_time_s", 60.0),
           "fer": ("fer", 1.0)}

# resource counts per mission (issue 14; 0 in scenarios without [water] / [battery]): refills
# at a water source, battery swaps at a base, vehicles the autopilot's failsafe took out
RESOURCE_FIELDS = ["refills", "swaps", "lost_to_failsafe"]
# MSCIDC's repulsion per mission (issue 22; empty for a method without it): repulsions begun,
# repulsion legs flown to their waypoint, swarm-seconds on a repulsion leg
REPULSION_FIELDS = ["repulsions", "repulsion_legs", "repulsion_time_s"]
# the mission's measures (MissionResult's attributes; empty where undefined, e.g. no detection)
MEASURE_FIELDS = ["detection_time_s", "mission_time_s", "fer", "burnt_area_m2", "sim_time_s",
                  "dfc_buffer_s"]
CSV_FIELDS = (["table", "method", "swarm_sizes", "run", "seed", "completed"] + MEASURE_FIELDS
              + RESOURCE_FIELDS + REPULSION_FIELDS)
# runs files written before the DFC rules' buffer time, then the resource counts, then the
# repulsion counts were recorded (read, never resumed into)
_READABLE = [set(CSV_FIELDS[:n]) for n in (len(CSV_FIELDS), -7, -6, -3)]
FAILURE_FIELDS = ["table", "method", "swarm_sizes", "run", "seed", "error"]


def mission_seed(experiment_seed: int, run: int) -> int:
    """The seed of run ``run``: a 32-bit draw from SeedSequence([experiment_seed, run])."""
    return int(np.random.SeedSequence([int(experiment_seed), int(run)]).generate_state(1)[0])


def dash(sizes) -> str:
    """Swarm sizes as runs.csv names them: ``3-2-2``."""
    return "-".join(map(str, sizes))


def opt_repr(x) -> str:
    """A value as runs.csv keeps it: repr (exact for a float), empty for None."""
    return "" if x is None else repr(x)


def table3_methods(rows: list[dict]) -> tuple[str, ...]:
    """Table III's methods: the paper's five, then the plug-ins of ``rows`` in the order flown."""
    return PAPER_METHODS + tuple(dict.fromkeys(r["method"] for r in rows if r["table"] == "table3"
                                               and r["method"] not in PAPER_METHODS))


@dataclass(frozen=True)
class Job:
    table: str            # "table2" or "table3"
    method: str
    swarm_sizes: tuple[int, ...]
    run: int
    seed: int

    @property
    def key(self) -> tuple:
        return (self.table, self.method, dash(self.swarm_sizes), self.run)


def plan_jobs(scenario: Scenario, runs: int, seed: int, methods=METHODS) -> list[Job]:
    """Table II: MSCIDC for every swarm split; Table III: every other method of ``methods`` (the
    paper's five by default; plug-ins too), one with the ``swarms`` hook on the Table III split,
    any other on all the UAVs.  Table III's MSCIDC row is Table II's row with the Table III split,
    flown once and reported in both tables."""
    fleet = scenario.section("fleet")
    n_uavs = fleet.int("n_uavs", lo=1)
    splits = fleet.int_lists("table2_swarms")
    t3 = tuple(fleet.int_list("table3_swarms"))
    for s in splits + [list(t3)]:
        if sum(s) != n_uavs:
            raise ValueError(f"{scenario.path}: [fleet] swarm split {s} does not add up to n_uavs={n_uavs}")
    swarms = {m: resolve(m).swarms for m in methods}     # a bad name fails here, before any run
    configs = [("table2", "MSCIDC", tuple(split)) for split in splits]
    if t3 not in {tuple(x) for x in splits}:
        configs.append(("table3", "MSCIDC", t3))
    configs += [("table3", m, t3 if swarms[m] else (n_uavs,)) for m in methods if m != "MSCIDC"]
    return [Job(table, m, sw, r, mission_seed(seed, r)) for r in range(runs)
            for table, m, sw in configs]


def _run_job(args) -> dict:
    scenario_path, job = args       # the parent read the file first: its notice, if any, is given
    return _job_row(load_scenario(scenario_path, notice=False), job)


def _run_job_text(args) -> dict:
    """A Dask task: the scenario travels as its TOML text, so a worker on another machine needs
    the package but not the file."""
    from vehicle_sim.scenario.load import loads_scenario
    scenario_path, text, job = args
    return _job_row(loads_scenario(text, scenario_path, notice=False), job)


def _job_row(scn: Scenario, job: Job) -> dict:
    """The job's runs.csv row, or (its planner failed the seam's check) a failures.csv row."""
    row = {"table": job.table, "method": job.method, "swarm_sizes": dash(job.swarm_sizes),
           "run": job.run, "seed": job.seed}
    try:
        res = run_mission(scn, job.method, list(job.swarm_sizes), job.seed)
    except PlannerError as exc:
        return dict(row, error=str(exc))
    return dict(row, completed=int(res.completed),              # in the order of CSV_FIELDS
                **{f: opt_repr(getattr(res, f)) for f in MEASURE_FIELDS},
                **{f: str(getattr(res, f)) for f in RESOURCE_FIELDS},
                **{f: opt_repr(getattr(res, f)) for f in REPULSION_FIELDS})


def _key(row: dict) -> tuple:
    return (row["table"], row["method"], row["swarm_sizes"], int(row["run"]))


def read_runs(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if rows and set(rows[0]) not in _READABLE:
        raise ValueError(f"{path}: not a swarmfire runs file (columns {sorted(rows[0])})")
    return rows


def run_experiment(out_dir: str | Path, runs: int = 100, seed: int = 1,
                   scenario_path: str | None = None, workers: int | None = None,
                   progress: bool = True, scheduler: str | None = None,
                   methods=METHODS) -> dict:
    """Run (or resume) the Monte-Carlo into ``out_dir``; returns the summary.

    ``methods``: the Table III methods (the paper's five by default), built-in or plug-in.

    ``scheduler`` (e.g. ``"tcp://host:8786"``) runs the missions on that existing Dask cluster
    instead of local worker processes (``workers`` is then ignored); rows are appended as they
    finish either way, and the results are identical (docs/scale-out.md)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scn = load_scenario(scenario_path)
    path = str(scn.path)
    jobs = plan_jobs(scn, runs, seed, methods)
    csv_path = out / "runs.csv"
    failures_path = out / "failures.csv"
    failures_path.unlink(missing_ok=True)      # this invocation's failures only
    failed: list[dict] = []
    previous = read_runs(csv_path)
    if previous and set(previous[0]) != set(CSV_FIELDS):
        raise ValueError(f"{csv_path}: written before the dfc_buffer_s, resource or repulsion "
                         "columns existed; resume needs a runs file of this version (use a new "
                         "--out)")
    done = {_key(r) for r in previous}
    todo = [j for j in jobs if j.key not in done]

    def results():
        for row in _execute(todo, path, workers or os.cpu_count() or 1, scheduler):
            bar.update(1)
            if "error" in row:
                failed.append(row)
                append_rows(failures_path, FAILURE_FIELDS, [row])
            else:
                yield row
    with progress_bar(len(jobs), "missions", progress, initial=len(jobs) - len(todo)) as bar:
        append_rows(csv_path, CSV_FIELDS, results())
    keys = {j.key for j in jobs}
    summary = summarise([r for r in read_runs(csv_path) if _key(r) in keys], scn)
    summary["failed"] = sorted(failed, key=_key)
    summary["experiment"] = {"runs": runs, "seed": seed, "scenario": path, "missions": len(jobs)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True))
    return summary


def append_rows(path: Path, fields: list[str], rows) -> None:
    """Append every row of the iterable ``rows`` to the CSV file ``path`` as it comes, flushed
    (nothing computed is lost on interruption); a new or empty file gets the header first."""
    new = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        if new:
            w.writeheader()
        for row in rows:
            w.writerow(row)
            fh.flush()


def _execute(jobs: list[Job], scenario_path: str, workers: int, scheduler: str | None = None):
    """Yield one CSV row per job, in the order they finish: in this process (``workers <= 1``),
    in local worker processes, or on the Dask cluster whose scheduler is named."""
    if not jobs:
        return
    if scheduler:
        yield from _execute_dask(jobs, scenario_path, scheduler)
    elif workers <= 1:
        yield from (_run_job((scenario_path, j)) for j in jobs)
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            futures = [ex.submit(_run_job, (scenario_path, j)) for j in jobs]
            yield from (fut.result() for fut in as_completed(futures))


def _execute_dask(jobs: list[Job], scenario_path: str, scheduler: str):
    """Missions as Dask tasks on an existing cluster.  ``pure=False``: every mission is its own
    task; ``retries=2``: a mission whose task raised is re-run; a mission whose worker was lost
    is re-run elsewhere by the scheduler itself.  Mission seeds come from the job, so where a
    mission runs never changes its result."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise RuntimeError("--scheduler needs Dask: pip install 'swarmfire[dask]'") from None
    text = Path(scenario_path).read_text(encoding="utf-8")
    with Client(scheduler, set_as_default=False) as client:
        futures = [client.submit(_run_job_text, (scenario_path, text, j), pure=False, retries=2)
                   for j in jobs]
        try:
            for fut in dask_completed(futures, loop=client.loop):
                yield fut.result()
        finally:
            client.cancel([f for f in futures if not f.done()])


def progress_bar(total: int, desc: str, enabled: bool, initial: int = 0, unit: str = "mission"):
    """A tqdm bar of missions on stderr, shown only when ``enabled`` and stderr is a terminal."""
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit=unit, desc=desc,
                disable=not (enabled and sys.stderr.isatty()), dynamic_ncols=True)


def fly_all(one, jobs: list, desc: str, workers: int | None, progress: bool,
            chunksize: int = 1) -> list[dict]:
    """``one(job)`` for every job on a pool of ``workers`` processes (default: all cores), the
    rows in job order (the sweep's and the ablation's missions)."""
    rows = []
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as ex, \
            progress_bar(len(jobs), desc, progress) as bar:
        for row in ex.map(one, jobs, chunksize=chunksize):
            rows.append(row)
            bar.update(1)
    return rows


def write_csv(path: Path, rows: list[dict], fields: list[str] | None = None) -> None:
    """``rows`` (one dict a row) to a new CSV file: the columns ``fields`` (default the first
    row's keys), None and a missing key written empty."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields or list(rows[0]), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"mean": None, "std": None, "q1": None, "median": None, "q3": None}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "q1": float(q1), "median": float(med), "q3": float(q3)}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _cell(rows: list[dict]) -> dict:
    stats = {k: _stats([float(r[col]) / scale for r in rows if int(r["completed"])])
             for k, (col, scale) in COLUMNS.items()}
    done = sum(int(r["completed"]) for r in rows)
    return {**{k: stats[k]["mean"] for k in METRICS},
            # resource counts: means over every mission flown (completed or not), 0 in old runs
            "resources": {f: _mean([float(r.get(f) or 0) for r in rows]) for f in RESOURCE_FIELDS},
            # repulsion counts: means over every mission that reports them (none in old runs)
            "repulsion": {f: _mean([float(r[f]) for r in rows if r.get(f) not in (None, "")])
                          for f in REPULSION_FIELDS},
            **{f"{k}_stats": stats[k] for k in METRICS},
            "runs": len(rows), "completed": done, "incomplete": len(rows) - done,
            "incomplete_seeds": sorted(int(r["seed"]) for r in rows if not int(r["completed"]))}


def fleet_summary(scenario: Scenario) -> dict:
    """The scenario's own fleet, which every table names: its UAV count and Table III split."""
    fleet = scenario.section("fleet")
    return {"n_uavs": fleet.int("n_uavs", lo=1), "table3_swarms": fleet.int_list("table3_swarms")}


def summarise(rows: list[dict], scenario: Scenario) -> dict:
    """Tables II and III of ``rows``.  The paper's values and our ratios to them are filled in
    only for a scenario that declares itself the paper's (``[scenario] reproduces = "paper"``):
    on any other they belong to another scenario, and stay None."""
    fleet = scenario.section("fleet")
    t3 = dash(fleet.int_list("table3_swarms"))
    paper = scenario.reproduces == "paper"

    def cell(sel: list[dict], ref: tuple | None) -> dict:
        c = _cell(sel)
        ref = ref if paper and ref else (None,) * len(METRICS)
        c["paper"] = dict(zip(METRICS, ref))
        c["ratio"] = {k: c[k] / p if c[k] is not None and p else None for k, p in zip(METRICS, ref)}
        return c

    table2, table3 = {}, {}
    for split in fleet.int_lists("table2_swarms"):
        n, key = str(len(split)), dash(split)
        sel = [r for r in rows if r["method"] == "MSCIDC" and r["swarm_sizes"] == key]
        table2[n] = dict(cell(sel, PAPER_TABLE2.get(n)), swarm_sizes=key)
    for m in table3_methods(rows):
        sel = [r for r in rows if r["method"] == m and (m != "MSCIDC" or r["swarm_sizes"] == t3)]
        table3[m] = cell(sel, PAPER_TABLE3.get(m))
    oms, ms = table3["OMS-DFC"], table3["MSCIDC"]
    red = {k: (1 - ms[k] / oms[k]) * 100 if ms[k] is not None and oms[k] else None for k in METRICS}
    resources = any(c["resources"][f] for t in (table2, table3) for c in t.values()
                    for f in RESOURCE_FIELDS if c["resources"][f] is not None)
    paper_red = {k: (1 - m / o) * 100 for k, m, o in zip(METRICS, PAPER_TABLE3["MSCIDC"],
                                                          PAPER_TABLE3["OMS-DFC"])}
    return {"table2": table2, "table3": table3,
            "fleet": fleet_summary(scenario), "reproduces": scenario.reproduces,
            "resources": resources or any(t in scenario.data for t in ("water", "battery")),
            "reduction_vs_oms_pct": red, "paper_reduction_vs_oms_pct": paper_red if paper else None}


def fmt(x: float | None, nd: int = 2) -> str:
    """``x`` with ``nd`` decimals; "-" for None (no finished mission) or a non-finite value."""
    return "-" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def fleet_titles(fleet: dict) -> tuple[str, str]:
    """The titles of Tables II and III with the scenario's own fleet (``summary["fleet"]``)."""
    t3 = fleet["table3_swarms"]
    return (f"Table II: MSCIDC for different swarm numbers ({fleet['n_uavs']} UAVs)",
            f"Table III: performance of the methods ({fleet['n_uavs']} UAVs; MSCIDC with the "
            f"{len(t3)}-swarm split {dash(t3)})")


def shows_paper(summary: dict) -> bool:
    """Whether the summary's scenario declared itself the paper's (its tables carry the paper's
    columns)."""
    return summary["reproduces"] == "paper"


def format_tables(summary: dict) -> str:
    paper = shows_paper(summary)
    w = max([14] + [len(m) for m in summary["table3"]])     # a plug-in's name may be long
    width = 25 if paper else 16          # ours / paper / ratio, or ours alone
    hdr = f"{'':{w}s} | " + " | ".join(f"{METRIC_TITLES[k]:^{width}s}" for k in METRICS) + " | runs"
    sub = (f"{'':{w}s} | " + " | ".join(
        (f"{'ours':>7s} {'paper':>7s} {'ratio':>6s}  " if paper else f"{'ours':>15s} ")
        for _ in METRICS) + " | done/all")
    res_cols = bool(summary.get("resources"))
    if res_cols:           # per mission: refills, battery swaps, vehicles lost to a failsafe
        hdr += " | refills  swaps   lost"
        sub += " | per mission (means)"
    lines = []
    for title, table, label in zip(fleet_titles(summary["fleet"]), ("table2", "table3"),
                                   ("{} swarms", "{}")):
        if lines:
            lines.append("")
        lines += [title, hdr, sub]
        for name, c in summary[table].items():
            parts = [f"{fmt(c[k], nd):>7s} {fmt(c['paper'][k], nd):>7s} "
                     f"{fmt(c['ratio'][k]):>6s}  " if paper else f"{fmt(c[k], nd):>15s} "
                     for k, nd in zip(METRICS, (2, 2, 3))]
            extra = ""
            if res_cols:
                r = c.get("resources") or {}
                extra = " | " + " ".join(f"{fmt(r.get(f), 1):>6s}" for f in RESOURCE_FIELDS)
            lines.append(f"{label.format(name):{w}s} | " + " | ".join(parts)
                         + f" | {c['completed']}/{c['runs']}" + extra)
            st = {k: c[f"{k}_stats"] for k in METRICS}
            lines.append(f"{'':{w}s}   " + "  ".join(
                f"{k}: sd {fmt(st[k]['std'])} IQR [{fmt(st[k]['q1'])}, {fmt(st[k]['q3'])}]"
                for k in METRICS))
    red, pr = summary["reduction_vs_oms_pct"], summary.get("paper_reduction_vs_oms_pct")
    lines += ["", "MSCIDC reduction against OMS-DFC: " + ", ".join(
        f"{k} {fmt(red[k], 1)}%" + (f" (paper {fmt(pr[k], 1)}%)" if paper and pr else "")
        for k in METRICS)]
    inc = [(t, n, c["incomplete"]) for t in ("table2", "table3") for n, c in summary[t].items() if c["incomplete"]]
    if inc:
        lines.append("Incomplete missions (time cap reached, excluded from the means): " +
                     ", ".join(f"{t} {n}: {k}" for t, n, k in inc))
    failed = summary.get("failed") or []
    if failed:
        lines.append(f"Failed missions ({len(failed)}; planner errors, in failures.csv, not in "
                     "runs.csv; a resumed experiment flies them again):")
        lines += [f"  {f['table']} {f['method']} swarms {f['swarm_sizes']} run {f['run']} "
                  f"seed {f['seed']}: {f['error']}" for f in failed]
    return "\n".join(lines)
