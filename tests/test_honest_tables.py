"""Tables that tell the truth on any scenario: experiment, report and figures name the scenario's
own fleet and Table III split, and set the paper's values and ratios beside ours only for a
scenario that declares itself the paper's (``[scenario] reproduces = "paper"``)."""
import re
from pathlib import Path

import pytest

from mission.lab.experiment import PAPER_TABLE3, format_tables, run_experiment, summarise
from mission.lab.report import write_report
from vehicle_sim.scenario import load_scenario

from conftest import DATA

PAPER_VALUES = [f"{v:.2f}" for row in PAPER_TABLE3.values() for v in row[:2]]


def _fleet_of_24(tmp_path: Path, reproduces: bool = False) -> Path:
    """small.toml with 24 UAVs in 8 swarms (Table II: 2 x 12 and 8 x 3), 10 minutes capped."""
    text = (DATA / "small.toml").read_text()
    text = re.sub(r"n_uavs = 6\n", "n_uavs = 24\n", text)
    text = re.sub(r"table2_swarms = .*\n", "table2_swarms = [[12, 12], [3, 3, 3, 3, 3, 3, 3, 3]]\n", text)
    text = re.sub(r"table3_swarms = .*\n", "table3_swarms = [3, 3, 3, 3, 3, 3, 3, 3]\n", text)
    text = text.replace("time_cap_s = 7200.0", "time_cap_s = 600.0")
    if reproduces:
        text = text.replace('name = "small"\n', 'name = "small"\nreproduces = "paper"\n')
    path = tmp_path / ("paperish.toml" if reproduces else "fleet24.toml")
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fleet24")
    path = _fleet_of_24(tmp)
    out = tmp / "exp"
    summary = run_experiment(out, runs=1, seed=2, scenario_path=str(path), workers=1,
                             progress=False, methods=("MSCIDC", "OMS-DFC"))
    return path, out, summary


def test_experiment_tables_name_the_scenarios_fleet_and_no_paper_value(experiment):
    _, _, summary = experiment
    text = format_tables(summary)
    assert "Table II: MSCIDC for different swarm numbers (24 UAVs)" in text
    assert "Table III: performance of the methods (24 UAVs; MSCIDC with the 8-swarm split " \
           "3-3-3-3-3-3-3-3)" in text
    assert "15 UAVs" not in text and "7-swarm" not in text
    assert "paper" not in text and "ratio" not in text
    assert not any(v in text for v in PAPER_VALUES)
    assert summary["fleet"] == {"n_uavs": 24, "table3_swarms": [3] * 8}
    assert summary["reproduces"] is None and summary["paper_reduction_vs_oms_pct"] is None
    for table in ("table2", "table3"):
        for cell in summary[table].values():
            assert set(cell["paper"].values()) == {None} and set(cell["ratio"].values()) == {None}


def test_report_names_the_fleet_and_shows_no_paper_column(experiment):
    path, out, _ = experiment
    html = write_report(out, out / "report.html", scenario_path=str(path), draw=False).read_text()
    assert "24 UAVs; MSCIDC with the 8-swarm split 3-3-3-3-3-3-3-3" in html
    assert "15 UAVs" not in html and "<th>paper</th>" not in html and "<th>ratio</th>" not in html
    assert "Results beside the paper" not in html and "(paper " not in html
    assert not any(f">{v}<" in html for v in PAPER_VALUES)


def test_figures_name_the_fleet(experiment, monkeypatch, tmp_path):
    import matplotlib.figure
    from mission.lab import figures
    titles = []
    real = matplotlib.figure.Figure.suptitle
    monkeypatch.setattr(matplotlib.figure.Figure, "suptitle",
                        lambda self, t, **kw: titles.append(t) or real(self, t, **kw))
    path, out, _ = experiment
    scn = load_scenario(path)
    figures.fig13_boxplots(out / "runs.csv", tmp_path, "3-3-3-3-3-3-3-3", figures._fleet(scn))
    figures.fig12_area(scn.with_overrides({"simulation": {"time_cap_s": 60.0}}), 1, [3] * 8,
                       tmp_path)
    assert len(titles) == 2 and all("24 UAVs" in t and "3-3-3-3-3-3-3-3" in t for t in titles)
    assert not any("15 UAVs" in t for t in titles)


def test_a_scenario_that_declares_itself_the_papers_gets_the_papers_columns(tmp_path, experiment):
    """The declaration, not the name or the fleet, decides: the same rows summarised on the same
    scenario with ``reproduces = "paper"`` carry the paper's values and ratios."""
    _, out, _ = experiment
    import csv
    rows = list(csv.DictReader((out / "runs.csv").open()))
    declared = load_scenario(_fleet_of_24(tmp_path, reproduces=True))
    assert declared.name == "small" and declared.reproduces == "paper"
    s = summarise(rows, declared)
    text = format_tables(s)
    assert "paper" in text and "ratio" in text and "52.63" in text        # OMS-DFC's detection
    assert "(24 UAVs; MSCIDC with the 8-swarm split 3-3-3-3-3-3-3-3)" in text
    assert s["table3"]["OMS-DFC"]["paper"]["detection_min"] == 52.63


def test_the_papers_scenario_keeps_its_columns(paper):
    text = format_tables(summarise([], paper))
    assert "(15 UAVs; MSCIDC with the 7-swarm split 3-2-2-2-2-2-2)" in text
    assert "ours   paper  ratio" in text and "24.13" in text and "(paper 60.3%)" in text
