"""``swarmfire calibrate``: one protocol for the world constants the paper does not give.

The paper gives neither the imager's spread σ of eq 8, nor the UAVs' quench rate r_q (eqs 12-13,
through the spray flow W_r), nor the search step L_s of eq 17.  They are **world** constants:
every method flies the same imager, the same sprayer and (for L_s) the same walk of eq 17.  We fix
them once, by fitting the three rows of Table III whose methods the paper specifies least
ambiguously, the random walks (Uniform-, Normal-, Levy-DFC: detection time, mission time and FER,
nine numbers).  Everything else (MSCIDC, OMS-DFC, Table II) is then a **prediction**, never fitted.

The protocol (common random numbers, the loss with its penalty for capped missions, optuna's
seeded TPE sampler re-seeded per trial so a resumed calibration ends with exactly the trials of an
uninterrupted one, trial 0 the scenario's own values, the near-best fits' predictions, the best
fit re-measured, every mission after the fit cached in a CSV): docs/results.md, "Calibration".
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import re
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from mission.lab.experiment import (COLUMNS, METRICS, PAPER_TABLE2, PAPER_TABLE3, _mean,
                                   append_rows, dash, fmt as _f, mission_seed, progress_bar)
from mission.link.runner import run_mission
from vehicle_sim.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["WALK_METHODS", "CalibrationError", "Constant", "CONSTANTS", "DEFAULT_FIT", "INCOMPLETE_PENALTY",
           "cells", "loss", "run_calibration", "format_report", "calibrated_toml"]

WALK_METHODS = ("Uniform-DFC", "Normal-DFC", "Levy-DFC")    # the fitted rows of Table III
PREDICTED_METHODS = ("MSCIDC", "OMS-DFC")                    # predicted, never fitted

# A capped mission adds this much loss per unit fraction of capped missions: 10 % capped costs
# as much as every one of the nine cells being off by a factor exp(sqrt(0.1)) = 1.37.
INCOMPLETE_PENALTY = 1.0


@dataclass(frozen=True)
class Constant:
    """One world constant the calibration may fit: scenario key, physically sane bounds, why."""
    table: str
    key: str
    symbol: str
    lo: float
    hi: float
    why: str

    @property
    def name(self) -> str:
        return f"{self.table}.{self.key}"


# The candidates.  Bounds are what the hardware or the geometry allows (docs/results.md,
# "Calibration", gives the sources); all are fitted on a log scale (they are rates and lengths).
CONSTANTS: dict[str, Constant] = {c.name: c for c in (
    Constant("quench", "water_rate_kg_per_s", "W_r", 0.5, 4.0,
             "spray flow of one UAV, 30 L/min to 240 L/min: from a battery multirotor emptying "
             "a 40 L hopper (the largest agricultural spray drones') in 80 s, to twice the "
             "hose-fed 111 L/min of the paper scenario; sets r_q = W_r / CF of eqs 12-13"),
    Constant("sensors", "sigma_m", "sigma", 60.0, 600.0,
             "eq 8 spread with gamma fixed at 0.95: detection within sigma*sqrt(-2 ln gamma) = "
             "19 m to 192 m of a front, from the nadir footprint of a 40 deg thermal camera at "
             "50 m AGL (50 tan 20 deg = 18 m half-width) to a flaming front seen obliquely a "
             "few hundred metres off; the gamma-sigma pair is degenerate in eq 8, so only "
             "sigma is fitted"),
    Constant("search", "levy_step_m", "L_s", 150.0, 1500.0,
             "eq 17's step L_s, shared by every walk: from a few imager footprints (150 m) to "
             "1.5 km, at which the Levy walk's longest legs (20 L_s = 30 km) cross the 10 km "
             "area three times and the Uniform walk's mean leg (0.5 L_s) is 750 m"),
    Constant("baselines", "dfc_footprint_m2", "A_fp", 314.0, 5027.0,
             "ground one DFC sprayer wets at a time (the two DFC rules, docs/baselines.md): a "
             "disc of 20 m to 80 m diameter, pi (10 m)^2 to pi (40 m)^2, i.e. half to twice "
             "the 40 m spray swath"),
)}
# Chosen by the one-at-a-time check of docs/results.md ("Calibration: which constants"):
DEFAULT_FIT = ("quench.water_rate_kg_per_s", "sensors.sigma_m", "search.levy_step_m")


# -- the nine numbers and the loss ----------------------------------------------------------------
def cells(rows: list[dict], cap_s: float) -> dict:
    """Per row label (the method; MSCIDC's other splits are "MSCIDC a-b-c"), the means of the fit (capped missions at the cap) and of the experiment
    (finished missions only), and the counts.  ``rows``: one dict per mission with method,
    completed, detection_time_s, mission_time_s (None when not reached), fer."""
    out = {}
    for m in sorted({r["label"] for r in rows}):
        sel = [r for r in rows if r["label"] == m]
        done = [r for r in sel if r["completed"]]
        fit = {"detection_min": [(r["detection_time_s"] if r["detection_time_s"] is not None
                                  else cap_s) / 60 for r in sel],
               "mission_min": [(r["mission_time_s"] if r["completed"] else cap_s) / 60
                               for r in sel],
               "fer": [r["fer"] for r in sel]}
        out[m] = {**{k: float(np.mean(v)) for k, v in fit.items()},
                  "completed_means": {k: _mean([r[col] / scale for r in done])
                                      for k, (col, scale) in COLUMNS.items()},
                  "se": {k: _se(v) for k, v in fit.items()},
                  "runs": len(sel), "completed": len(done)}
    return out


def loss(cell: dict, paper: dict[str, tuple[float, float, float]] | None = None,
         penalty: float = INCOMPLETE_PENALTY) -> float:
    """Mean over the cells of ln(ours/paper)² plus ``penalty`` x the fraction of capped
    missions (over the methods in ``paper``; default the three walks of Table III)."""
    paper = paper or {m: PAPER_TABLE3[m] for m in WALK_METHODS}
    terms, runs, capped = [], 0, 0
    for m, target in paper.items():
        c = cell[m]
        for k, p in zip(METRICS, target):
            terms.append(math.log(c[k] / p) ** 2)
        runs += c["runs"]
        capped += c["runs"] - c["completed"]
    return float(np.mean(terms)) + penalty * capped / runs


def _se(xs):
    return float(np.std(xs, ddof=1) / math.sqrt(len(xs))) if len(xs) > 1 else 0.0


# -- flying missions ------------------------------------------------------------------------------
@lru_cache(maxsize=4)
def _base(path: str) -> Scenario:
    return load_scenario(path)


def _scenario(path: str, values: dict[str, float]) -> Scenario:
    over: dict[str, dict] = {}
    for name, v in values.items():
        table, key = name.split(".", 1)
        over.setdefault(table, {})[key] = float(v)
    return _base(path).with_overrides(over) if over else _base(path)


def _fly(job: tuple) -> dict:
    path, values, label, method, swarms, run, seed, cap = job
    r = run_mission(_scenario(path, dict(values)), method, list(swarms) if swarms else None,
                    seed, time_cap_s=cap)
    return {"label": label, "method": method, "swarm_sizes": dash(r.swarm_sizes), "run": run,
            "seed": seed, "completed": bool(r.completed), "detection_time_s": r.detection_time_s,
            "mission_time_s": r.mission_time_s, "fer": float(r.fer)}


@contextmanager
def _flyer(workers: int):
    """``fly(jobs) -> rows`` in job order: in this process (``workers <= 1``) or on one pool kept
    for the whole command (the numba engines load once per worker)."""
    if workers <= 1:
        yield lambda jobs: [_fly(j) for j in jobs]
        return
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        yield lambda jobs: list(pool.map(_fly, jobs, chunksize=1))
    finally:
        pool.shutdown(cancel_futures=True)


@dataclass
class _Calibration:
    """What every step of one calibration flies with: the pool's ``fly``, the output directory,
    the base scenario, the experiment seed, the time cap and whether to show progress bars."""
    fly: Callable
    out: Path
    scn: Scenario
    seed: int
    cap: float
    progress: bool

    def jobs(self, values: dict, methods, runs: int, splits=()) -> list[tuple]:
        """Runs 0..runs-1 of every method (MSCIDC with the Table III split) and of MSCIDC with
        every other split in ``splits``, all with the experiment's seeds."""
        swarms = self.scn.section("fleet").int_list("table3_swarms")
        items = tuple(sorted(values.items()))
        rows = [(m, tuple(swarms) if m == "MSCIDC" else None, m) for m in methods]
        rows += [(f"MSCIDC {dash(s)}", tuple(s), "MSCIDC") for s in splits
                 if list(s) != list(swarms)]
        return [(str(self.scn.path), items, label, m, sw, r, mission_seed(self.seed, r), self.cap)
                for label, sw, m in rows for r in range(runs)]


# -- the calibration ------------------------------------------------------------------------------
class CalibrationError(ValueError):
    """A calibration that cannot start or resume as asked; the message says why."""


def run_calibration(out_dir: str | Path, scenario_path: str | None = None, runs: int = 30,
                    trials: int = 24, seed: int = 1, workers: int | None = None,
                    resume: bool = False, fit: tuple[str, ...] = DEFAULT_FIT,
                    time_cap_s: float | None = None, near_best: int = 5,
                    remeasure_runs: int = 100, table2: bool = True,
                    sensitivity: bool = False, scenario_out: str | Path | None = None,
                    bounds: dict[str, tuple[float, float]] | None = None,
                    progress: bool = True) -> dict:
    """Fit ``fit`` to the three random-walk rows of Table III, then predict; returns the report
    dict (also written to DIR/report.json and DIR/report.md)."""
    import optuna

    t_start = time.perf_counter()
    out = Path(out_dir)
    scn = load_scenario(scenario_path)
    path = str(scn.path)
    consts = _constants(scn, fit, bounds or {})
    cap = float(time_cap_s) if time_cap_s is not None else scn.section("simulation").float("time_cap_s")
    if runs < 2 or trials < 1:
        raise CalibrationError("calibrate: needs --runs >= 2 and --trials >= 1")
    # the scenario's text is part of the protocol: a resume on a changed model is refused
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    protocol = {"scenario": path, "scenario_sha256": digest, "runs": runs, "seed": seed,
                "time_cap_s": cap, "fit": [c.name for c in consts],
                "bounds": {c.name: [c.lo, c.hi] for c in consts},
                "penalty": INCOMPLETE_PENALTY, "methods": list(WALK_METHODS)}
    journal = out / "study.journal"
    if journal.exists() and not resume:
        raise CalibrationError(f"{out}: holds a calibration already (study.journal); pass "
                               f"--resume to continue it or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(
        str(journal)))
    study = optuna.create_study(study_name="calibrate", storage=storage, direction="minimize",
                                load_if_exists=True)
    if study.user_attrs.get("protocol") is None:
        study.set_user_attr("protocol", protocol)
        # trial 0: the scenario's own values, clipped into the bounds
        study.enqueue_trial({c.name: min(max(scn.section(c.table).float(c.key), c.lo), c.hi)
                             for c in consts})
    elif study.user_attrs["protocol"] != protocol:
        raise CalibrationError(f"{out}: the calibration there used {study.user_attrs['protocol']}; "
                               f"this one asks for {protocol}: resume with the same options")
    dists = {c.name: optuna.distributions.FloatDistribution(c.lo, c.hi, log=True) for c in consts}
    with _flyer(workers or os.cpu_count() or 1) as fly:
        cal = _Calibration(fly, out, scn, seed, cap, progress)
        _fit(study, dists, cal, runs, trials, near_best)
        fits = _near_best(study, near_best)
        report = {"protocol": protocol, "trials": _trial_table(study), "pruned": _pruned_table(study),
                  "best": fits[0], "near_best": fits,
                  "sensitivity": _sensitivity(cal, runs) if sensitivity else None,
                  "predictions": _predictions(cal, fits, runs),
                  "remeasure": _remeasure(cal, fits[0], remeasure_runs, table2)}
    report["wall_time_s"] = time.perf_counter() - t_start
    report["load_average"] = list(os.getloadavg())
    target = Path(scenario_out) if scenario_out else out / f"{Path(path).stem}_calibrated.toml"
    target.write_text(calibrated_toml(Path(path).read_text(encoding="utf-8"), fits[0], consts, report))
    load_scenario(target)                    # the written scenario must load and validate
    report["scenario_out"] = str(target)
    (out / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True))
    (out / "report.md").write_text(format_report(report))
    return report


def _constants(scn: Scenario, fit, bounds: dict) -> list[Constant]:
    consts = []
    for name in bounds:
        if name not in fit:
            raise CalibrationError(f"calibrate: --bounds {name}: not among the fitted constants")
    for name in fit:
        if name not in CONSTANTS:
            raise CalibrationError(f"calibrate: --fit {name}: not a calibratable world constant "
                                   f"(expected some of {', '.join(CONSTANTS)})")
        c = CONSTANTS[name]
        if name in bounds:
            lo, hi = (float(x) for x in bounds[name])
            if not 0 < lo < hi:
                raise CalibrationError(f"calibrate: --bounds {name}={lo}:{hi}: expected 0 < lo < hi")
            c = Constant(c.table, c.key, c.symbol, lo, hi, c.why + " (bounds set by --bounds)")
        if c.key not in scn.data.get(c.table, {}):
            raise ScenarioError(f"{scn.path}: [{c.table}] {c.key}: missing, cannot be fitted")
        consts.append(c)
    if not consts:
        raise CalibrationError("calibrate: --fit names no constant")
    return consts


# Cheapest first: a trial is stopped early once it cannot enter the near-best set (below).
FIT_ORDER = ("Levy-DFC", "Normal-DFC", "Uniform-DFC")


def lower_bound(cell: dict, runs: int, penalty: float = INCOMPLETE_PENALTY) -> float:
    """The loss of a trial of which only the methods in ``cell`` have flown, counting the
    others as perfect: never above the loss the whole trial will have."""
    terms, capped = 0.0, 0
    for m, c in cell.items():
        terms += sum(math.log(c[k] / p) ** 2 for k, p in zip(METRICS, PAPER_TABLE3[m]))
        capped += c["runs"] - c["completed"]
    return terms / (3 * len(WALK_METHODS)) + penalty * capped / (runs * len(WALK_METHODS))


def _fit(study, dists, cal: _Calibration, runs, trials, near_best):
    """Ask, fly, tell until ``trials`` trials have finished.  A trial whose lower bound after
    one or two methods already reaches the ``near_best``-th best loss is pruned: it can be
    neither the best fit nor a near-best one, and the third method (the Uniform walk, whose
    capped missions are the slowest to fly) is saved."""
    import optuna
    from optuna.trial import TrialState
    finished = lambda: study.get_trials(  # noqa: E731
        deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))
    initial = min(len(finished()), trials)
    with progress_bar(trials, "calibrate", cal.progress, initial, unit="trial") as bar:
        while len(finished()) < trials:
            stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            if stale:                  # interrupted mid-trial: re-fly it with the same constants
                trial = optuna.trial.Trial(study, stale[0]._trial_id)   # (optuna: no public handle)
            else:
                # a fresh sampler per trial, seeded by (seed, trials done): resumable exactly
                n_done = len(finished())
                study.sampler = optuna.samplers.TPESampler(
                    seed=int(np.random.SeedSequence([cal.seed, n_done]).generate_state(1)[0]),
                    n_startup_trials=max(3, min(10, trials // 4)), multivariate=True)
                trial = study.ask(dists)
            done = sorted(t.value for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
            bar_k = done[near_best - 1] if len(done) >= near_best else math.inf
            cell: dict = {}
            for step, m in enumerate(FIT_ORDER):
                cell.update(cells(cal.fly(cal.jobs(trial.params, (m,), runs)), cal.cap))
                bound = lower_bound(cell, runs)
                if step < len(FIT_ORDER) - 1 and bound >= bar_k:
                    break
            trial.set_user_attr("cells", cell)
            if len(cell) < len(FIT_ORDER):
                trial.report(bound, step)
                study.tell(trial, state=TrialState.PRUNED)
            else:
                study.tell(trial, loss(cell))
            bar.update(1)
            bar.set_postfix(best=f"{study.best_value:.4f}")


def _trial_table(study) -> list[dict]:
    from optuna.trial import TrialState
    return [{"number": t.number, "params": t.params, "loss": t.value, "cells": t.user_attrs["cells"]}
            for t in study.get_trials(states=(TrialState.COMPLETE,))]


def _pruned_table(study) -> list[dict]:
    from optuna.trial import TrialState
    return [{"number": t.number, "params": t.params, "lower_bound": t.intermediate_values[max(t.intermediate_values)],
             "cells": t.user_attrs["cells"]} for t in study.get_trials(states=(TrialState.PRUNED,))]


def _near_best(study, k: int) -> list[dict]:
    """The ``k`` lowest-loss trials, best first (ties broken by trial number)."""
    ranked = sorted(_trial_table(study), key=lambda t: (t["loss"], t["number"]))
    return ranked[:max(1, k)]


# -- after the fit: sensitivity, predictions, re-measurement (each mission cached in a CSV) -------
_CACHE_FIELDS = ["tag", "label", "method", "swarm_sizes", "run", "seed", "completed",
                 "detection_time_s", "mission_time_s", "fer"]


def _cached(cal: _Calibration, name: str, tag: str, jobs: list[tuple], bar) -> list[dict]:
    """Fly ``jobs`` not yet in ``cal.out / name`` (rows keyed by tag, label, run), append them as
    they finish, and return every job's row in job order."""
    csv_path = cal.out / name
    have = {}
    if csv_path.exists():
        with csv_path.open(newline="") as fh:
            for r in csv.DictReader(fh):
                have[(r["tag"], r["label"], int(r["run"]))] = _parse_row(r)
    todo = [j for j in jobs if (tag, j[2], j[5]) not in have]

    def flown():
        for start in range(0, len(todo), 64):        # fly in chunks: an interruption loses little
            for row in cal.fly(todo[start:start + 64]):
                have[(tag, row["label"], row["run"])] = row
                yield dict(row, tag=tag)              # None written empty
            bar.update(len(todo[start:start + 64]))
    append_rows(csv_path, _CACHE_FIELDS, flown())
    bar.update(len(jobs) - len(todo))
    return [have[(tag, j[2], j[5])] for j in jobs]


def _parse_row(r: dict) -> dict:
    num = lambda x: None if x == "" else float(x)  # noqa: E731
    return {"label": r["label"], "method": r["method"], "swarm_sizes": r["swarm_sizes"],
            "run": int(r["run"]), "seed": int(r["seed"]), "completed": r["completed"] == "True",
            "detection_time_s": num(r["detection_time_s"]), "mission_time_s": num(r["mission_time_s"]),
            "fer": float(r["fer"])}


# One-at-a-time: every candidate at its two bounds, and constants the walks never read (to show
# they do not move the nine numbers at all).  Values for the latter: twice the paper scenario's.
NOT_SEEN_BY_WALKS = ("sensors.temperature_decay_length_m", "search.xi_k")


def _sensitivity(cal: _Calibration, runs: int) -> dict:
    data = cal.scn.data
    points = [("base", {})]
    for name, c in CONSTANTS.items():
        if c.key in data.get(c.table, {}):
            points += [(f"{name}={c.lo:g}", {name: c.lo}), (f"{name}={c.hi:g}", {name: c.hi})]
    for name in NOT_SEEN_BY_WALKS:
        table, key = name.split(".", 1)
        if key in data.get(table, {}):
            v = 2 * float(data[table][key])
            points.append((f"{name}={v:g}", {name: v}))
    res = {}
    with progress_bar(len(points) * runs * len(WALK_METHODS), "sensitivity", cal.progress) as bar:
        for tag, values in points:
            cell = cells(_cached(cal, "sensitivity.csv", tag, cal.jobs(values, WALK_METHODS, runs),
                                 bar), cal.cap)
            res[tag] = {"values": values, "cells": cell, "loss": loss(cell)}
    return res


def _predictions(cal: _Calibration, fits: list[dict], runs: int) -> dict:
    """Table III's rows never fitted (MSCIDC, OMS-DFC), per near-best fit, and their spread."""
    per_fit = []
    with progress_bar(len(cal.jobs({}, PREDICTED_METHODS, runs)) * len(fits), "predictions",
                      cal.progress) as bar:
        for f in fits:
            rows = _cached(cal, "predictions.csv", f"trial {f['number']}",
                           cal.jobs(f["params"], PREDICTED_METHODS, runs), bar)
            per_fit.append({"number": f["number"], "params": f["params"],
                            "cells": cells(rows, cal.cap)})
    spread = {label: {k: _spread([p["cells"][label]["completed_means"][k] for p in per_fit])
                      for k in METRICS} for label in per_fit[0]["cells"]}
    return {"runs": runs, "per_fit": per_fit, "spread": spread}


def _spread(xs: list) -> dict | None:
    """Mean, min and max of the values that are not None (None if none is)."""
    xs = [x for x in xs if x is not None]
    return ({"mean": float(np.mean(xs)), "min": float(np.min(xs)), "max": float(np.max(xs))}
            if xs else None)


def _remeasure(cal: _Calibration, best: dict, runs: int, table2: bool) -> dict | None:
    if runs < 2:
        return None
    splits = cal.scn.section("fleet").int_lists("table2_swarms") if table2 else []
    jobs = cal.jobs(best["params"], WALK_METHODS + PREDICTED_METHODS, runs, splits)
    with progress_bar(len(jobs), "re-measure", cal.progress) as bar:
        cell = cells(_cached(cal, "remeasure.csv", f"trial {best['number']}", jobs, bar), cal.cap)
    return {"runs": runs, "number": best["number"], "cells": cell, "loss": loss(cell)}


# -- outputs: the fitted scenario and the report --------------------------------------------------
def calibrated_toml(text: str, best: dict, consts: list[Constant], report: dict) -> str:
    """The base scenario's text with each fitted value replaced in place (its line keeps its
    comment, with the calibration's note in front) and the scenario renamed."""
    lines = text.splitlines()
    for c in consts:            # (the bounds of the protocol)
        lines = _replace(lines, c.table, c.key, repr(float(best["params"][c.name])),
                         f"calibrated ({c.symbol}, bounds [{c.lo:g}, {c.hi:g}]; swarmfire "
                         f"calibrate, see docs/parameters.md and results.md); was")
    name = tomllib.loads(text).get("scenario", {}).get("name", "scenario")
    lines = _replace(lines, "scenario", "name", f'"{name}_calibrated"', None)
    p = report["protocol"]
    head = [f"# Calibrated by `swarmfire calibrate` (docs/results.md, \"Calibration\"): "
            f"{', '.join(c.name for c in consts)} fitted",
            f"# to Table III's Uniform-, Normal- and Levy-DFC rows, {p['runs']} runs x 3 methods per "
            f"trial, {len(report['trials']) + len(report['pruned'])} trials, seed {p['seed']};",
            f"# best loss {best['loss']:.4f} (trial {best['number']}). Every other value is the base "
            f"scenario's ({Path(p['scenario']).name})."]
    return "\n".join(head + lines) + "\n"


def _replace(lines: list[str], table: str, key: str, value: str, note: str | None) -> list[str]:
    header = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
    current, out, done = None, [], False
    for line in lines:
        m = header.match(line)
        if m:
            current = m.group(1).strip()
        elif current == table and not done and re.match(rf"^\s*{re.escape(key)}\s*=", line):
            old = line.split("=", 1)[1].split("#", 1)
            comment = old[1].strip() if len(old) > 1 else ""
            # the old comment explained the old value: keep only what it was
            tail = f"  # {note} {old[0].strip()}" if note else (f"  # {comment}" if comment else "")
            line = f"{key} = {value}{tail}"
            done = True
        out.append(line)
    if not done:
        raise ScenarioError(f"[{table}] {key}: not found in the base scenario's text")
    return out


def format_report(rep: dict) -> str:
    """The calibration report as Markdown: the fit, the near-best fits, the predictions, the
    best fit re-measured and the sensitivity."""
    p = rep["protocol"]
    best = rep["best"]
    L = ["# Calibration report", "",
         f"Scenario {p['scenario']}; fitted {', '.join(p['fit'])} to Table III's Uniform-, Normal- "
         f"and Levy-DFC rows; {p['runs']} runs per method per trial (seeds of `swarmfire experiment "
         f"--seed {p['seed']}`), {len(rep['trials']) + len(rep['pruned'])} trials, time cap {p['time_cap_s']:.0f} s. "
         f"Loss: mean of ln(ours/paper)^2 over the nine cells + {p['penalty']} x fraction of capped "
         f"missions (capped missions count at the cap). Wall time {rep['wall_time_s'] / 60:.1f} min, "
         f"load average at the end {', '.join(f'{x:.2f}' for x in rep['load_average'])}.", "",
         "## Fitted constants", "", "| constant | bounds | fitted | why these bounds |", "|---|---|---|---|"]
    for name in p["fit"]:
        c = CONSTANTS[name]
        lo, hi = p["bounds"][name]
        edge = " (at a bound)" if min(abs(best["params"][name] / lo - 1), abs(best["params"][name] / hi - 1)) < 0.05 else ""
        L.append(f"| `{name}` ({c.symbol}) | [{lo:g}, {hi:g}] | {best['params'][name]:.4g}{edge} | {c.why} |")
    L += ["", f"## The fit (best trial {best['number']}, loss {best['loss']:.4f}; means over every "
              f"mission, a capped one at the cap, as in the loss)", "",
          "| method | detection (min) ours / paper | mission (min) ours / paper | FER ours / paper | done |",
          "|---|---|---|---|---|"]
    re_ = rep.get("remeasure")
    for m in WALK_METHODS:
        pp = PAPER_TABLE3[m]
        rows = [(p["runs"], best["cells"][m])]
        if re_:
            rows.append((re_["runs"], re_["cells"][m]))
        for runs, c in rows:
            L.append(f"| {m} ({runs} runs) | {_f(c['detection_min'])} / {pp[0]} | "
                     f"{_f(c['mission_min'])} / {pp[1]} | {_f(c['fer'], 3)} / {pp[2]} | "
                     f"{c['completed']}/{c['runs']} |")
    if re_:
        L += ["", f"Loss of the best fit re-measured at {re_['runs']} runs: {re_['loss']:.4f} "
                  f"(trial estimate at {p['runs']} runs: {best['loss']:.4f})."]
    L += (_near_best_md(rep) + _predictions_md(rep) + _remeasured_md(rep)
          + _sensitivity_md(rep))
    L += ["", f"Fitted scenario: {rep.get('scenario_out', '-')}"]
    return "\n".join(L) + "\n"


def _near_best_md(rep: dict) -> list[str]:
    """The near-best fits and how many trials came within 10 % of the best."""
    p, best = rep["protocol"], rep["best"]
    L = ["", f"## Near-best fits (the {len(rep['near_best'])} lowest losses)", "",
          "| trial | loss | " + " | ".join(p["fit"]) + " |", "|---|---|" + "---|" * len(p["fit"])]
    for f in rep["near_best"]:
        L.append(f"| {f['number']} | {f['loss']:.4f} | " +
                 " | ".join(f"{f['params'][n]:.4g}" for n in p["fit"]) + " |")
    within = [t for t in rep["trials"] if t["loss"] <= 1.1 * best["loss"]]
    L += ["", f"Trials within 10 % of the best loss: {len(within)} of {len(rep['trials'])} finished; "
              f"{len(rep['pruned'])} more were stopped early (after the Levy or Normal walk, their "
              f"loss could no longer enter the near-best set)."]
    return L


def _predictions_md(rep: dict) -> list[str]:
    """The rows never fitted, per near-best fit, and their spread across fits."""
    pr = rep["predictions"]
    L = ["", f"## Predictions (never fitted): {pr['runs']} runs per near-best fit, means over "
         "finished missions", "", "| row | trial | detection (min) | mission (min) | FER | done |",
         "|---|---|---|---|---|---|"]
    for label in pr["spread"]:
        for pf in pr["per_fit"]:
            L.append(f"| {label} | {pf['number']} | {_means_md(pf['cells'][label])} |")
        s = pr["spread"][label]
        paper = _paper_row(label)
        L.append(f"| **{label} across fits** | min-max | " + " | ".join(
            "-" if s[k] is None else f"{s[k]['min']:.{3 if k == 'fer' else 2}f}-{s[k]['max']:.{3 if k == 'fer' else 2}f}"
            for k in METRICS) + " | |")
        if paper:
            L.append(f"| {label} paper | | {paper[0]} | {paper[1]} | {paper[2]} | |")
    return L


def _remeasured_md(rep: dict) -> list[str]:
    """Every row of the best fit re-measured at more runs (none without)."""
    re_ = rep.get("remeasure")
    if not re_:
        return []
    L = ["", f"## Best fit re-measured at {re_['runs']} runs (all rows; means over finished "
              f"missions, as `swarmfire experiment` reports them)", "",
          "| row | detection (min) | mission (min) | FER | done | paper |", "|---|---|---|---|---|---|"]
    for label, c in re_["cells"].items():
        paper = _paper_row(label)
        paper = "-" if paper is None else f"{paper[0]} / {paper[1]} / {paper[2]}"
        L.append(f"| {label} | {_means_md(c)} | {paper} |")
    ms, oms = re_["cells"].get("MSCIDC"), re_["cells"].get("OMS-DFC")
    if ms and oms:
        red = {k: (1 - ms["completed_means"][k] / oms["completed_means"][k]) * 100
               for k in METRICS if ms["completed_means"][k] and oms["completed_means"][k]}
        L += ["", "MSCIDC's reduction against OMS-DFC (positive: MSCIDC better): " + ", ".join(
            f"{k} {v:+.1f} %" for k, v in red.items())
              + " (paper: detection +54.2 %, mission +60.3 %, FER +63.8 %)."]
    return L


def _sensitivity_md(rep: dict) -> list[str]:
    """The one-at-a-time sensitivity table (none without)."""
    p = rep["protocol"]
    if not rep.get("sensitivity"):
        return []
    L = ["", f"## Sensitivity, one at a time ({p['runs']} runs, the fit's seeds; capped missions "
         "at the cap)", "", "| setting | " + " | ".join(f"{m.split('-')[0]} det / mis / FER"
                                                       for m in WALK_METHODS) + " | loss |",
         "|---|" + "---|" * (len(WALK_METHODS) + 1)]
    for tag, s in rep["sensitivity"].items():
        L.append(f"| {tag} | " + " | ".join(
            f"{s['cells'][m]['detection_min']:.1f} / {s['cells'][m]['mission_min']:.1f} / "
            f"{s['cells'][m]['fer']:.3f} ({s['cells'][m]['completed']}/{s['cells'][m]['runs']})"
            for m in WALK_METHODS) + f" | {s['loss']:.4f} |")
    return L


def _means_md(c: dict) -> str:
    """A cell's means over finished missions and its count, as table columns."""
    cm = c["completed_means"]
    return (f"{_f(cm['detection_min'])} | {_f(cm['mission_min'])} | {_f(cm['fer'], 3)} | "
            f"{c['completed']}/{c['runs']}")


def _paper_row(label: str):
    if label in PAPER_TABLE3:
        return PAPER_TABLE3[label]
    if label.startswith("MSCIDC "):
        return PAPER_TABLE2.get(str(len(label.split(" ", 1)[1].split("-"))))
    return None
