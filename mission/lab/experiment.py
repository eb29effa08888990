"""Monte-Carlo experiments of the paper: Table II (MSCIDC, each swarm split of the scenario's
[fleet]) and Table III (five methods on the scenario's fleet; the paper's: 15 UAVs).  The paper's
values stand beside ours only for a scenario that declares itself the paper's
(``[scenario] reproduces = "paper"``).

Results are appended to ``DIR/runs.csv`` one mission at a time as they finish, so an interrupted
experiment keeps everything it computed and resumes by skipping the missions already in the file;
``DIR/summary.json`` is rebuilt from the file, so a resumed run gives the same tables as an
uninterrupted one.  Mission seeds are derived from the experiment seed and the run index only, so
every method and swarm configuration flies run r with the same seed (common random numbers).

``methods`` adds plug-in planners (docs/planners.md) to Table III beside the paper's five: each
flies the same seeds as extra rows.  A mission whose planner fails the seam's check
(``PlannerError``) is not a result: it goes to ``DIR/failures.csv`` and the summary's ``failed``
list, every other mission still runs, and a resumed experiment flies it again.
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
           "progress_bar", "fly_all", "write_csv"]

# The paper's values: (mean detection time [min], mean mission time [min], mean FER)
PAPER_TABLE2 = {"3": (41.82, 107.01, 1.029), "5": (31.03, 81.19, 0.642),
                "6": (27.59, 83.27, 0.550), "7": (24.13, 71.56, 0.477)}
PAPER_TABLE3 = {"Uniform-DFC": (66.10, 217.47, 1.808), "Normal-DFC": (56.63, 192.39, 1.518),
                "Levy-DFC": (52.59, 184.14, 1.398), "OMS-DFC": (52.63, 180.11, 1.319),
                "MSCIDC": (24.13, 71.56, 0.477)}
METRICS = ("detection_min", "mission_min", "fer")

# resource counts per mission (issue 14; 0 in scenarios without [water] / [battery]): refills
# at a water source, battery swaps at a base, vehicles the autopilot's failsafe took out
RESOURCE_FIELDS = ["refills", "swaps", "lost_to_failsafe"]
# MSCIDC's repulsion per mission (issue 22; empty for a method without it): repulsions begun,
# repulsion legs flown to their waypoint, swarm-seconds on a repulsion leg
REPULSION_FIELDS = ["repulsions", "repulsion_legs", "repulsion_time_s"]
CSV_FIELDS = (["table", "method", "swarm_sizes", "run", "seed", "completed", "detection_time_s",
               "mission_time_s", "fer", "burnt_area_m2", "sim_time_s", "dfc_buffer_s"]
              + RESOURCE_FIELDS + REPULSION_FIELDS)
# runs files written before the DFC rules' buffer time, then the resource counts, then the
# repulsion counts were recorded (read, never resumed into)
_OLD_CSV_FIELDS = CSV_FIELDS[:-7]
_OLD_CSV_FIELDS_2 = CSV_FIELDS[:-6]
_OLD_CSV_FIELDS_3 = CSV_FIELDS[:-3]
FAILURE_FIELDS = ["table", "method", "swarm_sizes", "run", "seed", "error"]


def mission_seed(experiment_seed: int, run: int) -> int:
    """The seed of run ``run``: a 32-bit draw from SeedSequence([experiment_seed, run])."""
    return int(np.random.SeedSequence([int(experiment_seed), int(run)]).generate_state(1)[0])


@dataclass(frozen=True)
class Job:
    table: str            # "table2" or "table3"
    method: str
    swarm_sizes: tuple[int, ...]
    run: int
    seed: int

    @property
    def key(self) -> tuple:
        return (self.table, self.method, "-".join(map(str, self.swarm_sizes)), self.run)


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
    jobs = []
    for r in range(runs):
        s = mission_seed(seed, r)
        for split in splits:
            jobs.append(Job("table2", "MSCIDC", tuple(split), r, s))
        if t3 not in {tuple(x) for x in splits}:
            jobs.append(Job("table3", "MSCIDC", t3, r, s))
        for m in methods:
            if m != "MSCIDC":
                jobs.append(Job("table3", m, t3 if swarms[m] else (n_uavs,), r, s))
    return jobs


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
    try:
        res = run_mission(scn, job.method, list(job.swarm_sizes), job.seed)
    except PlannerError as exc:
        return {"table": job.table, "method": job.method,
                "swarm_sizes": "-".join(map(str, job.swarm_sizes)), "run": job.run,
                "seed": job.seed, "error": str(exc)}
    return {
        "table": job.table, "method": job.method,
        "swarm_sizes": "-".join(map(str, job.swarm_sizes)), "run": job.run, "seed": job.seed,
        "completed": int(res.completed),
        "detection_time_s": "" if res.detection_time_s is None else repr(res.detection_time_s),
        "mission_time_s": "" if res.mission_time_s is None else repr(res.mission_time_s),
        "fer": repr(res.fer), "burnt_area_m2": repr(res.burnt_area_m2),
        "sim_time_s": repr(res.sim_time_s), "dfc_buffer_s": repr(res.dfc_buffer_s),
        **{f: str(_total(getattr(res, f, 0))) for f in RESOURCE_FIELDS},
        **{f: "" if getattr(res, f, None) is None else repr(getattr(res, f))
           for f in REPULSION_FIELDS},
    }


def _total(x) -> int:
    """A MissionResult resource count: a total, or per vehicle (summed)."""
    return int(np.sum(x)) if x is not None else 0


def read_runs(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if rows and set(rows[0]) not in (set(CSV_FIELDS), set(_OLD_CSV_FIELDS), set(_OLD_CSV_FIELDS_2),
                                     set(_OLD_CSV_FIELDS_3)):
        raise ValueError(f"{path}: not a swarmfire runs file (columns {sorted(rows[0])})")
    return rows


def _check_resumable(rows: list[dict], path: Path) -> None:
    if rows and set(rows[0]) != set(CSV_FIELDS):
        raise ValueError(f"{path}: written before the dfc_buffer_s, resource or repulsion columns "
                         "existed; "
                         "resume needs a runs file of this version (use a new --out)")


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
    _check_resumable(previous, csv_path)
    done = {(r["table"], r["method"], r["swarm_sizes"], int(r["run"])) for r in previous}
    todo = [j for j in jobs if j.key not in done]
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    workers = workers or os.cpu_count() or 1
    bar = progress_bar(len(jobs), "missions", progress, initial=len(jobs) - len(todo))
    with csv_path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        if new_file:
            writer.writeheader()
            fh.flush()
        for row in _execute(todo, path, workers, scheduler):
            if "error" in row:
                failed.append(row)
                _append_failure(failures_path, row)
            else:
                writer.writerow(row)
                fh.flush()          # nothing computed is lost on interruption
            bar.update(1)
    bar.close()
    rows = [r for r in read_runs(csv_path)
            if (r["table"], r["method"], r["swarm_sizes"], int(r["run"])) in {j.key for j in jobs}]
    summary = summarise(rows, scn)
    summary["failed"] = sorted(failed, key=lambda r: (r["table"], r["method"], r["swarm_sizes"], r["run"]))
    summary["experiment"] = {"runs": runs, "seed": seed, "scenario": path, "missions": len(jobs)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True))
    return summary


def _append_failure(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FAILURE_FIELDS)
        if new:
            w.writeheader()
        w.writerow(row)


def _execute(jobs: list[Job], scenario_path: str, workers: int, scheduler: str | None = None):
    """Yield one CSV row per job, in the order they finish: in this process (``workers <= 1``),
    in local worker processes, or on the Dask cluster whose scheduler is named."""
    if not jobs:
        return
    if scheduler:
        yield from _execute_dask(jobs, scenario_path, scheduler)
        return
    args = [(scenario_path, j) for j in jobs]
    if workers <= 1:
        for a in args:
            yield _run_job(a)
        return
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futures = [ex.submit(_run_job, a) for a in args]
        for fut in as_completed(futures):
            yield fut.result()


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


def progress_bar(total: int, desc: str, enabled: bool, initial: int = 0):
    """A tqdm bar of missions on stderr, shown only when ``enabled`` and stderr is a terminal."""
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit="mission", desc=desc,
                disable=not (enabled and sys.stderr.isatty()), dynamic_ncols=True)


def fly_all(one, jobs: list, desc: str, workers: int | None, progress: bool,
            chunksize: int = 1) -> list[dict]:
    """``one(job)`` for every job on a pool of ``workers`` processes (default: all cores), the
    rows in job order (the sweep's and the ablation's missions)."""
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as ex:
        bar = progress_bar(len(jobs), desc, progress)
        rows = []
        for row in ex.map(one, jobs, chunksize=chunksize):
            rows.append(row)
            bar.update(1)
        bar.close()
    return rows


def write_csv(path: Path, rows: list[dict]) -> None:
    """``rows`` (one dict a row, the first one's keys as the header) to a new CSV file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"mean": None, "std": None, "q1": None, "median": None, "q3": None}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "q1": float(q1), "median": float(med), "q3": float(q3)}


def _cell(rows: list[dict]) -> dict:
    done = [r for r in rows if int(r["completed"])]
    det = [float(r["detection_time_s"]) / 60 for r in done]
    mis = [float(r["mission_time_s"]) / 60 for r in done]
    fer = [float(r["fer"]) for r in done]
    sd, sm, sf = _stats(det), _stats(mis), _stats(fer)
    # resource counts: means over every mission flown (completed or not), 0 in old runs files
    res = {f: (float(np.mean([float(r.get(f) or 0) for r in rows])) if rows else None)
           for f in RESOURCE_FIELDS}
    # repulsion counts: means over every mission that reports them (none in old runs files)
    rep = {}
    for f in REPULSION_FIELDS:
        vals = [float(r[f]) for r in rows if r.get(f) not in (None, "")]
        rep[f] = float(np.mean(vals)) if vals else None
    return {"detection_min": sd["mean"], "mission_min": sm["mean"], "fer": sf["mean"],
            "resources": res, "repulsion": rep,
            "detection_min_stats": sd, "mission_min_stats": sm, "fer_stats": sf,
            "runs": len(rows), "completed": len(done), "incomplete": len(rows) - len(done),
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
    t3 = "-".join(map(str, fleet.int_list("table3_swarms")))
    paper = scenario.reproduces == "paper"
    none = (None,) * len(METRICS)
    table2, table3 = {}, {}
    for split in fleet.int_lists("table2_swarms"):
        key = "-".join(map(str, split))
        sel = [r for r in rows if r["method"] == "MSCIDC" and r["swarm_sizes"] == key]
        ref = PAPER_TABLE2.get(str(len(split)), none) if paper else none
        table2[str(len(split))] = dict(_cell(sel), swarm_sizes=key, paper=dict(zip(METRICS, ref)))
    paper_order = ("Uniform-DFC", "Normal-DFC", "Levy-DFC", "OMS-DFC", "MSCIDC")
    plugins = list(dict.fromkeys(r["method"] for r in rows if r["table"] == "table3"
                                 and r["method"] not in paper_order))   # in the order flown
    for m in paper_order + tuple(plugins):
        sel = [r for r in rows if r["method"] == m and (m != "MSCIDC" or r["swarm_sizes"] == t3)]
        ref = PAPER_TABLE3.get(m, none) if paper else none
        table3[m] = dict(_cell(sel), paper=dict(zip(METRICS, ref)))
    for table in (table2, table3):
        for cell in table.values():
            cell["ratio"] = {k: (cell[k] / cell["paper"][k] if cell[k] is not None and cell["paper"][k] else None)
                             for k in METRICS}
    oms, ms = table3["OMS-DFC"], table3["MSCIDC"]
    red = {}
    for k in ("mission_min", "fer", "detection_min"):
        red[k] = (1 - ms[k] / oms[k]) * 100 if ms[k] is not None and oms[k] else None
    resources = any(c["resources"][f] for t in (table2, table3) for c in t.values()
                    for f in RESOURCE_FIELDS if c["resources"][f] is not None)
    return {"table2": table2, "table3": table3,
            "fleet": fleet_summary(scenario), "reproduces": scenario.reproduces,
            "resources": bool(resources or _has_resources(scenario)),
            "reduction_vs_oms_pct": red,
            "paper_reduction_vs_oms_pct": _paper_reduction() if paper else None}


def _paper_reduction() -> dict:
    """MSCIDC's reduction against OMS-DFC in the paper's Table III, per cent."""
    ms, oms = PAPER_TABLE3["MSCIDC"], PAPER_TABLE3["OMS-DFC"]
    return {k: (1 - ms[i] / oms[i]) * 100 for i, k in enumerate(METRICS)}


def _has_resources(scenario: Scenario) -> bool:
    return any(t in scenario.data for t in ("water", "battery"))


def _fmt(x, nd=2):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def fleet_titles(fleet: dict | None) -> tuple[str, str]:
    """The titles of Tables II and III with the scenario's own fleet (``summary["fleet"]``)."""
    if not fleet:                    # a summary written before the fleet was recorded
        return ("Table II: MSCIDC for different swarm numbers",
                "Table III: performance of the methods")
    t3 = fleet["table3_swarms"]
    return (f"Table II: MSCIDC for different swarm numbers ({fleet['n_uavs']} UAVs)",
            f"Table III: performance of the methods ({fleet['n_uavs']} UAVs; MSCIDC with the "
            f"{len(t3)}-swarm split {'-'.join(map(str, t3))})")


def shows_paper(summary: dict) -> bool:
    """Whether the summary's scenario declared itself the paper's (its tables carry the paper's
    columns).  A summary from before ``reproduces`` was recorded: when it holds paper values."""
    if "reproduces" in summary:
        return summary["reproduces"] == "paper"
    return any(v is not None for c in summary["table3"].values() for v in c["paper"].values())


def format_tables(summary: dict) -> str:
    lines = []
    paper = shows_paper(summary)
    w = max([14] + [len(m) for m in summary["table3"]])     # a plug-in's name may be long
    width = 25 if paper else 16          # ours / paper / ratio, or ours alone
    hdr = (f"{'':{w}s} | " + " | ".join(f"{t:^{width}s}" for t in ("detection (min)",
                                                                   "mission (min)", "FER"))
           + " | runs")
    sub = (f"{'':{w}s} | " + " | ".join(
        (f"{'ours':>7s} {'paper':>7s} {'ratio':>6s}  " if paper else f"{'ours':>15s} ")
        for _ in METRICS) + " | done/all")

    res_cols = bool(summary.get("resources"))
    if res_cols:           # per mission: refills, battery swaps, vehicles lost to a failsafe
        hdr += " | refills  swaps   lost"
        sub += " | per mission (means)"

    def rows(table, label_fmt):
        for name, c in table.items():
            parts = []
            for k in METRICS:
                nd = 3 if k == "fer" else 2
                parts.append(f"{_fmt(c[k], nd):>7s} {_fmt(c['paper'][k], nd):>7s} "
                             f"{_fmt(c['ratio'][k]):>6s}  " if paper else f"{_fmt(c[k], nd):>15s} ")
            extra = ""
            if res_cols:
                r = c.get("resources") or {}
                extra = " | " + " ".join(f"{_fmt(r.get(f), 1):>6s}" for f in RESOURCE_FIELDS)
            lines.append(f"{label_fmt(name):{w}s} | " + " | ".join(parts) + f" | {c['completed']}/{c['runs']}"
                         + extra)
            spread = "  ".join(
                f"{k}: sd {_fmt(c[f'{k}_stats']['std'])} IQR [{_fmt(c[f'{k}_stats']['q1'])}, {_fmt(c[f'{k}_stats']['q3'])}]"
                for k in METRICS)
            lines.append(f"{'':{w}s}   {spread}")

    title2, title3 = fleet_titles(summary.get("fleet"))
    lines.append(title2)
    lines += [hdr, sub]
    rows(summary["table2"], lambda n: f"{n} swarms")
    lines.append("")
    lines.append(title3)
    lines += [hdr, sub]
    rows(summary["table3"], lambda n: n)
    red, pr = summary["reduction_vs_oms_pct"], summary.get("paper_reduction_vs_oms_pct")
    lines.append("")
    lines.append("MSCIDC reduction against OMS-DFC: " + ", ".join(
        f"{k} {_fmt(red[k], 1)}%" + (f" (paper {_fmt(pr[k], 1)}%)" if paper and pr else "")
        for k in ("detection_min", "mission_min", "fer")))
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
