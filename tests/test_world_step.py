"""The world's one step (vehicle_sim/world/step.py): hand-checked cases per equation, properties,
and the same step run as plain Python under NUMBA_DISABLE_JIT=1."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.link.runner import run_mission
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import Commands
from vehicle_sim.world.core import World
from vehicle_sim.world.fire import FireField, quench_rate, spray_coverage

from conftest import DATA

ROOT = Path(__file__).resolve().parents[1]
QUIET = {"sensors": {"temperature_noise_k": 0.0, "dtdt_noise_k_per_s": 0.0}}


def _world(scn, p0):
    from vehicle_sim.scenario.models import PhysicsParams
    w = World(scn, PhysicsParams.from_scenario(scn), len(p0))
    return w, w.reset(np.asarray(p0, dtype=float), np.random.default_rng(0))


def test_sensors_by_hand_at_a_known_distance_from_a_circular_fire(small):
    """Fire 2 of small.toml: a circle of radius 30 m at (1500, 500).  A vehicle 100 m outside
    its front (at x = 1630) and 1000+ m from fire 1: T = 300 exp(-100 / 150) = 154.0 K (fire 1,
    ~1114 m away, adds 300 exp(-1114/150) = 0.18 K); eq 8: P = exp(-100^2 / (2 200^2)) =
    exp(-0.125) = 0.8825 < gamma = 0.95: not seen (NaN profile); a second vehicle 20 m outside:
    P = exp(-400 / 80000) = 0.995 > gamma, so fire 2 is seen; fire 1 is beyond R_sen (600 m):
    P = 0, unseen."""
    scn = small.with_overrides(QUIET)
    w, obs = _world(scn, [[1630.0, 500.0]])
    d1 = math.dist((1630.0, 500.0), (600.0, 1400.0))          # fire 1's front: 60 x 40 ellipse
    assert obs.P[0, 1] == pytest.approx(math.exp(-0.125), rel=1e-12)
    assert obs.P[0, 0] == 0.0 and math.isnan(obs.fire_a[0]) and math.isnan(obs.fire_a[1])
    _, obs2 = _world(scn, [[1630.0, 500.0], [1500.0, 550.0]])
    assert obs2.P[1, 1] == pytest.approx(math.exp(-400.0 / 80000.0), rel=1e-12)
    assert obs2.fire_a[1] == 30.0 and obs2.fire_centre[1].tolist() == [1500.0, 500.0]
    assert obs.T[0] == pytest.approx(300.0 * math.exp(-100.0 / 150.0), abs=300 * math.exp(-(d1 - 60) / 150))
    assert obs.dTdt[0] == 0.0                                 # the first reading
    assert obs.fire_theta is None and obs.water_kg is None and obs.docked is None


def test_one_period_of_eqs_5_7_by_hand(small):
    """One vehicle at rest, p_ref 10 m east, V0 = 20, tau = 10 (small.toml): e = 10, so
    v_r = 20 * 10 / 20 = 10 m/s at the first sub-step; after 10 sub-steps of 0.1 s with
    lambda = 2 (first_order_step exactly) it has moved east and not north, at under 10 m/s, and
    a vehicle not alive has v_r = 0 (it only decays)."""
    scn = small.with_overrides(QUIET)
    w, _ = _world(scn, [[100.0, 100.0], [300.0, 300.0]])
    w.alive[1] = False
    w.v[1] = [4.0, 0.0]
    cmd = Commands(p_ref=np.array([[110.0, 100.0], [0.0, 0.0]]), v_ff=np.zeros((2, 2)),
                   spray=np.zeros(2, bool))
    obs = w.step(cmd)
    prm = w.params
    lam, dt = prm.lam, prm.physics_dt_s
    # the first sub-step by hand: v = 10 (1 - e^{-0.2}) = 1.8127, p = 100 + 10 (0.1 - (1 - e^{-0.2}) / 2)
    assert 0.0 < obs.p[0, 0] - 100.0 < 10.0 and obs.p[0, 1] == 100.0
    assert 0.0 < obs.v[0, 0] < 10.0
    # the lost vehicle: v(t) = 4 e^{-lambda t}, x(t) = 300 + 4 (1 - e^{-lambda t}) / lambda
    T = prm.substeps * dt
    assert obs.v[1, 0] == pytest.approx(4.0 * math.exp(-lam * T), rel=1e-12)
    assert obs.p[1, 0] == pytest.approx(300.0 + 4.0 * (1 - math.exp(-lam * T)) / lam, rel=1e-12)
    assert obs.t == pytest.approx(prm.planner_dt_s)


def test_quench_by_hand_one_sprayer_on_a_circle(small):
    """Growth off (alpha tiny), one vehicle on fire 2's front (radius 30 m) spraying: one
    physics step removes r_q dt * coverage / swath of area, coverage = min(swath, perimeter).
    small.toml: r_q = 1.85 / 0.0184 = 100.54 m^2/s, swath 40 m < perimeter 188.5 m, so 10
    sub-steps of 0.1 s remove 100.54 m^2 (while the vehicle stays within spray range)."""
    scn = small.with_overrides({**QUIET, "fire_spread": {"alpha": 1e-12}})
    w, _ = _world(scn, [[1530.0, 500.0]])
    area0 = w.fires.area[1]
    w.step(Commands(p_ref=np.array([[1530.0, 500.0]]), v_ff=np.zeros((1, 2)), spray=np.ones(1, bool)))
    r_q = w.params.quench_rate_m2ps
    assert r_q == pytest.approx(1.85 / 0.0184)
    assert area0 - w.fires.area[1] == pytest.approx(r_q * 1.0, rel=1e-6)
    assert w.fires.a[1] == pytest.approx(w.fires.b[1], rel=1e-12)   # the circle stays a circle
    assert w.water_used_kg[0] == pytest.approx(1.85)                # W_r for one planner period


@settings(max_examples=200, deadline=None)
@given(angles=st.lists(st.floats(0.0, 2 * math.pi), min_size=1, max_size=8),
       perimeter=st.floats(1.0, 5000.0), swath=st.floats(1.0, 100.0))
def test_spray_coverage_is_bounded_by_one_swath_and_by_the_sum_and_the_front(angles, perimeter,
                                                                             swath):
    n = len(angles)
    c = spray_coverage(np.array(angles), n, perimeter, swath)
    assert min(swath, perimeter) * (1 - 1e-12) <= c <= min(n * swath, perimeter) * (1 + 1e-12)


@settings(max_examples=100, deadline=None)
@given(r=st.floats(5.0, 500.0), n=st.integers(1, 6), q=st.floats(1.0, 500.0))
def test_quench_rate_of_sprayers_at_one_point_is_one_swath(r, n, q):
    """N sprayers on the same front point cover one swath: the quench rate is r_q, not N r_q
    (eq 12 with overlapping swaths); sprayers on another front add nothing."""
    nearest_j = np.array([0] * n + [1], dtype=np.int64)
    nearest_t = np.full(n + 1, 0.7)
    swath = min(40.0, 2 * math.pi * r)
    assert quench_rate(0, nearest_j, nearest_t, np.empty(n + 1), r, r, q, swath) == \
        pytest.approx(q, rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(a=st.floats(10.0, 300.0), ratio=st.floats(0.3, 1.0), steps=st.integers(1, 200))
def test_an_unsprayed_fire_grows_at_R_and_books_its_area_as_burnt(a, ratio, steps):
    f = FireField(np.zeros((1, 2)), np.array([a]), np.array([a * ratio]), 0.0711)
    for k in range(steps):
        f.step(0.1, 0.0, (k + 1) * 0.1)
    assert f.a[0] == pytest.approx(a + 0.0711 * 0.1 * steps, rel=1e-12)
    assert f.peak_area[0] == pytest.approx(f.area[0], rel=1e-12)


def test_world_attributes_are_the_state_records_arrays(small):
    """World is a wrapper: its arrays are the step's record's, stepped in place, and refuse
    being replaced (set their elements)."""
    w, _ = _world(small, [[10.0, 10.0], [20.0, 20.0]])
    assert w.p is w.state.p and w.docked is w.state.RS.docked and w.fires.a is w.state.a
    assert w.state.RS.water_used is w.state.water_used          # one count of the water sprayed
    with pytest.raises(AttributeError):
        w.p = np.zeros((2, 2))


_NOJIT = """
import json, sys
import numba
from vehicle_sim.scenario import load_scenario
from vehicle_sim.world import step
from mission.link.runner import run_mission
assert numba.config.DISABLE_JIT and not isinstance(step.world_step, numba.core.dispatcher.Dispatcher)
r = run_mission(load_scenario(sys.argv[1]), sys.argv[2], None, 3, time_cap_s=float(sys.argv[3]),
                engine=sys.argv[4])
print(json.dumps(r.to_dict()))
"""


@pytest.mark.parametrize("path,method,cap", [(DATA / "small.toml", "OMS-DFC", 40.0),
                                             (DATA / "resources_small.toml", "MSCIDC", 30.0),
                                             (DATA / "wind_small.toml", "Levy-DFC", 30.0)])
def test_the_step_runs_as_plain_python_under_numba_disable_jit(path, method, cap):
    """The same step, interpreted (NUMBA_DISABLE_JIT=1: for reading it with pdb), flies the
    mission the compiled step flies: the same result (to rounding: the interpreter's math
    functions are not LLVM's, e.g. math.hypot)."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", _NOJIT, str(path), method, str(cap), "python"],
                         env=env, capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    plain = json.loads(out.stdout.strip().splitlines()[-1])
    jit = run_mission(load_scenario(path), method, None, 3, time_cap_s=cap,
                      engine="python").to_dict()
    assert plain["sim_time_s"] == jit["sim_time_s"] == cap
    assert plain["burnt_area_m2"] == pytest.approx(jit["burnt_area_m2"], rel=1e-9)
    assert [f["detection_time_s"] for f in plain["fires"]] == \
        [f["detection_time_s"] for f in jit["fires"]]
    if "vehicles" in jit:
        for a, b in zip(plain["vehicles"], jit["vehicles"]):
            assert a["docked"] == b["docked"]
            assert a["battery_frac"] == pytest.approx(b["battery_frac"], abs=2e-3)
