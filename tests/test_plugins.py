"""Plug-in planners (docs/planners.md): the registry, the seam's boundary check, the worked example
in-process and in lockstep SITL, an experiment that keeps going past a broken plug-in."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import tomllib
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest

from mission.lab.experiment import format_tables, run_experiment
from mission.link.runner import run_mission
from mission.planner import builtin
from mission.planner.factory import METHODS
from mission.planner.protocol import CheckedPlanner, PlannerError, command_problem
from mission.planner.registry import GROUP, available, resolve
from vehicle_sim.seam import Commands

ROOT = Path(__file__).resolve().parent.parent
SMALL = ROOT / "tests" / "data" / "small.toml"
LAWNMOWER = "examples.lawnmower:Lawnmower"


@pytest.fixture(autouse=True)
def _checkout_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))          # examples/ is not part of the package


def _metrics(res) -> dict:
    d = res if isinstance(res, dict) else res.to_dict()
    return {k: d[k] for k in ("completed", "detection_time_s", "mission_time_s", "fer",
                              "burnt_area_m2", "sim_time_s", "fires")}


# -- the registry ------------------------------------------------------------------------------
def test_builtins_are_registered_as_entry_points_in_pyproject_and_installed():
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"][GROUP]
    assert table == builtin.BUILTINS
    assert tuple(table) == METHODS
    for name in METHODS:
        spec = resolve(name)
        assert spec.builtin and spec.factory is getattr(builtin, spec.target.split(":")[1])
    assert resolve("MSCIDC").swarms and not resolve("OMS-DFC").swarms


def test_the_installed_metadata_holds_the_builtin_entry_points():
    installed = {ep.name: ep.value for ep in entry_points(group=GROUP)}
    if not installed:     # an editable install made before pyproject.toml had the group
        pytest.skip("installed metadata predates the swarmfire.planners entry points: make setup")
    assert {k: installed.get(k) for k in builtin.BUILTINS} == builtin.BUILTINS
    assert available() == {**builtin.BUILTINS,
                           **{k: v for k, v in installed.items() if k not in builtin.BUILTINS}}


@pytest.mark.parametrize("method,words", [
    ("NoSuch", ["unknown method 'NoSuch'", "MSCIDC", "module:Class"]),
    ("no_such_module_xyz:Planner", ["cannot import module 'no_such_module_xyz'"]),
    ("examples.lawnmower:Nope", ["has no attribute 'Nope'"]),
    ("examples.lawnmower:SEARCH", ["is a int, not a planner"]),
    ("", ["planner name or module:Class"]),
])
def test_a_bad_method_name_is_refused_naming_the_problem(method, words):
    with pytest.raises(ValueError) as exc:
        resolve(method)
    for w in words:
        assert w in str(exc.value)


# -- the seam's boundary check -----------------------------------------------------------------
def test_command_problem_accepts_flyable_commands_and_names_each_fault():
    n = 3
    ok = Commands(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, bool))
    assert command_problem(ok, n) is None
    bad = {"a tuple, not": (ok.p_ref, ok.v_ff, ok.spray),
           "p_ref has shape (2, 2)": Commands(np.zeros((2, 2)), ok.v_ff, ok.spray),
           "v_ff has dtype int64": Commands(ok.p_ref, np.zeros((n, 2), int), ok.spray),
           "spray has dtype float64": Commands(ok.p_ref, ok.v_ff, np.zeros(n)),
           "p_ref[2] is [nan, 0.0]": Commands(np.array([[0, 0], [1, 1], [np.nan, 0]], float),
                                              ok.v_ff, ok.spray),
           "v_ff[0] is [inf, 0.0]": Commands(ok.p_ref, np.array([[np.inf, 0], [0, 0], [0, 0]]),
                                             ok.spray),
           "spray is a list": Commands(ok.p_ref, ok.v_ff, [False] * n)}
    for words, cmd in bad.items():
        assert words in command_problem(cmd, n)


@pytest.mark.parametrize("cls,words", [
    ("Raises", "step at t = 5 s raised ZeroDivisionError: the planner's own bug"),
    ("NaNSetpoint", "step at t = 5 s returned p_ref[1] is [nan,"),
    ("WrongShape", "returned p_ref has shape (5, 2), expected (6, 2) for 6 vehicles"),
    ("WrongDtype", "returned spray has dtype int64, expected bool"),
    ("NotCommands", "returned a tuple, not vehicle_sim.seam.Commands"),
    ("BadConstructor", "plugin_planners:BadConstructor(params, swarm_sizes, rng) raised KeyError"),
    ("NoStep", "which has no step(obs) method"),
])
def test_a_broken_plugin_is_refused_naming_it_and_the_problem(small, cls, words):
    with pytest.raises(PlannerError) as exc:
        run_mission(small, f"plugin_planners:{cls}", seed=1, time_cap_s=60.0)
    assert f"planner 'plugin_planners:{cls}'" in str(exc.value)
    assert words in str(exc.value)


def _cli(argv, capsys) -> tuple[int, str]:
    """``swarmfire ARGV`` in this process (its exit code and stderr): the command's own code path
    without an interpreter's start and imports (~3 CPU s a process)."""
    from mission.cli import main
    try:
        code = main(argv)
    except SystemExit as exc:                     # argparse's errors
        code = exc.code
    return code, capsys.readouterr().err


def test_cli_refuses_a_bad_method_and_a_broken_plugin_with_clear_errors(capsys):
    code, err = _cli(["run", "--method", "NoSuch"], capsys)
    assert code == 2 and "unknown method 'NoSuch'" in err
    # main() returns, it does not raise: no traceback reaches the user
    code, err = _cli(["run", "--scenario", str(SMALL), "--method", "tests.plugin_planners:NaNSetpoint",
                      "--time-cap", "30"], capsys)
    assert code == 4, err
    assert "planner 'tests.plugin_planners:NaNSetpoint': step at t = 5 s returned p_ref[1]" in err


# -- the plug-in path flies the paper's methods exactly ---------------------------------------
@pytest.mark.parametrize("name", ["MSCIDC", "Levy-DFC"])
def test_a_builtin_flown_as_a_plugin_gives_its_mission_bit_for_bit(small, name):
    """``mission.planner.builtin:X`` is a plug-in (per-tick loop, boundary check, hooks read
    with getattr): it flies the compiled loop's mission exactly, swarms and placement included."""
    target = builtin.BUILTINS[name]
    assert not resolve(target).builtin
    ref = run_mission(small, name, seed=2)
    res = run_mission(small, target, seed=2)
    assert res.swarm_sizes == ref.swarm_sizes and res.method == target
    assert _metrics(res) == _metrics(ref)


def test_the_plugin_path_refuses_nothing_the_builtins_command(small):
    from mission.link.runner import MissionSetup
    setup = MissionSetup.build(small, "mission.planner.builtin:MSCIDC", None, 1)
    planner, _, _ = setup.start()
    assert isinstance(planner, CheckedPlanner) and planner.compiled_loop is None
    assert planner.swarm_of.tolist() == [0, 0, 1, 1, 2, 2]         # hooks pass through


# -- the worked example ------------------------------------------------------------------------
def test_lawnmower_completes_the_small_scenario_deterministically(small):
    a = run_mission(small, LAWNMOWER, seed=1, record=True, record_every_s=10.0)
    b = run_mission(small, LAWNMOWER, seed=1, record=True, record_every_s=10.0)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())        # byte for byte
    assert a.completed and a.swarm_sizes == [6] and a.method == LAWNMOWER
    c = run_mission(small, LAWNMOWER, seed=2)
    assert _metrics(c) != _metrics(a)                               # the seed matters
    tl = a.timeline
    assert set(np.unique(tl["roles"])) <= {0, 2} and max(tl["mitigating"]) > 0
    assert all(s + q == 6 for s, q in zip(tl["searching"], tl["mitigating"]))
    # every engine but the reference world flies a plug-in the same way
    assert _metrics(run_mission(small, LAWNMOWER, seed=1, engine="python")) == _metrics(a)


@pytest.mark.parametrize("scenario,n", [("small", 6), ("paper", 15), ("paper", 7), ("small", 200)])
def test_lawnmower_lanes_cover_the_area_at_the_detection_distance(request, scenario, n):
    from examples.lawnmower import Lawnmower
    from mission.planner.params import PlannerParams
    pp = PlannerParams.from_scenario(request.getfixturevalue(scenario))
    lm = Lawnmower(pp, [n], np.random.default_rng(0))
    d_det = pp.sigma_m * np.sqrt(-2 * np.log(pp.gamma))
    assert np.exp(-d_det ** 2 / (2 * pp.sigma_m ** 2)) == pytest.approx(pp.gamma)
    xs = np.unique(np.concatenate([lanes[:, 0] for lanes in lm.lanes]))
    assert 0.0 < xs[0] <= d_det and pp.width_m - d_det <= xs[-1] < pp.width_m
    assert np.diff(xs).max() <= 2 * d_det + 1e-9   # no point farther than d_det from a lane


def test_lawnmower_in_lockstep_sitl_equals_the_in_process_run(tmp_path, small):
    """The command of docs/planners.md: ``swarmfire sitl --lockstep --method
    examples.lawnmower:Lawnmower`` (three processes over UDP) = ``run_mission``, same seed."""
    out = tmp_path / "mission.json"
    cmd = [sys.executable, "-m", "mission.cli", "sitl", "--lockstep", "--method", LAWNMOWER,
           "--scenario", str(SMALL), "--seed", "1", "--no-gcs", "--mission-out", str(out),
           "--wall-timeout", "90", "--quiet"]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stdout + run.stderr
    res = json.loads(out.read_text())
    ref = run_mission(small, LAWNMOWER, seed=1)
    assert res["link"]["end"] == "every fire out" and res["method"] == LAWNMOWER
    assert _metrics(res) == _metrics(ref)


def test_a_plugin_failing_over_mavlink_ends_the_mission_with_a_planner_error(tmp_path):
    out = tmp_path / "mission.json"
    cmd = [sys.executable, "-m", "mission.cli", "sitl", "--lockstep", "--method",
           "tests.plugin_planners:Raises", "--scenario", str(SMALL), "--seed", "1", "--no-gcs",
           "--mission-out", str(out), "--wall-timeout", "60", "--quiet"]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 4, run.stdout + run.stderr
    res = json.loads(out.read_text())
    assert res["link"]["end"].startswith("planner error: planner 'tests.plugin_planners:Raises': "
                                         "step at t = 5 s raised ZeroDivisionError")
    assert res["sim_time_s"] == 5.0 and not res["completed"]


# -- Tables II/III -----------------------------------------------------------------------------
def test_experiment_adds_a_plugin_row_and_keeps_going_past_its_failures(tmp_path, monkeypatch):
    out = tmp_path / "exp"
    methods = ["MSCIDC", "OMS-DFC", "plugin_planners:FailsOnSomeSeeds"]
    s1 = run_experiment(out, runs=3, seed=1, scenario_path=str(SMALL), workers=1, progress=False,
                        methods=methods)
    rows = list(csv.DictReader((out / "runs.csv").open()))
    plug = [r for r in rows if r["method"] == methods[2]]
    assert [int(r["run"]) for r in plug] == [1, 2]             # run 0's planner failed
    assert len(rows) == 3 * (2 + 1) + 2                         # Table II x2, OMS-DFC, plug-in
    fails = list(csv.DictReader((out / "failures.csv").open()))
    assert [(f["method"], f["run"]) for f in fails] == [(methods[2], "0")]
    assert "raised RuntimeError: doomed mission" in fails[0]["error"]
    assert [f["run"] for f in s1["failed"]] == [0]
    cell = s1["table3"][methods[2]]
    assert cell["runs"] == 2 and cell["paper"]["fer"] is None
    text = format_tables(s1)
    assert "plugin_planners:FailsOnSomeSeeds | " in text and "Failed missions (1;" in text
    from mission.lab.report import write_report
    html = Path(write_report(out, out / "report.html", scenario_path=str(SMALL), draw=False)).read_text()
    assert "Failed missions (1)" in html and "doomed mission" in html
    # fixed, resumed: only the failed mission flies again; nothing done is flown twice
    monkeypatch.setenv("SWARMFIRE_TEST_FIXED", "1")
    s2 = run_experiment(out, runs=3, seed=1, scenario_path=str(SMALL), workers=1, progress=False,
                        methods=methods)
    rows2 = list(csv.DictReader((out / "runs.csv").open()))
    assert rows2[:len(rows)] == rows and len(rows2) == len(rows) + 1
    assert rows2[-1]["method"] == methods[2] and rows2[-1]["run"] == "0"
    assert s2["failed"] == [] and not (out / "failures.csv").exists()
    assert s2["table3"][methods[2]]["runs"] == 3
    assert s2["table3"]["MSCIDC"] == s1["table3"]["MSCIDC"]


def test_experiment_methods_option_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "exp"
    cmd = [sys.executable, "-m", "mission.cli", "experiment", "--runs", "1", "--scenario", str(SMALL),
           "--out", str(out), "--workers", "1", "--quiet", "--methods", f"MSCIDC,{LAWNMOWER}"]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert f"{LAWNMOWER} | " in run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["table3"][LAWNMOWER]["completed"] == 1
    code, err = _cli(cmd[3:-1] + ["paper,NoSuch"], capsys)
    assert code == 2 and "unknown method 'NoSuch'" in err


def test_sweep_export_and_animate_take_a_plugin(tmp_path, capsys):
    from mission.cli import main
    assert main(["sweep", "--scenario", str(SMALL), "--set", "quench.spray_range_m=20,30",
                 "--methods", f"MSCIDC,{LAWNMOWER}", "--runs", "1", "--workers", "1", "--quiet",
                 "--out", str(tmp_path / "sweep")]) == 0
    out = capsys.readouterr().out
    assert out.count(LAWNMOWER[:12]) == 2 and out.count("MSCIDC") == 2    # both values
    assert main(["export", "--scenario", str(SMALL), "--method", LAWNMOWER, "--time-cap", "60",
                 "--out", str(tmp_path / "export")]) == 0
    metrics = list(csv.DictReader((tmp_path / "export" / "metrics.csv").open()))
    assert metrics[-1]["searching"] != "" and int(metrics[0]["searching"]) == 6
    assert main(["animate", "--scenario", str(SMALL), "--method", "plugin_planners:Hover",
                 "--time-cap", "30", "--out", str(tmp_path / "hover.gif")]) == 0
    assert (tmp_path / "hover.gif").stat().st_size > 0       # roles not reported: drawn as D
