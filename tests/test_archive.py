"""The archived Monte-Carlo runs re-flown bit for bit: the safety net of the one-implementation
world and planners (issue 18, "keep the oracle while you cut").

Each archive in docs/data is an experiment's runs.csv, flown by the code of its session on the
scenario named here; re-flying a row on today's code must give every column the archive has,
character for character (the floats are repr()s, so equal strings are equal bits).

* default suite: the first run of every (table, method, split) group of each archive: the paper's
  second reading (8 groups), its first reading (8), the calibrated constants (8), and the
  realistic scenario with tanks, batteries and wind (5 methods);
* slow slice: runs 1-9 of every group of each archive (290 more missions).

An archive row that moves is a behaviour change: name it, and re-archive only after showing the
100-run means within one standard error (docs/performance.md).
"""
import csv
from pathlib import Path

import pytest

from mission.lab.experiment import Job, _job_row
from vehicle_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
ARCHIVES = {   # name: (scenario, runs.csv)
    "paper": ("mission/scenarios/paper.toml", "docs/data/repulsion-100-runs.csv"),
    "first_reading": ("mission/scenarios/paper_first_reading.toml",
                      "docs/data/first-reading-repulsion-100-runs.csv"),
    "calibrated": ("mission/scenarios/paper_calibrated.toml",
                   "docs/data/calibrated-repulsion-100-runs.csv"),
    "realistic": ("mission/scenarios/realistic.toml", "docs/data/realistic-20-repulsion-runs.csv"),
}
_scenarios: dict = {}


def _rows(name: str, runs: range) -> list[dict]:
    with open(ROOT / ARCHIVES[name][1], newline="") as fh:
        return [r for r in csv.DictReader(fh) if int(r["run"]) in runs]


def _scenario(name: str):
    if name not in _scenarios:
        _scenarios[name] = load_scenario(ROOT / ARCHIVES[name][0])
    return _scenarios[name]


def _cases(runs: range) -> list:
    return [pytest.param(name, row, id=f"{name}-{row['method']}-{row['swarm_sizes']}-run{row['run']}")
            for name in ARCHIVES for row in _rows(name, runs)]


def _refly(name: str, row: dict) -> None:
    sizes = tuple(int(x) for x in row["swarm_sizes"].split("-"))
    job = Job(row["table"], row["method"], sizes, int(row["run"]), int(row["seed"]))
    got = {k: str(v) for k, v in _job_row(_scenario(name), job).items() if k in row}
    assert set(got) >= {"completed", "mission_time_s", "fer", "burnt_area_m2"}, sorted(got)
    want = {k: row[k] for k in got}
    moved = {k: (want[k], got[k]) for k in got if got[k] != want[k]}
    assert not moved, f"{name} {row['method']} {row['swarm_sizes']} run {row['run']}: " \
                      f"(archived, re-flown) {moved}"


def test_every_archive_has_every_group():
    for name in ARCHIVES:
        groups = {(r["table"], r["method"], r["swarm_sizes"]) for r in _rows(name, range(1))}
        assert len(groups) == (5 if name == "realistic" else 8), (name, groups)


@pytest.mark.parametrize("name,row", _cases(range(1)))
def test_first_run_of_each_group_reflies_bit_for_bit(name, row):
    _refly(name, row)


@pytest.mark.slow
@pytest.mark.parametrize("name,row", _cases(range(1, 10)))
def test_runs_1_to_9_of_each_group_refly_bit_for_bit(name, row):
    _refly(name, row)
