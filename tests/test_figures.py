"""Figures are drawn from real runs (smoke + the quench-time experiment behind Fig 6)."""
import pytest

from mission.lab.experiment import run_experiment
from mission.lab.figures import fig12_area, fig13_boxplots, quench_time
from vehicle_sim.scenario.models import PhysicsParams

from conftest import DATA


def test_fig6_quench_time_without_growth_is_eq13(paper):
    rq = PhysicsParams.from_scenario(paper).quench_rate_m2ps
    qt = quench_time(paper, 2e5, 4, growth=False)
    assert qt == pytest.approx(2e5 / (4 * rq), rel=0.03)
    # the paper's quench model: a fire sprayed from the start never grows, eq 13 holds with growth
    assert quench_time(paper, 2e5, 4, growth=True) == pytest.approx(qt, rel=1e-9)
    coupled = paper.with_overrides({"quench": {"model": "coupled"}})
    assert quench_time(coupled, 2e5, 4, growth=True) > qt      # spreading under the spray slows it


def test_fig12_and_fig13_write_pngs(tmp_path, small):
    run_experiment(tmp_path / "e", runs=2, seed=1, scenario_path=str(DATA / "small.toml"),
                   workers=1, progress=False)
    p13 = fig13_boxplots(tmp_path / "e" / "runs.csv", tmp_path, "2-2-2")
    p12 = fig12_area(small, 3, [2, 2, 2], tmp_path)
    for p in (p12, p13):
        assert p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10000
