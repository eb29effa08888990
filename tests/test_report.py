"""swarmfire report: one self-contained HTML file per experiment."""
from __future__ import annotations

import base64
import csv
import io
import json
import re
from html.parser import HTMLParser

import pytest

from mission.cli import main
from mission.lab.experiment import run_experiment
from mission.lab.figures import fig12_area, fig13_boxplots
from mission.lab.report import write_report

from conftest import DATA


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.tags, self.links = [], [], {}
        self._a = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        for k in ("src", "href"):
            if k in a:
                self.refs.append(a[k])
        if tag == "a" and "download" in a:
            self.links[a["download"]] = a["href"]


@pytest.fixture(scope="module")
def experiment(tmp_path_factory, small):
    out = tmp_path_factory.mktemp("exp")
    run_experiment(out, runs=2, seed=1, scenario_path=str(DATA / "small.toml"), workers=1,
                   progress=False)
    figs = out / "figures"
    figs.mkdir()
    fig13_boxplots(out / "runs.csv", figs, "2-2-2")
    fig12_area(small, 3, [2, 2, 2], figs)
    return out


def test_report_is_self_contained_with_tables_figures_and_data(experiment, tmp_path):
    path = write_report(experiment, tmp_path / "r.html", draw=False)
    text = path.read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    # nothing from the internet: every src/href is a data: URL (or an in-page anchor)
    assert p.refs and all(r.startswith(("data:", "#")) for r in p.refs), \
        [r[:40] for r in p.refs if not r.startswith(("data:", "#"))]
    assert "script" not in p.tags and not re.search(r"https?://", text)
    # the figures, as real PNGs
    imgs = [r for r in p.refs if r.startswith("data:image/png;base64,")]
    assert len(imgs) == 2
    for r in imgs:
        assert base64.b64decode(r.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Fig 12" in text and "Fig 13" in text
    # runs.csv for download, byte for byte
    href = p.links["runs.csv"]
    assert href.startswith("data:text/csv;base64,")
    assert base64.b64decode(href.split(",", 1)[1]) == (experiment / "runs.csv").read_bytes()
    rows = list(csv.DictReader(io.StringIO(base64.b64decode(href.split(",", 1)[1]).decode())))
    assert len(rows) == 12
    summ = json.loads(base64.b64decode(p.links["summary.json"].split(",", 1)[1]))
    assert summ["experiment"]["runs"] == 2
    # small.toml does not declare itself the paper's: its own fleet, our values only (the
    # paper's columns on a scenario that does: tests/test_honest_tables.py)
    assert "Table II" in text and "(6 UAVs; MSCIDC with the 3-swarm split 2-2-2)" in text
    assert "24.13" not in text and "71.56" not in text and "<th>paper</th>" not in text
    ours = summ["table3"]["MSCIDC"]["mission_min"]
    assert f"{ours:.2f}" in text
    # scenario and parameters from the TOML
    assert "small" in text and "<code>sigma_m</code>" in text and "[quench]" in text
    assert "1500" in text                                  # fire 2's x


def test_report_cli_default_path(experiment, capsys):
    assert main(["report", "--runs-dir", str(experiment), "--no-draw"]) == 0
    assert (experiment / "report.html").exists()
    assert str(experiment / "report.html") in capsys.readouterr().out


def test_report_without_summary_is_refused(tmp_path, capsys):
    assert main(["report", "--runs-dir", str(tmp_path)]) == 2
    assert "summary.json" in capsys.readouterr().err


@pytest.mark.slow
def test_report_draws_all_figures_when_none_exist(tmp_path):
    run_experiment(tmp_path, runs=2, seed=1, scenario_path=str(DATA / "small.toml"), workers=1,
                   progress=False)
    text = write_report(tmp_path, mc_runs=2).read_text()
    assert text.count("data:image/png;base64,") == 6
