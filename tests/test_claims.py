"""swarmfire claims: the verdict rules on synthetic data, the repulsion switch the ablation needs,
the command end to end on a tiny experiment, and the report's claims table."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mission.cli import main
from mission.lab import claims as C
from mission.lab import verdicts as V
from mission.lab import figures
from mission.lab.experiment import run_experiment
from mission.lab.report import write_report
from mission.link.runner import run_mission
from mission.planner.params import PlannerParams
from vehicle_sim.scenario import ScenarioError
from vehicle_sim.scenario.schema import default_scenario_path

from conftest import DATA

SPLITS = ["5-5-5", "3-3-3-3-3", "3-3-3-2-2-2", "3-2-2-2-2-2-2"]
T3 = SPLITS[-1]


# -- the rules ------------------------------------------------------------------------------------
def test_a_part_holds_fails_or_is_undecided_by_its_interval():
    assert V.above("x", (1.0, 0.5, 1.5)).outcome == "holds"
    assert V.above("x", (-1.0, -1.5, -0.5)).outcome == "fails"
    assert V.above("x", (0.1, -0.5, 0.7)).outcome == "undecided"
    assert V.below("x", (10.0, 8.0, 12.0), 15.0).outcome == "holds"
    assert V.below("x", (20.0, 16.0, 25.0), 15.0).outcome == "fails"
    assert V.within("x", (64.0, 60.0, 70.0), 55.0, 75.0).outcome == "holds"
    assert V.within("x", (40.0, 35.0, 45.0), 55.0, 75.0).outcome == "fails"
    assert V.within("x", (56.0, 50.0, 62.0), 55.0, 75.0).outcome == "undecided"
    assert V.above("x", (math.nan, math.nan, math.nan)).outcome == "undecided"


def test_every_majority_and_supported():
    assert V.every("m", 100, 100).outcome == "holds"
    assert V.every("m", 99, 100).outcome == "undecided"
    assert V.every("m", 40, 100).outcome == "fails"
    assert V.majority("m", 80, 100).outcome == "holds"
    assert V.majority("m", 20, 100).outcome == "fails"
    assert V.majority("m", 50, 100).outcome == "undecided"
    assert V.supported("s", True, 0.97).outcome == "holds"
    assert V.supported("s", False, 0.37).outcome == "fails"
    assert V.supported("s", True, 0.30).outcome == "undecided"     # most resamples disagree
    assert V.supported("s", False, 0.80).outcome == "undecided"


def test_wilson_interval():
    lo, hi = V.wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert V.wilson(10, 10)[1] == pytest.approx(1.0) and V.wilson(0, 10)[0] == pytest.approx(0.0)


def test_a_claim_holds_fails_or_holds_partly_by_its_parts():
    h, f, u = (V.Part("p", 0, 0, 0, o) for o in ("holds", "fails", "undecided"))
    assert V.verdict([h, h]) == "holds"
    assert V.verdict([f, f]) == "fails"
    assert V.verdict([h, f]) == "partly" and V.verdict([h, u]) == "partly"


def test_bootstrap_is_seeded_and_paired():
    x = np.random.default_rng(0).normal(10.0, 2.0, 50)
    a = V.bootstrap(lambda v: v.mean(-1), [x], np.random.default_rng(3))
    b = V.bootstrap(lambda v: v.mean(-1), [x], np.random.default_rng(3))
    assert a == b and a[1] < a[0] < a[2]
    # paired: both samples take the same indices, so x - x is exactly 0 in every resample
    assert V.bootstrap(lambda u, v: u.mean(-1) - v.mean(-1), [x, x], np.random.default_rng(1)) == (0, 0, 0)


# -- claims on synthetic runs ---------------------------------------------------------------------
def _reading(cells: dict, n: int = 60, flights=(), no_repulsion=(), no_merging=()) -> C.Reading:
    """A Reading from {(method, split): (detection min, mission min, FER)} with 10 % noise."""
    rng = np.random.default_rng(0)
    rows = {}
    for (m, s), (d, mi, f) in cells.items():
        noise = 1 + 0.1 * rng.standard_normal((n, 3))
        rows[(m, s)] = {r: {"completed": "1", "detection_time_s": str(60 * d * noise[r, 0]),
                            "mission_time_s": str(60 * mi * noise[r, 1]),
                            "fer": str(f * noise[r, 2])} for r in range(n)}
    return C.Reading("synthetic", str(DATA / "small.toml"), "runs.csv", SPLITS, T3, rows,
                     list(flights), list(no_repulsion), list(no_merging), [])


def _table2(dets) -> dict:
    return {("MSCIDC", s): (d, 3 * d, d / 50) for s, d in zip(SPLITS, dets)}


def test_table2_trend_holds_when_detection_falls_and_fails_when_it_rises():
    rng = np.random.default_rng(1)
    assert C.claim_t2_detection(_reading(_table2([40, 30, 25, 20])), rng).verdict == "holds"
    assert C.claim_t2_detection(_reading(_table2([20, 25, 30, 40])), rng).verdict == "fails"
    assert C.claim_t2_best(_reading(_table2([40, 30, 25, 20])), rng).verdict == "holds"


def _table3(mscidc: tuple, oms: tuple) -> dict:
    cells = {("Uniform-DFC", "15"): (66, 217, 1.8), ("Normal-DFC", "15"): (57, 192, 1.5),
             ("Levy-DFC", "15"): (53, 184, 1.4), ("OMS-DFC", "15"): oms, ("MSCIDC", T3): mscidc}
    return cells


def test_the_reductions_against_oms_dfc():
    rng = np.random.default_rng(2)
    paper = _reading(_table3((24.13, 71.56, 0.477), (52.63, 180.11, 1.319)))
    assert C.claim_reduction_fer(paper, rng).verdict == "holds"          # 63.8 %
    assert C.claim_reduction_mission(paper, rng).verdict == "holds"      # 60.3 %
    assert C.claim_t3_mscidc_best(paper, rng).verdict == "holds"
    tie = _reading(_table3((52.63, 180.11, 1.319), (52.63, 180.11, 1.319)))
    assert C.claim_reduction_fer(tie, rng).verdict == "fails"
    assert C.claim_reduction_detection(tie, rng).verdict == "fails"


def _flight(run: int, detected: list[float], mission: float, **kw) -> C.Flight:
    return C.Flight(run, run, True, max(detected), mission, 0.5, detected,
                    [mission] * len(detected), **kw)


def test_eighty_percent_detected_within_fifteen_percent_of_the_mission():
    early = [_flight(r, [60.0, 120.0, 180.0, 240.0 + r, 3000.0], 6000.0) for r in range(20)]
    late = [_flight(r, [4000.0, 4500.0, 4800.0, 5000.0 + r, 5500.0], 6000.0) for r in range(20)]
    assert early[3].t80_s == 243.0                     # the 4th of 5 detections
    rng = np.random.default_rng(4)
    assert C.claim_t80(_reading({}, flights=early), rng).verdict == "holds"
    assert C.claim_t80(_reading({}, flights=late), rng).verdict == "fails"


def test_repulsion_claim_on_paired_flights():
    on = [_flight(r, [100.0, 900.0 + 10 * r], 2000.0 + 10 * r) for r in range(30)]
    slower = [_flight(r, [100.0, 1500.0 + 10 * r], 2600.0 + 10 * r) for r in range(30)]
    rng = np.random.default_rng(5)
    assert C.claim_repulsion(_reading({}, flights=on, no_repulsion=slower), rng).verdict == "holds"
    assert C.claim_repulsion(_reading({}, flights=slower, no_repulsion=on), rng).verdict == "fails"


def test_phases_from_a_timeline():
    f = _flight(0, [5.0, 15.0], 30.0)
    tl = {"t": [0.0, 10.0, 20.0], "searching": [2, 1, 2], "mitigating": [0, 1, 0],
          "fires_under_mitigation": [0, 0, 0]}
    C._phases(f, tl, 30.0)
    assert (f.search_swarm_s, f.swarm_s) == (50.0, 60.0)
    assert f.searching_until_detected


def test_a_merge_is_a_mission_that_flies_differently_without_merging():
    on = [_flight(0, [5.0, 15.0], 30.0), _flight(1, [5.0, 15.0], 30.0)]
    off = [_flight(0, [5.0, 15.0], 30.0), _flight(1, [5.0, 15.0], 45.0)]
    C._merged(on, off)
    assert [f.merged for f in on] == [False, True]


# -- the switch the repulsion ablation flies ------------------------------------------------------
def test_repulsion_switch_defaults_on_and_is_validated(small):
    assert PlannerParams.from_scenario(small).repulsion == "on"
    assert PlannerParams.from_scenario(small.with_overrides(C.REPULSION_OFF)).repulsion == "off"
    with pytest.raises(ScenarioError, match=r"\[merging\] repulsion"):
        PlannerParams.from_scenario(small.with_overrides({"merging": {"repulsion": "of"}}))


def test_repulsion_off_flies_the_same_on_both_loops_and_changes_missions(small):
    off = small.with_overrides(C.REPULSION_OFF)
    moved = 0
    for seed in (1, 2, 3):
        a = run_mission(off, "MSCIDC", None, seed)
        b = run_mission(off, "MSCIDC", None, seed, engine="python")
        assert (a.detection_time_s, a.mission_time_s, a.fer) == \
            (b.detection_time_s, b.mission_time_s, b.fer)
        on = run_mission(small, "MSCIDC", None, seed)
        moved += (on.detection_time_s, on.fer) != (a.detection_time_s, a.fer)
    assert moved >= 2          # measured: all three of these seeds move


# -- the command end to end, and the report ------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("claims")
    run_experiment(out, runs=2, seed=1, scenario_path=str(DATA / "small.toml"), workers=1,
                   progress=False)
    return out


@pytest.fixture
def quick_fig6(monkeypatch):
    """Fig 6's world experiment on 4 small areas and 3 UAV counts (the command's default is 8 x 6)."""
    monkeypatch.setattr(figures, "FIG6_AREAS_M2", np.array([2e4, 4e4, 6e4, 8e4]))
    monkeypatch.setattr(figures, "FIG6_UAV_COUNTS", (2, 4, 8))


def test_claims_command_end_to_end(tiny, quick_fig6, capsys):
    md = tiny / "c" / "claims.md"
    assert main(["claims", "--runs-csv", str(tiny / "runs.csv"), "--scenario",
                 str(DATA / "small.toml"), "--out", str(md)]) == 0
    assert str(md) in capsys.readouterr().out
    readings = json.loads(md.with_suffix(".json").read_text())
    (r,) = readings
    assert r["name"] == "small" and r["missions"] == 12        # 2 runs x (2 splits + 4 baselines)
    assert r["reflown"] == 2 and r["reflown_matching_runs_csv"] == 2    # re-flown = runs.csv
    assert len(r["claims"]) == len(C.CLAIMS) >= 12
    for c in r["claims"]:
        assert c["verdict"] in ("holds", "fails", "partly", "undecided") and c["parts"]
        assert c["verdict"] == V.verdict([V.Part(**p) for p in c["parts"]])
    text = md.read_text()
    assert f"| {len(C.CLAIMS)} |" in text and "swarmfire claims --runs-csv" in text
    slope = next(c for c in r["claims"] if c["key"] == "fig6-slope")
    assert [p["label"].split(":")[0] for p in slope["parts"][:2]] == ["2 -> 4 UAVs", "4 -> 8 UAVs"]


def test_claims_command_refuses_runs_of_another_scenario(tiny, capsys):
    # the runs flew small.toml (Table III split 2-2-2); the paper's scenario splits 3-2-2-2-2-2-2
    assert main(["claims", "--runs-csv", str(tiny / "runs.csv"), "--scenario",
                 str(default_scenario_path()), "--out", str(tiny / "x.md")]) == 2
    assert "Table III split 3-2-2-2-2-2-2" in capsys.readouterr().err


def test_claims_command_takes_the_scenario_from_summary_json(tiny):
    assert C.scenario_of(tiny / "runs.csv") == str(DATA / "small.toml")


def test_report_shows_the_claims_table(tiny, quick_fig6, tmp_path):
    plain = write_report(tiny, tmp_path / "plain.html", draw=False).read_text()
    assert "No claims table" in plain and "swarmfire claims --runs-csv" in plain
    text = write_report(tiny, tmp_path / "r.html", draw=False, claims=True).read_text()
    assert "No claims table" not in text and (tiny / "claims.md").exists()
    readings = json.loads((tiny / "claims.json").read_text())
    for c in readings[0]["claims"]:
        assert c["title"].replace("'", "&#x27;") in text and f"v-{c['verdict']}" in text
