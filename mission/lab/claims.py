"""The paper's measurable claims, each with a verdict computed from an experiment's runs
(``swarmfire claims``; what it re-flies and writes: docs/figures.md, "The claims table").

Nothing is typed in: each verdict is the outcome of its rule (``mission.lab.verdicts``, listed on
docs/claims.md) on the numbers.  Each claim's bootstrap has its own seeded stream, so the page is
the same on every run of the same data.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mission.lab.experiment import PAPER_METHODS as METHODS, dash, fmt as _fmt, read_runs
from mission.lab.verdicts import (ABOUT_POINTS, FAILS, HOLDS, LEVEL, N_BOOT, RULES, Part, above,
                                  below, bootstrap, every, majority, supported, verdict, within,
                                  z_score)
from mission.link.runner import run_mission
from vehicle_sim.scenario import Scenario, load_scenario

__all__ = ["Claim", "Flight", "fly", "Reading", "measure_reading", "CLAIMS", "render_markdown",
           "run_claims", "REPULSION_OFF", "MERGING_OFF"]

REPULSION_OFF = {"merging": {"repulsion": "off"}}
MERGING_OFF = {"merging": {"delta_s": 1}}       # eq 22's N_qs < delta_s never true


# -- the measurements -----------------------------------------------------------------------------
@dataclass
class Flight:
    """One re-flown MSCIDC mission: what runs.csv does not carry."""
    run: int
    seed: int
    completed: bool
    detection_s: float
    mission_s: float
    fer: float
    fire_detected_s: list[float]
    fire_out_s: list[float]
    search_swarm_s: float = math.nan     # swarm-seconds searching over the mission ...
    swarm_s: float = math.nan            # ... of all swarm-seconds (searching or mitigating)
    searching_until_detected: bool | None = None   # S_s >= 1 at every sample before the last detection
    merged: bool | None = None           # a merge happened (see ``_merged``)

    @property
    def t80_s(self) -> float:
        """When 80 % of the fires (rounded up) had been detected."""
        d = np.sort(np.asarray(self.fire_detected_s, dtype=float))
        k = math.ceil(0.8 * d.size) - 1
        return float(d[k])

    def quench_s(self) -> np.ndarray:
        """Per fire: extinction minus detection (the paper's quench time Q_t^j)."""
        return np.asarray(self.fire_out_s, float) - np.asarray(self.fire_detected_s, float)


def _nan(x) -> float:
    return math.nan if x is None else float(x)


def fly(scn: Scenario, swarms: list[int], runs: dict[int, int], record: bool = False) -> list[Flight]:
    """Fly MSCIDC with ``swarms`` for every {run: seed}; ``record`` keeps the phases (every 1 s)."""
    out = []
    for run, seed in sorted(runs.items()):
        r = run_mission(scn, "MSCIDC", swarms, seed, record=record, record_every_s=1.0)
        f = Flight(run, seed, bool(r.completed), _nan(r.detection_time_s), _nan(r.mission_time_s),
                   float(r.fer), [_nan(x.detection_time_s) for x in r.fires],
                   [_nan(x.extinction_time_s) for x in r.fires])
        if record:
            _phases(f, r.timeline, r.sim_time_s)
        out.append(f)
    return out


def _phases(f: Flight, tl: dict, end_s: float) -> None:
    t = np.asarray(tl["t"], float)
    s = np.asarray(tl["searching"], float)
    q = np.asarray(tl["mitigating"], float)
    dt = np.diff(np.append(t, end_s))              # each sample holds until the next
    f.search_swarm_s = float(np.sum(s * dt))
    f.swarm_s = float(np.sum((s + q) * dt))
    before = t < (f.detection_s if math.isfinite(f.detection_s) else end_s)
    f.searching_until_detected = bool(np.all(s[before] >= 1))


@dataclass
class Reading:
    """Everything the claims are judged on, for one scenario's experiment."""
    name: str
    scenario_path: str
    runs_csv: str
    splits: list[str]                # Table II's splits, fewest swarms first
    t3: str                          # Table III's MSCIDC split
    rows: dict                       # (method, split) -> {run: row}
    flights: list[Flight]            # MSCIDC's Table III seeds re-flown, phases recorded
    no_repulsion: list[Flight]       # the same seeds, merging.repulsion = "off"
    no_merging: list[Flight]         # the same seeds, merging.delta_s = 1
    slopes: list[dict]               # Fig 6 (figures.quench_slopes)
    refly_matched: int = 0
    seconds: float = 0.0
    claims: list = field(default_factory=list)

    def cell(self, method: str, split: str | None = None) -> dict[int, dict]:
        """{run: row} of one method (MSCIDC: of ``split``, Table III's by default)."""
        if method == "MSCIDC":
            return self.rows.get((method, split or self.t3), {})
        return next((c for (m, _), c in self.rows.items() if m == method), {})

    def values(self, method: str, key: str, split: str | None = None) -> dict[int, float]:
        """{run: value} over the completed missions; times in minutes."""
        scale = 60.0 if key.endswith("_time_s") else 1.0
        return {r: float(row[key]) / scale for r, row in self.cell(method, split).items()
                if int(row["completed"])}


def _same(row: dict, f: Flight) -> bool:
    """A re-flown mission equal to its runs.csv row (the CSV keeps repr(float): exact)."""
    times = [float(row[k]) if row[k] else math.nan for k in ("detection_time_s", "mission_time_s")]
    return (bool(int(row["completed"])) == f.completed and float(row["fer"]) == f.fer
            and np.array_equal(times, [f.detection_s, f.mission_s], equal_nan=True))


def _merged(flights: list[Flight], no_merging: list[Flight]) -> None:
    """A mission merged swarms (eq 22, or the late recruitment) exactly when the same seed with
    merging off (delta_s = 1) flies differently: until eq 22's condition first holds, both take
    the same branches (repulsion), draw the same numbers and so fly the same mission."""
    off = {f.run: f for f in no_merging}
    for f in flights:
        g = off[f.run]
        f.merged = not (f.completed == g.completed and f.fer == g.fer
                        and np.array_equal(f.fire_detected_s, g.fire_detected_s, equal_nan=True)
                        and np.array_equal(f.fire_out_s, g.fire_out_s, equal_nan=True))


def measure_reading(runs_csv: str | Path, scenario_path: str | None = None) -> Reading:
    """Read the runs, re-fly MSCIDC's Table III seeds (as flown, repulsion off, merging off), run
    Fig 6's world experiment, and judge every claim."""
    from mission.lab.figures import quench_slopes
    t0 = time.perf_counter()
    scn = load_scenario(scenario_path)
    rows = read_runs(Path(runs_csv))
    if not rows:
        raise ValueError(f"{runs_csv}: no missions (expected a swarmfire experiment's runs.csv)")
    fleet = scn.section("fleet")
    splits = sorted(map(dash, fleet.int_lists("table2_swarms")), key=_nsw)
    t3_list = fleet.int_list("table3_swarms")
    t3 = dash(t3_list)
    index: dict = {}                 # (method, split) -> {run: row}
    for r in rows:
        index.setdefault((r["method"], r["swarm_sizes"]), {})[int(r["run"])] = r
    if not index.get(("MSCIDC", t3)):
        raise ValueError(f"{runs_csv}: no MSCIDC missions with the Table III split {t3} "
                         f"(is {scn.path} the scenario these runs flew?)")
    seeds = {r: int(row["seed"]) for r, row in index[("MSCIDC", t3)].items()}
    rd = Reading(scn.name, str(scn.path), str(runs_csv), splits, t3, index,
                 fly(scn, t3_list, seeds, record=True),
                 fly(scn.with_overrides(REPULSION_OFF), t3_list, seeds),
                 fly(scn.with_overrides(MERGING_OFF), t3_list, seeds),
                 quench_slopes(scn))
    rd.refly_matched = sum(_same(index[("MSCIDC", t3)][f.run], f) for f in rd.flights)
    _merged(rd.flights, rd.no_merging)
    # claim i's own bootstrap stream: adding a claim never moves another's interval
    rd.claims = [claim(rd, np.random.default_rng(np.random.SeedSequence([20, i])))
                 for i, claim in enumerate(CLAIMS)]
    rd.seconds = time.perf_counter() - t0
    return rd


# -- the claims -----------------------------------------------------------------------------------
@dataclass
class Claim:
    key: str
    title: str
    quote: str          # the paper's words
    where: str          # where the paper says it
    measure: str        # what is measured, on which missions
    parts: list[Part]
    summary: str        # the numbers behind the verdict, in one line

    @property
    def verdict(self) -> str:
        return verdict(self.parts)

    def to_dict(self) -> dict:
        return dict(asdict(self), verdict=self.verdict)


def _paired(*cells: dict[int, float]) -> list[np.ndarray]:
    """The values of the runs present in every cell, aligned by run."""
    runs = sorted(set.intersection(*(set(c) for c in cells))) if cells else []
    return [np.array([c[r] for r in runs], dtype=float) for c in cells]


def _diff(a: dict, b: dict, rng) -> tuple:
    """Paired mean difference a - b, with its interval."""
    return bootstrap(lambda x, y: x.mean(-1) - y.mean(-1), _paired(a, b), rng)


def _mean(xs: dict | list) -> float:
    xs = list(xs.values()) if isinstance(xs, dict) else xs      # a {run: value} cell, or values
    return float(np.mean(xs)) if xs else math.nan


def _nsw(split: str) -> int:
    return len(split.split("-"))


_METRIC = {"detection_time_s": ("detection time", "min"), "mission_time_s": ("mission time", "min"),
           "fer": ("FER", "")}


def _pct(ci: tuple) -> str:
    """A percentage with its confidence interval: ``12.3 % [10.1, 14.5]``."""
    return f"{_fmt(ci[0], 1)} % [{_fmt(ci[1], 1)}, {_fmt(ci[2], 1)}]"


def _about_pct(what: str, ci: tuple, centre: float) -> Part:
    """The paper's "about CENTRE %": within ABOUT_POINTS percentage points of it."""
    return within(what, ci, centre - ABOUT_POINTS, centre + ABOUT_POINTS, "%")


# Table II
def _trend(rd: Reading, rng, key: str) -> tuple[list[Part], str]:
    name, unit = _METRIC[key]
    parts = [above(f"{_nsw(a)} -> {_nsw(b)} swarms: fall in mean {name}",
                   _diff(rd.values("MSCIDC", key, a), rd.values("MSCIDC", key, b), rng), 0.0, unit)
             for a, b in zip(rd.splits, rd.splits[1:])]
    means = " -> ".join(_fmt(_mean(rd.values("MSCIDC", key, s)), 3 if key == "fer" else 1)
                        for s in rd.splits)
    unit = f" {unit}" if unit else ""
    return parts, f"{name} {means}{unit} ({', '.join(str(_nsw(s)) for s in rd.splits)} swarms)"


def claim_t2_detection(rd: Reading, rng) -> Claim:
    parts, summary = _trend(rd, rng, "detection_time_s")
    return Claim("t2-detection", "Detection time falls as the number of swarms grows",
                 "The average detection time decreases with an increase in the number of swarms.",
                 "Sec. V, Table II", "paired mean difference between consecutive swarm splits "
                 "(runs.csv, Table II rows)", parts, summary)


def claim_t2_fer(rd: Reading, rng) -> Claim:
    parts, summary = _trend(rd, rng, "fer")
    return Claim("t2-fer", "FER falls as the number of swarms grows",
                 "The FER also decreases with increase in number of swarms as fire locations are "
                 "detected at an earlier stage.", "Sec. V, Table II",
                 "paired mean difference between consecutive swarm splits (runs.csv)", parts, summary)


def claim_t2_mission(rd: Reading, rng) -> Claim:
    key = "mission_time_s"
    first, second, last = rd.splits[0], rd.splits[1], rd.splits[-1]
    c1, c2, c3 = (rd.values("MSCIDC", key, s) for s in (first, second, last))
    n1, n2, n3 = _nsw(first), _nsw(second), _nsw(last)

    def slowing(a, b, c):      # drop per added swarm, first step minus the rest
        return (a.mean(-1) - b.mean(-1)) / (n2 - n1) - (b.mean(-1) - c.mean(-1)) / (n3 - n2)
    parts = [above(f"{n1} -> {n3} swarms: fall in mean mission time", _diff(c1, c3, rng), 0, "min")]
    if n3 > n2:             # the decline needs three splits
        parts.append(above(f"the fall per added swarm is larger from {n1} to {n2} than from {n2} "
                           f"to {n3}", bootstrap(slowing, _paired(c1, c2, c3), rng), 0,
                           "min per swarm"))
    means = " -> ".join(_fmt(_mean(rd.values("MSCIDC", key, s)), 1) for s in rd.splits)
    return Claim("t2-mission", "Mission time falls with more swarms, less and less",
                 "Even though the average mission time decreases with an increase in number of "
                 "swarms, the effect declines beyond a number.", "Sec. V, Table II",
                 "paired mean differences (runs.csv); the decline: the first step's fall per added "
                 "swarm minus the later steps'", parts, f"mission time {means} min")


def claim_t2_best(rd: Reading, rng) -> Claim:
    most = rd.splits[-1]
    parts = [below(f"{_nsw(most)} minus {_nsw(s)} swarms: mean {_METRIC[k][0]}",
                   _diff(rd.values("MSCIDC", k, most), rd.values("MSCIDC", k, s), rng), 0,
                   _METRIC[k][1])
             for k in _METRIC for s in rd.splits[:-1]]
    n_ok = sum(p.outcome == HOLDS for p in parts)
    return Claim("t2-best", f"{_nsw(most)} swarms: the lowest detection time, mission time and FER",
                 "Thus the 7 swarm case has the lowest mean detection time, mission time, and "
                 "destroyed area.", "Sec. V, Table II", "paired mean differences against every "
                 "other split (runs.csv)", parts, f"lower in {n_ok} of {len(parts)} comparisons")


# The 7-swarm missions, re-flown
def claim_t80(rd: Reading, rng) -> Claim:
    done = [f for f in rd.flights if f.completed]
    t80, mis = [f.t80_s for f in done], [f.mission_s for f in done]
    ci = bootstrap(lambda a, b: 100 * a.mean(-1) / b.mean(-1), [t80, mis], rng)
    return Claim("t80", "80 % of the fires detected within 15 % of the mission",
                 "The 80% of total fire locations are detected in 15% of the total mission "
                 "duration for 7 swarm case.", "Sec. V, after Table II",
                 f"mean time of the 4th of 5 detections over mean mission time, MSCIDC "
                 f"{rd.t3} re-flown ({len(done)} completed missions)",
                 [below("4th detection / mission time", ci, 15.0, "%")],
                 f"{_fmt(_mean(t80) / 60, 1)} of {_fmt(_mean(mis) / 60, 1)} min = {_pct(ci)}")


def claim_search_share(rd: Reading, rng) -> Claim:
    fl = rd.flights
    ci = bootstrap(lambda s, t: 100 * s.sum(-1) / t.sum(-1),
                   [[f.search_swarm_s for f in fl], [f.swarm_s for f in fl]], rng)
    return Claim("search-share", "Swarms search about half of the mission time",
                 "About 50% of the total mission time, swarms perform the search operation.",
                 "Sec. V, Fig 10", "swarm-seconds searching (S_s) over all swarm-seconds "
                 f"(S_s + S_q) to each mission's end, sampled every 1 s, MSCIDC {rd.t3} re-flown "
                 f"({len(fl)} missions)",
                 [_about_pct("share of swarm-time searching", ci, 50)], _pct(ci))


def claim_detection_share(rd: Reading, rng) -> Claim:
    det, mis = _paired(rd.values("MSCIDC", "detection_time_s"), rd.values("MSCIDC", "mission_time_s"))
    ci = bootstrap(lambda a, b: 100 * a.mean(-1) / b.mean(-1), [det, mis], rng)
    return Claim("detection-share", "Detecting all five fires takes under 35 % of the mission",
                 "The Monte-Carlo analysis shows that the total time to detect all the five targets "
                 "in the search area is less than 35% of mission time.", "Sec. VI",
                 f"mean detection time over mean mission time, MSCIDC {rd.t3} (runs.csv)",
                 [below("detection / mission time", ci, 35.0, "%")],
                 f"{_fmt(det.mean() if det.size else math.nan, 1)} of "
                 f"{_fmt(mis.mean() if mis.size else math.nan, 1)} min = {_pct(ci)}")


def claim_search_kept(rd: Reading, rng) -> Claim:
    fl = [f for f in rd.flights if f.searching_until_detected is not None]
    k = sum(f.searching_until_detected for f in fl)
    return Claim("search-kept", "A swarm keeps searching until every fire is detected",
                 "It is necessary to maintain searching swarms to identify the unattended fires "
                 "until all the fire locations are detected. The introduction of global regulative "
                 "repulsion achieved this feature and the Monte-Carlo simulation results shown in "
                 "Fig. 10b and 11b verify the feature.", "Sec. V, Figs 10-11",
                 f"missions with S_s >= 1 at every 1 s sample before the last detection, MSCIDC "
                 f"{rd.t3} re-flown", [every("missions always searching", k, len(fl))],
                 f"{k} of {len(fl)} missions")


def claim_fig6_slope(rd: Reading, rng) -> Claim:
    z = z_score(LEVEL)
    sl = [(d["n_uavs"], d["slope_s_per_m2"] * 1e6 / 60,
           (0.0 if not math.isfinite(d["slope_se"]) else d["slope_se"]) * 1e6 / 60) for d in rd.slopes]
    unfinished = {d["n_uavs"]: sum(not math.isfinite(q) for q in d["quench_s"]) for d in rd.slopes}
    parts = []
    for (n1, s1, e1), (n2, s2, e2) in zip(sl, sl[1:]):
        h = z * math.hypot(e1, e2)
        note = "; ".join(f"{n} UAV(s) never put out {unfinished[n]} of the {len(rd.slopes[0]['quench_s'])} "
                         "areas (the 20000 s cap; fitted on the others)"
                         for n in (n1, n2) if unfinished[n])
        parts.append(above(f"{n1} -> {n2} UAVs: fall in slope", (s1 - s2, s1 - s2 - h, s1 - s2 + h),
                           0, "min/km²", note))
    (na, sa, ea), (nb, sb, eb) = sl[0], sl[1]
    (nc, sc, ec), (nd, sd, ed) = sl[-2], sl[-1]
    d = (sc - sd) / (nd - nc) - (sa - sb) / (nb - na)
    h = z * math.sqrt((ea ** 2 + eb ** 2) / (nb - na) ** 2 + (ec ** 2 + ed ** 2) / (nd - nc) ** 2)
    parts.append(below(f"fall per UAV, {nc} -> {nd} minus {na} -> {nb}", (d, d - h, d + h), 0,
                       "min/km² per UAV"))
    return Claim("fig6-slope", "Quench time per unit area falls with more UAVs, less and less",
                 "The slope reduces with an increase in UAVs, but the reduction is minimal after a "
                 "point.", "Sec. II-E, Fig 6 (the issue's Fig 5)",
                 "least-squares slope of quench time against fire area (8 areas, 0.02-0.6 km², a "
                 "circular fire, the UAVs on its front: figures.quench_slopes, the world alone); "
                 "interval: +-1.96 standard errors of the fits", parts,
                 "slopes " + ", ".join(f"{_fmt(s, 1)}" for _, s, _ in sl) + " min/km² for "
                 + ", ".join(str(n) for n, _, _ in sl) + " UAVs")


# Table III and Fig 13
def _compare(rd: Reading, rng, who: str, others: tuple, keys: tuple, lower: bool) -> list[Part]:
    rule = below if lower else above
    return [rule(f"{who} minus {o}: mean {_METRIC[k][0]}",
                 _diff(rd.values(who, k), rd.values(o, k), rng), 0, _METRIC[k][1])
            for k in keys for o in others]


def _count(parts: list[Part]) -> str:
    return f"{sum(p.outcome == HOLDS for p in parts)} of {len(parts)} comparisons hold, " \
           f"{sum(p.outcome == FAILS for p in parts)} fail"


def claim_t3_mscidc_best(rd: Reading, rng) -> Claim:
    parts = _compare(rd, rng, "MSCIDC", METHODS[:4], tuple(_METRIC), lower=True)
    return Claim("t3-mscidc-best", "MSCIDC beats every baseline on all three metrics",
                 "The performance clearly shows that MSCIDC mitigates fire much faster than the "
                 "multi-UAV methods.", "Abstract, Table III",
                 "paired mean differences, MSCIDC (Table III split) minus each DFC baseline "
                 "(runs.csv)", parts, _count(parts))


def claim_t3_oms_best(rd: Reading, rng) -> Claim:
    parts = _compare(rd, rng, "OMS-DFC", METHODS[:3], ("mission_time_s", "fer"), lower=True)
    return Claim("t3-oms-best", "OMS-DFC is the best baseline on mission time and FER",
                 "Among the multi-UAV methods, OMS-DFC is superior with the lowest mean mission "
                 "time and FER.", "Sec. V, Table III", "paired mean differences, OMS-DFC minus "
                 "each other random walk (runs.csv)", parts, _count(parts))


def claim_t3_uniform_worst(rd: Reading, rng) -> Claim:
    parts = _compare(rd, rng, "Uniform-DFC", METHODS[1:4], tuple(_METRIC), lower=False)
    return Claim("t3-uniform-worst", "Uniform-DFC is the worst baseline on all three metrics",
                 "Uniform search with DFC performs worst with the highest mean detection time, "
                 "mission time and FER.", "Sec. V, Table III",
                 "paired mean differences, Uniform-DFC minus each other baseline (runs.csv; "
                 "means over completed missions, as the paper's)", parts, _count(parts))


def _reduction(rd: Reading, rng, key: str) -> tuple:
    m, o = _paired(rd.values("MSCIDC", key), rd.values("OMS-DFC", key))
    return bootstrap(lambda a, b: 100 * (1 - a.mean(-1) / b.mean(-1)), [m, o], rng)


def claim_reduction_fer(rd: Reading, rng) -> Claim:
    ci = _reduction(rd, rng, "fer")
    return Claim("reduction-fer", "65 % less area burnt than OMS-DFC",
                 "The Monte-Carlo simulation results indicate that the proposed method reduces the "
                 "average forest area burnt by 65% and mission time by 60% compared to the best "
                 "result case of the multi-UAV approaches.", "Abstract, Sec. V, Sec. VI",
                 "1 - mean FER (MSCIDC) / mean FER (OMS-DFC), paired runs (runs.csv); the FER is "
                 "the area burnt after the start over the initial area, the same fires for both "
                 "(the paper's Table III gives 63.8 %)",
                 [_about_pct("reduction of the mean FER", ci, 65)], _pct(ci))


def claim_reduction_mission(rd: Reading, rng) -> Claim:
    ci = _reduction(rd, rng, "mission_time_s")
    return Claim("reduction-mission", "60 % shorter missions than OMS-DFC",
                 "The results of MSCIDC are superior to the best case of multi-UAV missions with a "
                 "60% reduction in total mission time.", "Abstract, Sec. I, Sec. V",
                 "1 - mean mission time (MSCIDC) / mean (OMS-DFC), paired runs (runs.csv; the "
                 "paper's Table III gives 60.3 %)",
                 [_about_pct("reduction of the mean mission time", ci, 60)], _pct(ci))


def claim_reduction_detection(rd: Reading, rng) -> Claim:
    ci = _reduction(rd, rng, "detection_time_s")
    return Claim("reduction-detection", "More than 55 % faster detection than OMS-DFC",
                 "The proposed method is more efficient, with a reduction of more than 55% in "
                 "detection time and 60% mission time than the OMS method.", "Sec. VI",
                 "1 - mean detection time (MSCIDC) / mean (OMS-DFC), paired runs (runs.csv; the "
                 "paper's Table III gives 54.2 %)",
                 [above("reduction of the mean detection time", ci, 55.0, "%")], _pct(ci))


def _iqr(x: np.ndarray) -> np.ndarray:
    """Interquartile range over the last axis."""
    q1, q3 = np.percentile(x, [25, 75], axis=-1)
    return q3 - q1


def claim_iqr(rd: Reading, rng) -> Claim:
    parts = []
    for k in _METRIC:
        m = np.array(list(rd.values("MSCIDC", k).values()))
        for o in METHODS[:4]:
            x = np.array(list(rd.values(o, k).values()))
            parts.append(above(f"IQR of {o} minus MSCIDC's: {_METRIC[k][0]}",
                               bootstrap(lambda a, b: _iqr(a) - _iqr(b), [x, m], rng, paired=False),
                               0, _METRIC[k][1]))
    return Claim("fig13-iqr", "MSCIDC's interquartile range is the smallest (Fig 13)",
                 "The box plots depict that the spread of the interquartile range of the proposed "
                 "method is smaller than all the other existing methods.", "Sec. V, Fig 13",
                 "difference of interquartile ranges over completed missions, each method "
                 "resampled on its own (runs.csv)", parts, _count(parts))


def _outliers_below(m: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Over the last axis: every value of m beyond its box plot's whiskers (1.5 IQR, matplotlib's
    rule) is below the 75th percentile of o (true when m has none)."""
    q1, q3 = np.percentile(m, [25, 75], axis=-1, keepdims=True)
    out = (m < q1 - 1.5 * (q3 - q1)) | (m > q3 + 1.5 * (q3 - q1))
    largest = np.where(out, m, -np.inf).max(axis=-1)
    return ~out.any(axis=-1) | (largest < np.percentile(o, 75, axis=-1))


def claim_outliers(rd: Reading, rng) -> Claim:
    parts, notes = [], []
    for k in _METRIC:
        m = np.array(list(rd.values("MSCIDC", k).values()))
        o = np.array(list(rd.values("OMS-DFC", k).values()))
        if not (m.size and o.size):
            parts.append(supported(f"{_METRIC[k][0]}", False, math.nan, "no data"))
            continue
        reps = _outliers_below(m[rng.integers(0, m.size, (N_BOOT, m.size))],
                               o[rng.integers(0, o.size, (N_BOOT, o.size))])
        q1, q3 = np.percentile(m, [25, 75])
        out = m[(m < q1 - 1.5 * (q3 - q1)) | (m > q3 + 1.5 * (q3 - q1))]
        note = (f"{out.size} outlier(s), largest {_fmt(out.max())}; OMS-DFC's 75th percentile "
                f"{_fmt(float(np.percentile(o, 75)))}") if out.size else "no outliers (true vacuously)"
        parts.append(supported(_METRIC[k][0], bool(_outliers_below(m, o)), float(np.mean(reps)),
                               note))
        notes.append(f"{_METRIC[k][0]}: {note}")
    return Claim("fig13-outliers", "MSCIDC's outliers lie below OMS-DFC's 75th percentile",
                 "Even though there are outliers in plots of the proposed method, the outlier values "
                 "are smaller than the 75th percentile of the OMS method in all plots.",
                 "Sec. V, Fig 13", "MSCIDC's values beyond its whiskers (1.5 IQR) against OMS-DFC's "
                 "75th percentile; spread: the share of bootstrap resamples in which it is true "
                 "(runs.csv)", parts, "; ".join(notes))


# Ablations and the single runs
def _off_minus_on(off: list[Flight], on: list[Flight], get, rng) -> tuple:
    """Paired mean difference of ``get(flight)`` over the completed missions, off minus on."""
    by_run = [{f.run: get(f) for f in flights if f.completed} for flights in (off, on)]
    return _diff(*by_run, rng)


def claim_repulsion(rd: Reading, rng) -> Claim:
    parts = [above(f"repulsion off minus on: mean {_METRIC[k][0]}",
                   _off_minus_on(rd.no_repulsion, rd.flights, get, rng), 0, "min")
             for k, get in (("detection_time_s", lambda f: f.detection_s / 60),
                            ("mission_time_s", lambda f: f.mission_s / 60))]
    return Claim("repulsion", "Repulsion speeds detection and shortens missions",
                 "The global regulative repulsion helps in the faster detection of undetected fire "
                 "locations. ... The regulative repulsion also helps in detecting unattended fire "
                 "location reducing the mission time", "Sec. IV, Sec. V",
                 f"MSCIDC {rd.t3} re-flown with merging.repulsion = \"off\", the same seeds; paired "
                 "mean differences", parts,
                 f"off minus on: detection {_fmt(parts[0].estimate)} min, mission "
                 f"{_fmt(parts[1].estimate)} min")


def claim_merging(rd: Reading, rng) -> Claim:
    scn = load_scenario(rd.scenario_path)
    j = int(np.argmax(scn.fire_a0 * scn.fire_b0))            # the largest fire
    total = lambda f: float(np.sum(f.quench_s())) / 60        # noqa: E731
    largest = lambda f: float(f.quench_s()[j]) / 60           # noqa: E731
    parts = [above("merging off minus on: total quench time (sum over fires)",
                   _off_minus_on(rd.no_merging, rd.flights, total, rng), 0, "min"),
             above(f"merging off minus on: quench time of fire {j + 1}, the largest",
                   _off_minus_on(rd.no_merging, rd.flights, largest, rng), 0, "min")]
    return Claim("merging", "Merging cuts the quench time",
                 "The quenching time for higher capacity fires is effectively reduced with the "
                 "global regulative merging of swarms.", "Sec. VI (also Sec. IV, Fig 9d)",
                 f"MSCIDC {rd.t3} re-flown with merging.delta_s = 1 (no fire takes a second swarm; "
                 "Algorithm 1 then repels instead), the same seeds; quench time = extinction minus "
                 "detection per fire; paired mean differences", parts,
                 f"off minus on: total {_fmt(parts[0].estimate)} min, fire {j + 1} "
                 f"{_fmt(parts[1].estimate)} min")


def claim_single_run_area(rd: Reading, rng) -> Claim:
    ms, oms = rd.values("MSCIDC", "fer"), rd.values("OMS-DFC", "fer")
    m, o = _paired(ms, oms)
    k = int(np.sum(m < o))
    first = min(set(ms) & set(oms), default=None)
    run0 = "" if first is None else (f"; run {first}: FER {_fmt(oms[first])} (OMS-DFC) and "
                                     f"{_fmt(ms[first])} (MSCIDC)")
    return Claim("single-run-area", "A single run: MSCIDC burns less than OMS-DFC (Fig 12)",
                 "For a single run shown in Fig. 12, the burnt area accounts for 0.9295 km^2 with a "
                 "FER of 1.07 and 0.6654 km^2 with a FER of 0.48 for OMS and MSCIDC, respectively.",
                 "Sec. V, Fig 12", "share of paired runs (same seed) in which MSCIDC's FER is below "
                 "OMS-DFC's: what a single run like Fig 12 shows, typically (runs.csv)",
                 [majority("runs with MSCIDC's FER below OMS-DFC's", k, int(m.size))],
                 f"{k} of {m.size} runs{run0}")


def claim_single_run_merge(rd: Reading, rng) -> Claim:
    fl = [f for f in rd.flights if f.merged is not None]
    k = sum(f.merged for f in fl)
    return Claim("single-run-merge", "A single run: two swarms merge on one fire (Fig 9d)",
                 "In Fig. 9d, two swarms s1 and s3 merge to mitigate fire 1 to reduce the quench "
                 "time.", "Sec. IV, Fig 9", "share of missions in which swarms merged: those the "
                 "same seed flies differently with merging off (merging.delta_s = 1; until eq 22's "
                 f"condition first holds both fly alike), MSCIDC {rd.t3} re-flown",
                 [majority("missions with a merge", k, len(fl))],
                 f"{k} of {len(fl)} missions")


CLAIMS = (claim_t2_detection, claim_t2_fer, claim_t2_mission, claim_t2_best, claim_t80,
          claim_search_share, claim_detection_share, claim_search_kept, claim_fig6_slope,
          claim_t3_mscidc_best, claim_t3_oms_best, claim_t3_uniform_worst, claim_reduction_fer,
          claim_reduction_mission, claim_reduction_detection, claim_iqr, claim_outliers,
          claim_repulsion, claim_merging, claim_single_run_area, claim_single_run_merge)


# -- the page -------------------------------------------------------------------------------------
def reading_dict(rd: Reading) -> dict:
    return {"name": rd.name, "scenario": _rel(rd.scenario_path), "runs_csv": _rel(rd.runs_csv),
            "missions": sum(len(c) for c in rd.rows.values()), "reflown": len(rd.flights),
            "reflown_matching_runs_csv": rd.refly_matched, "seconds": rd.seconds,
            "claims": [c.to_dict() for c in rd.claims]}


def _part_text(p: dict) -> str:
    if p["unit"] == "yes/no":
        support = "-" if not math.isfinite(p["lo"]) else f"{100 * p['lo']:.0f} %"
        return f"{'yes' if p['estimate'] else 'no'} (true in {support} of resamples)"
    if p["unit"] == "share":
        return f"{_fmt(100 * p['estimate'], 0)} % [{_fmt(100 * p['lo'], 0)}, {_fmt(100 * p['hi'], 0)}]"
    return f"{_fmt(p['estimate'])} [{_fmt(p['lo'])}, {_fmt(p['hi'])}] {p['unit']}".rstrip()


def _cmd(readings: list[dict], out_md: str | Path | None = None) -> str:
    out = f" --out {_rel(str(out_md))}" if out_md is not None else ""
    return "swarmfire claims " + " ".join(f"--runs-csv {r['runs_csv']} --scenario {r['scenario']}"
                                          for r in readings) + out


def render_markdown(readings: list[dict], command: str | None = None) -> str:
    """docs/claims.md: the verdicts side by side, then every claim's parts per reading."""
    names = [r["name"] for r in readings]
    out = ["# The paper's claims, measured", "",
           "Generated by `swarmfire claims` (`mission/lab/claims.py`); do not edit by hand, re-run:",
           "", "```sh", command or _cmd(readings), "```", "",
           "Every verdict is computed from the runs named below by one of these rules, one per "
           "part of a claim; intervals are 95 % bootstrap intervals over the runs (2000 "
           "resamples of the run index, so a comparison of two cells keeps each seed's pair):", "",
           *RULES, "",
           "A claim **holds** when every part holds, **fails** when every part fails, and holds "
           "**partly** otherwise. Means are over completed missions, as the paper's tables.", "",
           "| reading | scenario | runs.csv | missions | MSCIDC re-flown, equal to runs.csv |",
           "|---|---|---|---|---|"]
    for r in readings:
        out.append(f"| {r['name']} | `{_rel(r['scenario'])}` | `{_rel(r['runs_csv'])}` | "
                   f"{r['missions']} | {r['reflown_matching_runs_csv']} of {r['reflown']} |")
    out += ["", "## Verdicts", "", "| # | claim | where | " + " | ".join(names) + " |",
            "|---|---|---|" + "---|" * len(names)]
    for i, c in enumerate(readings[0]["claims"]):
        cells = [f"**{r['claims'][i]['verdict']}**: {r['claims'][i]['summary']}" for r in readings]
        out.append(f"| {i + 1} | {c['title']} | {c['where']} | " + " | ".join(cells) + " |")
    out += ["", "## The claims one by one", ""]
    for i, c in enumerate(readings[0]["claims"]):
        out += _claim_section(i, c, readings, names)
    return "\n".join(out) + "\n"


def _claim_section(i: int, c: dict, readings: list[dict], names: list[str]) -> list[str]:
    out = [f"### {i + 1}. {c['title']}", "", f"> {c['quote']} ({c['where']})", "",
           f"Measured: {c['measure']}.", "",
           "| part | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k, p in enumerate(c["parts"]):
        qs = [r["claims"][i]["parts"][k] for r in readings]
        cells = [f"{_part_text(q)} *{q['outcome']}*" + (f"; {q['note']}" if q["note"] else "")
                 for q in qs]
        out.append(f"| {p['label']} | " + " | ".join(cells) + " |")
    out.append("| **verdict** | " + " | ".join(f"**{r['claims'][i]['verdict']}**" for r in readings)
               + " |")
    return out + [""]


def _rel(path: str) -> str:
    """A path relative to the working directory when it lies below it (the page's own paths)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return path


def scenario_of(runs_csv: str | Path) -> str | None:
    """The scenario an experiment flew, from the summary.json beside its runs.csv (None if none)."""
    summary = Path(runs_csv).parent / "summary.json"
    if not summary.exists():
        return None
    return json.loads(summary.read_text(encoding="utf-8")).get("experiment", {}).get("scenario")


def run_claims(pairs: list[tuple[str, str | None]], out_md: str | Path | None = None,
               out_json: str | Path | None = None, progress=None) -> list[dict]:
    """Judge every claim on each (runs.csv, scenario) pair (scenario None: the one summary.json
    beside runs.csv names, else the paper's); write the page and its JSON."""
    readings = []
    for runs_csv, scenario in pairs:
        rd = measure_reading(runs_csv, scenario or scenario_of(runs_csv))
        if progress:
            progress(f"{rd.name}: {len(rd.claims)} claims in {rd.seconds:.1f} s")
            if rd.refly_matched < len(rd.flights):
                progress(f"{rd.name}: only {rd.refly_matched} of {len(rd.flights)} re-flown MSCIDC "
                         f"missions equal their {runs_csv} rows: the runs flew another scenario "
                         "or another version of the code")
        readings.append(reading_dict(rd))
    if out_md is not None:
        Path(out_md).parent.mkdir(parents=True, exist_ok=True)
        Path(out_md).write_text(render_markdown(readings, _cmd(readings, out_md)), encoding="utf-8")
    if out_json is not None:
        Path(out_json).write_text(json.dumps(readings, indent=2, default=_json_num), encoding="utf-8")
    return readings


def _json_num(x):
    return float(x) if isinstance(x, np.floating) else int(x) if isinstance(x, np.integer) else str(x)
