"""The built-in planners (mission/planner/: one implementation, compiled) and the compiled mission
loop (mission/link/engine.py).

The readable twins they were once tested against are gone; the nets are the archived runs re-flown
bit for bit (tests/test_readings.py, tests/test_compiled_resources.py, tests/test_archive.py), the
properties and hand-checked cases of each equation (tests/test_planner.py), and here: the
compiled loop against the per-tick loop (the planner object every link flies), lost vehicles,
and the same planners run as plain Python (NUMBA_DISABLE_JIT=1).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.planner.baselines import DFCPlanner
from mission.planner.factory import METHODS
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams, tick_params
from mission.link.runner import MissionSetup, run_mission
from vehicle_sim.world import _kernels
from vehicle_sim.world.ellipse import signed_distance_to_front
from vehicle_sim.seam import Observation, wire_commands, wire_observation
from vehicle_sim.world.core import World

ROOT = Path(__file__).resolve().parents[1]
SPLITS = {"MSCIDC": [2, 2, 2]}

# The second reading's flags (mission/scenarios/paper.toml); small.toml has the first reading's.
SECOND_READING = {"search": {"k_phi_rad": np.pi, "brownian_leg": "abs"},
                  "quench": {"model": "paper"}, "swarm": {"member_waypoints": "leader"}}
READINGS = ["second", "first"]
# the second reading with per-member waypoints in place of "leader" (MSCIDC only: the baselines do
# not read the flag)
PER_MEMBER = {**SECOND_READING, "swarm": {"member_waypoints": "per_member"}}
# the second reading's baselines: DFC's two rules (a footprint that binds on the small fires) and
# OMS's imager levels
BASELINE_READINGS = {"rules": {"dfc_rules": "oms", "dfc_footprint_m2": 1000.0},
                     "imager": {"oms_variant": "imager"}}


def _reading(scn, reading):
    if reading == "per_member":
        return scn.with_overrides(PER_MEMBER)
    if reading in BASELINE_READINGS:
        return scn.with_overrides({"baselines": BASELINE_READINGS[reading]})
    return scn.with_overrides(SECOND_READING) if reading == "second" else scn


@pytest.mark.parametrize("method,reading", [(m, r) for r in READINGS for m in METHODS]
                         + [("MSCIDC", "per_member"), ("OMS-DFC", "rules"),
                            ("OMS-DFC", "imager"), ("Levy-DFC", "rules")])
def test_compiled_mission_loop_equals_the_per_tick_loop(small, method, reading):
    """engine.fly (world and planner in one compiled loop) = the planner object's step on the
    world, tick by tick: what every link flies."""
    kw = dict(record=True, record_every_s=7.0)
    scn = _reading(small, reading)
    a = run_mission(scn, method, SPLITS.get(method), seed=6, engine="compiled", **kw)
    b = run_mission(scn, method, SPLITS.get(method), seed=6, engine="python", **kw)
    assert a.completed
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


@pytest.mark.parametrize("method,reading", [("MSCIDC", "second"), ("MSCIDC", "first"),
                                            ("MSCIDC", "per_member"), ("OMS-DFC", "second")])
def test_lost_vehicles_leave_the_front_to_the_quenchers_left(small, method, reading):
    """Vehicles 0 and 3 stop answering at tick 150: from then on they are nobody's quenchers,
    the front's quenchers hold sectors 0..N-1 (MSCIDC: eq 18 re-divided), and the others still
    find and quench the fires."""
    scn = _reading(small, reading)
    setup = MissionSetup.build(scn, method, SPLITS.get(method), 4)
    planner, p0, rng = setup.start()
    world = World(scn, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    lost, roles = [0, 3], set()
    for tick in range(3000):
        if tick >= 150:
            world.alive[lost] = False
            alive = obs.alive.copy()
            alive[lost] = False
            obs = Observation(**{**obs.__dict__, "alive": alive})
        cmd = wire_commands(planner.step(obs))
        F, V = planner.F, planner.V
        for j in range(F.a.size):
            q = F.quen[j, :F.nq[j]]
            if tick >= 150:
                assert not set(q.tolist()) & set(lost)
            if method == "MSCIDC" and q.size:
                assert sorted(V.sector[q].tolist()) == list(range(q.size))
        roles.update(np.delete(np.asarray(planner.role), lost).tolist())
        if world.all_out:
            break
        obs = wire_observation(world.step(cmd))
    assert {0, 2} <= roles          # the others searched and quenched


def test_compiled_loop_honours_the_time_cap(small):
    res = run_mission(small, "Uniform-DFC", None, seed=1, time_cap_s=20.0, engine="compiled")
    assert not res.completed and res.sim_time_s == pytest.approx(20.0)


def test_unknown_engine_is_refused(small):
    with pytest.raises(ValueError, match="engine"):
        run_mission(small, "MSCIDC", [2, 2, 2], engine="turbo")


def test_planners_report_phases(small):
    setup = MissionSetup.build(small, "MSCIDC", [2, 2, 2], 1)
    planner, _, _ = setup.start()
    assert isinstance(planner, MSCIDCPlanner)
    assert planner.phase_counts() == (3, 0) and planner.swarm_of.tolist() == [0, 0, 1, 1, 2, 2]
    with pytest.raises(ValueError, match="walk"):
        DFCPlanner(setup.planner_params, "Spiral", 4, np.random.default_rng(0))


def test_tick_params_name_every_reading(small):
    from vehicle_sim.scenario import load_scenario
    second = tick_params(PlannerParams.from_scenario(load_scenario()))
    first = tick_params(PlannerParams.from_scenario(small))
    assert second.repulsion and second.brownian_abs and second.member_waypoints == 2
    assert not first.brownian_abs and first.member_waypoints == 0
    off = tick_params(PlannerParams.from_scenario(small.with_overrides(
        {"merging": {"repulsion": "off"}, "baselines": {"dfc_rules": "oms",
                                                        "oms_variant": "imager"}})))
    assert not off.repulsion and off.dfc_rules and off.oms_imager
    prm = PlannerParams.from_scenario(small)
    assert first.gamma == prm.gamma and first.dt == prm.dt and first.delta_s == prm.delta_s
    assert set(type(first)._fields) - {"brownian_abs", "oms_imager"} <= set(vars(prm))


# the same planners as plain Python: numba's Generator is NumPy's, libm is libm, so the missions
# come out the same (Python's math.hypot is not libm's: any difference shows here)
_PLAIN = """
import json, sys
from vehicle_sim.scenario import load_scenario
from mission.link.runner import run_mission
from mission.link.engine import fly
assert not hasattr(fly, "py_func")          # plain Python, not a numba dispatcher
scn = load_scenario(sys.argv[1])
out = {m: run_mission(scn, m, None, 2, time_cap_s=60.0).to_dict() for m in sys.argv[2].split(",")}
print(json.dumps(out))
"""


@pytest.mark.parametrize("scenario", ["small.toml",
                                      pytest.param("resources_small.toml", marks=pytest.mark.slow)])
def test_the_planners_run_as_plain_python(scenario):
    """A short mission of each method under NUMBA_DISABLE_JIT=1 (a subprocess: the flag is
    read at import) equals the compiled one."""
    path = str(ROOT / "tests" / "data" / scenario)
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", _PLAIN, path, ",".join(METHODS)], env=env,
                          capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    plain = json.loads(proc.stdout)
    from vehicle_sim.scenario import load_scenario
    scn = load_scenario(path)
    for m in METHODS:
        assert plain[m] == json.loads(json.dumps(run_mission(scn, m, None, 2,
                                                             time_cap_s=60.0).to_dict())), m


@settings(max_examples=200, deadline=None)
@given(dx=st.floats(-3000, 3000), dy=st.floats(-3000, 3000), a=st.floats(5.0, 2000.0),
       ratio=st.floats(0.34, 1.0))
def test_front_distance_over_arrays_is_the_scalar_kernel(dx, dy, a, ratio):
    """``ellipse.signed_distance_to_front`` (arrays, what the GCS and figures call) is the
    planner's scalar ``signed_distance`` element by element: one implementation, two calls."""
    b = a * ratio
    d_np, t_np = signed_distance_to_front(np.array([dx]), np.array([dy]), a, b)
    d_nb, t_nb = _kernels.signed_distance(dx, dy, a, b)
    assert d_nb == pytest.approx(float(d_np[0]), rel=1e-12, abs=1e-9)
    assert np.cos(t_nb) == pytest.approx(np.cos(float(t_np[0])), abs=1e-9)


def test_kernel_cache_is_keyed_by_every_compiled_source(tmp_path, monkeypatch):
    """An edit of a kernel another compiled module inlines must not be served from a stale cache
    (every planner module: the mission loop inlines them all)."""
    from vehicle_sim.world import _jit_cache
    for rel in ("vehicle_sim/world/_kernels.py", "mission/planner/search.py",
                "mission/link/engine.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1\n")
    monkeypatch.setattr(_jit_cache, "_ROOT", tmp_path)
    before = _jit_cache._digest()
    (tmp_path / "mission/planner/search.py").write_text("x = 2\n")
    assert _jit_cache._digest() != before
    (tmp_path / "mission/planner/new_module.py").write_text("y = 1\n")      # a module added
    assert _jit_cache._digest() != before
