"""Scenario validation, the CLI and the Monte-Carlo experiment (resume, tables)."""
import csv
import json
import subprocess
import sys

import pytest

from mission.cli import main
from mission.lab.experiment import plan_jobs, run_experiment, format_tables, read_runs
from vehicle_sim.scenario import ScenarioError, load_scenario

from conftest import DATA


def _write(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def test_malformed_toml_names_the_file(tmp_path):
    p = _write(tmp_path, "[area\nwidth_m = 1")
    with pytest.raises(ScenarioError, match=r"bad\.toml: not valid TOML"):
        load_scenario(p)


@pytest.mark.parametrize("old,new,field,expect", [
    ("width_m = 2000.0", "width_m = -5.0", r"\[area\] width_m", "number > 0.0"),
    ("gamma = 0.95 ", "gamma = 1.5 ", r"\[sensors\] gamma", "number < 1.0"),
    ("lambda_per_s = 2.0", 'lambda_per_s = "fast"', r"\[uav\] lambda_per_s", "expected a number"),
    ("physics_dt_s = 0.1", "physics_dt_s = 0.3", r"\[simulation\] planner_dt_s", "whole multiple"),
    ("a_m = 60.0", "a_m = 0.0", r"\[fires #1\] a_m", "number > 0.0"),
])
def test_bad_field_names_file_field_and_expectation(tmp_path, old, new, field, expect):
    text = (DATA / "small.toml").read_text()
    assert old in text
    p = _write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "bad.toml" in msg
    assert pytest.importorskip("re").search(field, msg), msg
    assert expect in msg


def test_missing_scenario_file_is_a_clear_error(tmp_path, capsys):
    assert main(["run", "--scenario", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert "nope.toml" in err and "cannot read scenario file" in err


def test_run_json_interface(capsys):
    code = main(["run", "--scenario", str(DATA / "small.toml"), "--method", "MSCIDC",
                 "--swarms", "3,3", "--seed", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("detection_time_s", "mission_time_s", "fer", "burnt_area_m2", "completed", "fires"):
        assert key in out
    assert out["completed"] is True and len(out["fires"]) == 2
    assert out["swarm_sizes"] == [3, 3]


def test_profile_hook_writes_a_profile_and_keeps_the_result(tmp_path, monkeypatch, capsys):
    pytest.importorskip("pyinstrument")
    argv = ["run", "--scenario", str(DATA / "small.toml"), "--swarms", "3,3", "--seed", "2",
            "--json"]
    assert main(argv) == 0
    plain = json.loads(capsys.readouterr().out)
    monkeypatch.setenv("SWARMFIRE_PROFILE_DIR", str(tmp_path / "prof"))
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out) == plain       # profiling changes nothing
    (prof,) = (tmp_path / "prof").glob("run-*.txt")
    text = prof.read_text()     # a sampling profile: which frames a short run shows may vary
    assert "Recorded:" in text and "Duration:" in text


def test_run_rejects_bad_swarms():
    with pytest.raises(SystemExit):
        main(["run", "--swarms", "3,0"])


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "mission.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "experiment" in out.stdout and "run" in out.stdout


def test_plan_jobs_paper_counts(paper):
    jobs = plan_jobs(paper, 100, 1)
    assert len(jobs) == 800                       # Table II 4 x 100 + Table III baselines 4 x 100
    assert len({j.seed for j in jobs}) == 100     # run r uses one seed for every configuration


def test_experiment_resumes_and_equals_uninterrupted(tmp_path):
    a = run_experiment(tmp_path / "a", runs=2, seed=3, scenario_path=str(DATA / "small.toml"),
                       workers=1, progress=False)
    # interrupted run: keep only the first 5 rows, then resume
    b_dir = tmp_path / "b"
    run_experiment(b_dir, runs=2, seed=3, scenario_path=str(DATA / "small.toml"), workers=2, progress=False)
    rows = read_runs(b_dir / "runs.csv")
    with (b_dir / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows[:5])
    b = run_experiment(b_dir, runs=2, seed=3, scenario_path=str(DATA / "small.toml"), workers=2, progress=False)
    assert len(read_runs(b_dir / "runs.csv")) == len(rows)
    assert json.dumps(a["table2"], sort_keys=True) == json.dumps(b["table2"], sort_keys=True)
    assert json.dumps(a["table3"], sort_keys=True) == json.dumps(b["table3"], sort_keys=True)
    s = json.loads((b_dir / "summary.json").read_text())
    assert set(s["table2"]) == {"2", "3"}
    for cell in list(s["table2"].values()) + list(s["table3"].values()):
        assert {"detection_min", "mission_min", "fer"} <= set(cell)
    text = format_tables(b)
    assert "Table II" in text and "Table III" in text and "OMS-DFC" in text


def test_sweep_flies_every_value_with_the_same_seeds(tmp_path, small):
    from mission.lab.experiment import mission_seed
    from mission.link.runner import run_mission
    from mission.lab.sweep import format_sweep, run_sweep
    rows = run_sweep("quench.water_rate_kg_per_s=1.0,1.85", ["MSCIDC"], 2, 4, tmp_path,
                     str(DATA / "small.toml"), workers=1, progress=False)
    assert {(r["value"], r["run"]) for r in rows} == {(1.0, 0), (1.0, 1), (1.85, 0), (1.85, 1)}
    base = run_mission(small, "MSCIDC", None, mission_seed(4, 1))      # 1.85 is the file's value
    r = next(r for r in rows if r["value"] == 1.85 and r["run"] == 1)
    assert r["seed"] == mission_seed(4, 1) and r["fer"] == base.fer
    assert (tmp_path / "sweep_quench.water_rate_kg_per_s.csv").exists()
    assert "quench.water_rate_kg_per_s" in format_sweep(rows)
    with pytest.raises(ValueError, match="TABLE.KEY"):
        run_sweep("nonsense", ["MSCIDC"], 1, 1, tmp_path, str(DATA / "small.toml"), workers=1)


def test_sweep_varies_a_reading_flag_by_name(tmp_path, small):
    from mission.lab.experiment import mission_seed
    from mission.lab.sweep import format_sweep, parse_setting, run_sweep
    from mission.link.runner import run_mission
    assert parse_setting("quench.model=paper,coupled") == ("quench", "model", ["paper", "coupled"])
    rows = run_sweep("quench.model=paper,coupled", ["OMS-DFC"], 1, 2, tmp_path,
                     str(DATA / "small.toml"), workers=1, progress=False)
    paper = run_mission(small.with_overrides({"quench": {"model": "paper"}}), "OMS-DFC", None,
                        mission_seed(2, 0))
    r = next(r for r in rows if r["value"] == "paper")
    assert r["fer"] == paper.fer
    assert "   coupled" in format_sweep(rows)
    with pytest.raises(ScenarioError, match="expected one of 'paper', 'coupled'"):
        run_sweep("quench.model=spread", ["OMS-DFC"], 1, 2, tmp_path, str(DATA / "small.toml"),
                  workers=1, progress=False)
