"""What MSCIDC's detection times are made of (issue 22): search effort and heat-zone passes.

For MSCIDC at each swarm split of Table II and for each DFC baseline, on paper.toml (or the
scenario given), over the experiment's seeds ``mission_seed(1, r)``, r = 0 .. N-1 (default 20),
each mission flown tick by tick (the compiled planner on the numba world: the missions of
``swarmfire experiment`` bit for bit) until its last detection.  Measured every planner tick:

* UAVs searching: alive and in the search role; independent search units: a searching MSCIDC
  swarm is ONE unit (its members fly one leg around one k*), a searching baseline UAV is one.
  Reported as time averages over the detection phase (t = 0 to the last detection) and in time
  bins, each bin over the missions still searching (some fire undetected) in it.
* Search effort per detection: UAV-minutes and unit-minutes spent searching from t = 0 to the
  last detection, divided by the number of fires (every fire is detected in these missions).
* Passes: a search unit enters the heat zone of a fire not yet detected (the clean excess
  temperature of that fire is at least xi_k, the exploitation threshold of eq 16 and OMS's level
  switch: within ell_T ln(dT_front / xi_k) of the front, 614 m on paper.toml) and stays until no
  member of it is in the zone; converted: during the pass a member of the unit detects that fire
  (P > gamma).  Share converted = converted / passes; "by a pass" = the share of all detections
  made by a searching unit (the rest were made by UAVs not searching: a swarm on its way to, or
  quenching, another fire, a baseline UAV approaching one).

    python docs/data/search_mechanism.py [N] [scenario.toml]
"""
import sys
from pathlib import Path

import numpy as np

from mission.lab.experiment import mission_seed
from mission.link.runner import MissionSetup
from mission.planner.common import SEARCH
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World
from vehicle_sim.world.ellipse import signed_distance_to_front

BINS_MIN = (0, 10, 20, 30, 45, 60, 90)
CONFIGS = ([("MSCIDC", [5, 5, 5]), ("MSCIDC", [3, 3, 3, 3, 3]), ("MSCIDC", [3, 3, 3, 2, 2, 2]),
            ("MSCIDC", [3, 2, 2, 2, 2, 2, 2])]
           + [(m, None) for m in ("OMS-DFC", "Levy-DFC", "Normal-DFC", "Uniform-DFC")])


class _Passes:
    """Open passes (unit, fire) and their outcome."""

    def __init__(self, n_units: int, n_f: int):
        self.open = np.zeros((n_units, n_f), dtype=bool)
        self.passes = 0
        self.converted = 0

    def tick(self, in_zone: np.ndarray, found_by: np.ndarray) -> None:
        """in_zone (units, fires): a searching member in the zone of an undetected fire;
        found_by (units, fires): a member of the unit detected the fire this tick."""
        entering = in_zone & ~self.open
        self.passes += int(entering.sum())
        self.open |= entering
        hit = self.open & found_by
        self.converted += int(hit.sum())
        self.open &= in_zone & ~found_by.any(axis=0)[None, :]    # a detected fire ends it


def _mission(scn, method, split, seed):
    setup = MissionSetup.build(scn, method, split, seed)
    planner, p0, rng = setup.start()
    world = World(scn, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    phys = setup.physics
    prm = setup.planner_params
    zone_d = phys.temperature_decay_length_m * np.log(phys.front_excess_temperature_k / prm.xi_k)
    n, n_f = obs.n, scn.n_fires
    swarms = method == "MSCIDC"
    # members of a unit are contiguous: a swarm's block (MSCIDC), one UAV (a baseline)
    starts = np.asarray(planner.S.bounds[:-1]) if swarms else np.arange(n)
    passes = _Passes(starts.size, n_f)
    detect = np.full(n_f, np.nan)
    by_pass = 0
    series = []                                   # (t, searching UAVs, searching units)
    dt = phys.planner_dt_s
    while True:
        searching = obs.alive & (np.asarray(planner.role) == SEARCH)
        units = int(np.logical_or.reduceat(searching, starts).sum())
        f = world.fires
        member_in = np.zeros((n, n_f), dtype=bool)
        for j in np.flatnonzero(np.isnan(detect) & f.burning):      # fires not yet detected
            d = signed_distance_to_front(obs.p[:, 0] - f.centres[j, 0],
                                         obs.p[:, 1] - f.centres[j, 1], f.a[j], f.b[j])[0]
            member_in[:, j] = searching & (d <= zone_d)
        new = (obs.P > phys.gamma).any(axis=0) & np.isnan(detect)
        member_found = searching[:, None] & (obs.P > phys.gamma) & new[None, :]
        in_zone = np.logical_or.reduceat(member_in, starts, axis=0)
        found_by = np.logical_or.reduceat(member_found, starts, axis=0)
        passes.tick(in_zone | found_by, found_by)
        by_pass += int(found_by.any(axis=0).sum())
        detect[new] = obs.t
        series.append((obs.t, int(searching.sum()), units))
        if not np.isnan(detect).any() or world.all_out or obs.t >= phys.time_cap_s - 1e-9:
            break
        obs = wire_observation(world.step(wire_commands(planner.step(obs))))
    s = np.array(series, dtype=float)
    return dict(t_last=float(s[-1, 0]), uav_s=float(s[:-1, 1].sum() * dt),
                unit_s=float(s[:-1, 2].sum() * dt), series=s, passes=passes.passes,
                converted=passes.converted, by_pass=by_pass,
                detected=int((~np.isnan(detect)).sum()), n_f=n_f)


def _binned(runs, col):
    out = []
    for lo, hi in zip(BINS_MIN[:-1], BINS_MIN[1:]):
        vals = []
        for r in runs:
            s = r["series"]
            sel = (s[:, 0] >= lo * 60) & (s[:, 0] < hi * 60)
            if sel.any():
                vals.append(s[sel, col].mean())
        out.append(f"{np.mean(vals):.1f} ({len(vals)})" if vals else "-")
    return out


def main(n_runs: int, scenario: str | None) -> None:
    scn = load_scenario(scenario)
    rows = []
    for method, split in CONFIGS:
        runs = [_mission(scn, method, split, mission_seed(1, r)) for r in range(n_runs)]
        label = f"MSCIDC {len(split)} swarms" if split else method
        rows.append((label, runs))
        print(f"# {label}: done", file=sys.stderr, flush=True)
    print(f"{n_runs} missions each (seeds mission_seed(1, r), r = 0-{n_runs - 1}), "
          f"{Path(scn.path).name}; phase = t 0 to the last detection\n")
    print("| method | last detection (min) | UAVs searching | search units | UAV-min / detection "
          "| unit-min / detection | passes / mission | converted | share converted "
          "| detections by a pass |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, runs in rows:
        t = np.array([r["t_last"] for r in runs]) / 60
        phase = np.array([r["t_last"] for r in runs])
        uav = np.array([r["uav_s"] for r in runs])
        unit = np.array([r["unit_s"] for r in runs])
        det = np.array([r["detected"] for r in runs], dtype=float)
        p = np.array([r["passes"] for r in runs], dtype=float)
        c = np.array([r["converted"] for r in runs], dtype=float)
        bp = np.array([r["by_pass"] for r in runs], dtype=float)
        se = np.std(t, ddof=1) / np.sqrt(len(t)) if len(t) > 1 else 0.0
        print(f"| {label} | {t.mean():.2f} ± {se:.2f} | {(uav / phase).mean():.2f} "
              f"| {(unit / phase).mean():.2f} | {(uav / det).mean() / 60:.1f} "
              f"| {(unit / det).mean() / 60:.1f} | {p.mean():.1f} | {c.mean():.2f} "
              f"| {c.sum() / max(p.sum(), 1):.3f} | {bp.sum() / det.sum():.2f} |")
    hdr = " | ".join(f"{lo}-{hi} min" for lo, hi in zip(BINS_MIN[:-1], BINS_MIN[1:]))
    for col, what in ((1, "UAVs searching"), (2, "independent search units")):
        print(f"\n{what} over time (mean over the missions still searching in the bin; "
              f"their number in brackets)\n")
        print(f"| method | {hdr} |")
        print("|---|" + "---|" * (len(BINS_MIN) - 1))
        for label, runs in rows:
            print(f"| {label} | " + " | ".join(_binned(runs, col)) + " |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20, sys.argv[2] if len(sys.argv) > 2 else None)
