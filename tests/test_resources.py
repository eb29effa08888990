"""Issue 14 resources in the world: tanks, sources, batteries, bases, failsafes."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.link.runner import run_mission
from vehicle_sim.world import resources as res
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.world.power import G, hover_power_w, power_w, powers_into
from vehicle_sim.scenario import ScenarioError, load_scenario, parse_scenario
from vehicle_sim.seam import Commands, wire_battery_frac, wire_observation, wire_water_kg
from vehicle_sim.world.core import World

from conftest import DATA

@pytest.fixture(scope="module")
def rsc():
    return load_scenario(DATA / "resources_small.toml")


def _world(scn, n, p0, seed=1):
    w = World(scn, PhysicsParams.from_scenario(scn), n)
    obs = w.reset(np.asarray(p0, dtype=float).reshape(n, 2), np.random.default_rng(seed))
    return w, obs


def _hold(xy, spray=False, n=1):
    return Commands(p_ref=np.tile(np.asarray(xy, dtype=float), (n, 1)), v_ff=np.zeros((n, 2)),
                    spray=np.full(n, spray))


def _with(scn, table: str, **values):
    data = json.loads(json.dumps(scn.data))
    data[table].update(values)
    return parse_scenario(data, "test.toml")


# -- scenario tables --------------------------------------------------------------------------
def test_paper_scenario_has_no_resource_tables(paper, small):
    for scn in (paper, small):
        assert scn.water is None and scn.battery is None
        w, obs = _world(scn, 2, [[100.0, 100.0], [200.0, 200.0]])
        assert obs.water_kg is None and obs.battery_frac is None and obs.docked is None
        assert np.all(np.isinf(w.water_kg)) and np.all(np.isinf(w.battery_j))
        assert np.all(w.battery_frac == 1.0) and not w.docked.any()


def test_resource_scenario_parses_and_runs_per_tick(rsc):
    assert rsc.water.tank_capacity_kg == 20.0 and len(rsc.water.sources) == 1
    assert rsc.battery.capacity_j == pytest.approx(400.0 * 3600.0)
    assert rsc.battery.low_code == res.ACTION_RTL and rsc.battery.critical_code == res.ACTION_LAND


@pytest.mark.parametrize("table, values, message", [
    ("water", {"tank_capacity_kg": 0.0}, "tank_capacity_kg: expected a number > 0.0"),
    ("water", {"sources": []}, "at least one water source"),
    ("water", {"sources": [{"x_m": 1.0, "y_m": 1.0, "radius_m": 5.0}]}, "exactly one of"),
    ("water", {"sources": [{"x_m": 1.0, "y_m": 1.0, "radius_m": 5.0, "refill_time_s": 3.0,
                            "refill_rate_kg_per_s": 1.0}]}, "exactly one of"),
    ("water", {"sources": [{"x_m": 9999.0, "y_m": 1.0, "radius_m": 5.0,
                            "refill_time_s": 3.0}]}, "x_m: expected a number <= 2000.0"),
    ("battery", {"critical_frac": 0.5}, "critical_frac"),
    ("battery", {"low_action": "explode"}, "low_action: expected one of 'none', 'rtl', 'land'"),
    ("battery", {"power_efficiency": 1.5}, "power_efficiency: expected a number <= 1.0"),
    ("battery", {"cells": 0}, "cells: expected an integer >= 1"),
    ("battery", {"bases": [{"x_m": 1.0, "y_m": 1.0, "radius_m": 5.0}]}, "swap_time_s: missing"),
])
def test_bad_resource_tables_are_refused_by_name(rsc, table, values, message):
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")):
        _with(rsc, table, **values)


def test_missing_battery_field_is_named(rsc):
    data = json.loads(json.dumps(rsc.data))
    del data["battery"]["capacity_wh"]
    with pytest.raises(ScenarioError, match=r"\[battery\] capacity_wh: missing"):
        parse_scenario(data, "test.toml")


# -- power model ------------------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(V=st.floats(0.0, 30.0), m=st.floats(1.0, 80.0))
def test_power_model_induced_velocity_solves_momentum_theory(V, m):
    A, CdA, eta, rho = 1.5, 0.3, 0.7, 1.225
    P = power_w(V, m, A, CdA, eta, 0.0, rho)
    W, D = m * G, 0.5 * rho * CdA * V * V
    T = np.hypot(W, D)
    vi = P * eta / T - V * D / T                    # P = T (V sin a + v_i) / eta
    u, w = V * W / T, V * D / T
    # Glauert: T = 2 rho A v_i sqrt(u^2 + (w + v_i)^2)
    assert 2 * rho * A * vi * np.hypot(u, w + vi) == pytest.approx(T, rel=1e-9)
    assert P >= T * vi / eta * (1 - 1e-12)          # the parasitic term is never negative


@settings(max_examples=100, deadline=None)
@given(V=st.lists(st.floats(0.0, 30.0), min_size=1, max_size=40),
       m=st.floats(1.0, 80.0), CdA=st.floats(0.0, 1.0))
def test_the_world_s_vectorised_power_is_power_w_bit_for_bit(V, m, CdA):
    """``powers_into`` (the battery drain's loop, vectorised) gives each vehicle the bits of
    the scalar ``power_w``: the same correctly rounded operations, in lanes."""
    speeds = np.array(V)
    masses = m + np.arange(speeds.shape[0]) * 0.37
    out = np.empty(speeds.shape[0])
    powers_into(speeds, masses, 1.5, CdA, 0.7, 50.0, 1.225, out)
    one = np.array([power_w(v, w, 1.5, CdA, 0.7, 50.0, 1.225) for v, w in zip(speeds, masses)])
    assert out.tobytes() == one.tobytes()


def test_power_model_hover_is_momentum_theory_and_grows_with_mass():
    A, CdA, eta, av, rho = 1.47, 0.3, 0.65, 50.0, 1.225
    for m in (10.0, 25.0, 40.0):
        assert power_w(0.0, m, A, CdA, eta, av, rho) == pytest.approx(
            hover_power_w(m, A, eta, av, rho), rel=1e-12)
        # (m g)^1.5 / (eta sqrt(2 rho A)) + avionics
        assert hover_power_w(m, A, eta, av, rho) == pytest.approx(
            (m * G) ** 1.5 / (eta * np.sqrt(2 * rho * A)) + av)
    speeds = np.linspace(0.0, 25.0, 26)
    light, heavy = (np.array([power_w(V, m, A, CdA, eta, av, rho) for V in speeds])
                    for m in (20.0, 40.0))
    assert np.all(heavy > light)
    # the bucket curve: translational lift first lowers the power, parasitic drag then raises it
    assert light[8] < light[0] < light[-1]


# -- water ------------------------------------------------------------------------------------
def test_spraying_empties_the_tank_at_w_r_and_an_empty_tank_sprays_nothing(rsc):
    w, _ = _world(rsc, 1, [[1000.0, 1000.0]])
    rate = w.wp.water_rate                       # W_r
    assert rate == pytest.approx(1.85)
    obs = w.step(_hold([1000.0, 1000.0], spray=True))
    assert obs.water_kg[0] == pytest.approx(20.0 - rate * 1.0)
    assert w.spraying[0]
    for _ in range(15):
        obs = w.step(_hold([1000.0, 1000.0], spray=True))
    assert obs.water_kg[0] == 0.0 and not w.spraying[0]
    assert w.water_used_kg[0] == pytest.approx(20.0, abs=rate * 0.1)


def test_empty_tank_does_not_quench(rsc):
    """A UAV on the front with an empty tank leaves the fire growing."""
    fire = rsc.fire_centres[0] + [rsc.fire_a0[0], 0.0]
    w, _ = _world(rsc, 1, [fire])
    w.water_kg[:] = 0.0
    a0 = w.fires.a[0]
    for _ in range(5):
        w.step(_hold(fire, spray=True))
    assert w.fires.a[0] > a0 and not w.spraying[0]
    w2, _ = _world(rsc, 1, [fire])
    for _ in range(5):
        w2.step(_hold(fire, spray=True))
    assert w2.fires.area[0] < w.fires.area[0]


def test_holding_at_a_source_refills_to_full_then_frees(rsc):
    src = [400.0, 400.0]
    w, _ = _world(rsc, 1, [src])
    w.water_kg[:] = 4.0
    obs = w.step(_hold(src))
    assert obs.docked[0] == res.REFILLING
    seen = []
    for _ in range(12):
        obs = w.step(_hold(src))
        seen.append((int(obs.docked[0]), float(obs.water_kg[0])))
    # 16 kg at 2 kg/s: 8 s, then free with a full tank, counted once
    assert seen[-1] == (res.FREE, 20.0) and w.refills[0] == 1
    levels = [lvl for d, lvl in seen if d == res.REFILLING]
    assert levels == sorted(levels) and 7 <= len(levels) <= 8


def test_refill_time_fills_from_any_level_in_that_time(rsc):
    scn = _with(rsc, "water", sources=[{"x_m": 400.0, "y_m": 400.0, "radius_m": 30.0,
                                        "refill_time_s": 5.0}])
    src = [400.0, 400.0]
    for level in (0.0, 15.0):
        w, _ = _world(scn, 1, [src])
        w.water_kg[:] = level
        times = []
        for _ in range(8):
            obs = w.step(_hold(src))
            times.append(int(obs.docked[0]))
        assert w.refills[0] == 1 and w.water_kg[0] == 20.0
        # refilling from the first step's end (the hold is seen there) for 5 s
        assert 4 <= times.count(res.REFILLING) <= 6


def test_leaving_a_source_ends_the_refill_uncounted(rsc):
    w, _ = _world(rsc, 1, [[400.0, 400.0]])
    w.water_kg[:] = 2.0
    w.step(_hold([400.0, 400.0]))
    assert w.docked[0] == res.REFILLING
    w.step(_hold([900.0, 400.0]))
    assert w.docked[0] == res.FREE and w.refills[0] == 0 and 2.0 < w.water_kg[0] < 20.0


def test_flying_past_a_source_does_not_refill(rsc):
    w, _ = _world(rsc, 1, [[300.0, 400.0]])
    w.water_kg[:] = 2.0
    w.v[0] = [20.0, 0.0]
    for _ in range(10):
        w.step(_hold([2000.0, 400.0]))
        assert w.docked[0] == res.FREE
    assert w.water_kg[0] == 2.0


# -- battery ----------------------------------------------------------------------------------
def test_battery_drains_at_the_power_model_with_the_water_on_board(rsc):
    b = rsc.battery
    w, _ = _world(rsc, 2, [[1000.0, 1000.0], [1100.0, 1000.0]])
    w.water_kg[1] = 0.0
    w.step(Commands(p_ref=w.p.copy(), v_ff=np.zeros((2, 2)), spray=np.zeros(2, bool)))
    used = b.capacity_j - w.battery_j
    P = [hover_power_w(b.airframe_mass_kg + m, b.rotor_disc_area_m2, b.power_efficiency,
                       b.avionics_power_w, b.air_density_kg_per_m3) for m in (20.0, 0.0)]
    assert used == pytest.approx(P, rel=1e-9)      # holding: V = 0 exactly
    assert used[0] > 2 * used[1]


def test_holding_at_a_base_swaps_the_battery_without_moving(rsc):
    base = [1600.0, 400.0]
    w, _ = _world(rsc, 1, [base])
    w.battery_j[:] = 0.5 * rsc.battery.capacity_j
    obs = w.step(_hold(base))
    assert obs.docked[0] == res.SWAPPING
    p = w.p.copy()
    states = []
    for _ in range(22):
        obs = w.step(_hold([1900.0, 1900.0]))       # setpoints ignored while swapping
        states.append(int(obs.docked[0]))
        if obs.docked[0] == res.SWAPPING:
            assert np.array_equal(w.p, p) and not w.v.any()
    assert states.count(res.SWAPPING) in (19, 20) and w.swaps[0] == 1
    assert w.battery_frac[0] > 0.95 and w.fs_level[0] == 0


def test_low_battery_rtl_flies_home_lands_and_is_down(rsc):
    home = [1000.0, 400.0]
    w, _ = _world(rsc, 1, [home])
    cap = rsc.battery.capacity_j
    w.battery_j[:] = 0.31 * cap
    trace = []
    for _ in range(200):
        obs = w.step(_hold([1500.0, 900.0]))
        trace.append(int(obs.docked[0]))
        if obs.docked[0] == res.DOWN:
            break
    assert res.FAILSAFE in trace and trace[-1] == res.DOWN and w.failsafes[0] == 1
    assert np.hypot(*(w.p[0] - home)) <= rsc.battery.rtl_acceptance_radius_m
    assert w.battery_j[0] > 0.0                     # landed, not run dry
    frac = w.battery_frac[0]
    for _ in range(5):                              # down: no drain, no motion
        w.step(_hold([0.0, 0.0]))
    assert w.battery_frac[0] == frac and not w.v.any()


def test_critical_battery_lands_where_it_is(rsc):
    w, _ = _world(rsc, 1, [[1000.0, 400.0]])
    w.battery_j[:] = 0.16 * rsc.battery.capacity_j
    w.fs_level[:] = 1                               # the low level already passed (warned)
    p_at = None
    for _ in range(60):
        obs = w.step(_hold([1900.0, 1900.0]))
        if obs.docked[0] == res.FAILSAFE and p_at is None:
            p_at = w.hold[0].copy()
            assert w.fs_action[0] == res.ACTION_LAND
        if obs.docked[0] == res.DOWN:
            break
    assert obs.docked[0] == res.DOWN and np.hypot(*(w.p[0] - p_at)) < 20.0


def test_battery_empty_without_failsafe_is_down(rsc):
    scn = _with(rsc, "battery", low_action="none", critical_action="none")
    w, _ = _world(scn, 1, [[1000.0, 400.0]])
    w.battery_j[:] = 0.02 * scn.battery.capacity_j
    for _ in range(30):
        obs = w.step(_hold([1900.0, 400.0]))
    assert obs.docked[0] == res.DOWN and w.battery_j[0] == 0.0 and w.failsafes[0] == 0
    assert w.fs_level[0] == 2


# -- whole missions ---------------------------------------------------------------------------
def test_resource_mission_totals_and_determinism(rsc):
    a = run_mission(rsc, "MSCIDC", seed=2, time_cap_s=600.0)
    b = run_mission(rsc, "MSCIDC", seed=2, time_cap_s=600.0)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    d = a.to_dict()
    assert len(d["vehicles"]) == 4
    assert d["lost_to_failsafe"] == sum(v["lost_to_failsafe"] for v in d["vehicles"])
    assert d["refills"] == sum(v["refills"] for v in d["vehicles"])
    # no policy: nobody goes to the base, every battery runs to the failsafe within 600 s
    assert a.lost_to_failsafe == 4 and a.swaps == 0


def test_mission_result_without_resources_keeps_its_dict(small):
    d = run_mission(small, "MSCIDC", [2, 2, 2], seed=1, time_cap_s=30.0).to_dict()
    assert "refills" not in d and "vehicles" not in d


# -- the wire ---------------------------------------------------------------------------------
def test_wire_rounds_tank_to_the_millilitre_and_battery_to_the_percent(rsc):
    assert wire_water_kg(np.array([1.23456, 20.0, 0.0004]))[0] == 1.235
    # 1000 mAh: 0.9995 consumed 0.5 mAh -> 0 whole mAh -> 1.0; 0.3054: 694.6 -> 694 -> 0.306
    assert list(wire_battery_frac(np.array([0.9995, 0.3054, 0.0]), 1000)) == [1.0, 0.306, 0.0]
    w, obs = _world(rsc, 1, [[1000.0, 1000.0]])
    w.water_kg[:] = 3.14159
    raw = w.step(_hold([1000.0, 1000.0]))
    with pytest.raises(ValueError, match="battery_capacity_mah"):
        wire_observation(raw)
    cap = rsc.battery.capacity_mah
    obs = wire_observation(raw, cap)
    assert obs.water_kg[0] == 3.142 and obs.docked.dtype == np.int8
    consumed = int(cap * (1.0 - w.battery_frac[0]))
    assert obs.battery_frac[0] == (cap - consumed) / cap
    assert abs(obs.battery_frac[0] - w.battery_frac[0]) <= 1.0 / cap


# -- the command line -------------------------------------------------------------------------
def test_swarmfire_run_prints_resource_totals(capsys):
    from mission.cli.main import main
    path = str(DATA / "resources_small.toml")
    assert main(["run", "--scenario", path, "--method", "MSCIDC", "--time-cap", "300"]) == 3
    out = capsys.readouterr().out
    assert "refills 0  swaps 0  lost to failsafe 4" in out and out.count(" down") == 4
    assert main(["run", "--scenario", path, "--time-cap", "30", "--json"]) == 3
    d = json.loads(capsys.readouterr().out)
    assert d["lost_to_failsafe"] == 0 and len(d["vehicles"]) == 4
    assert main(["run", "--scenario", str(DATA / "small.toml"), "--time-cap", "20"]) == 3
    assert "refills" not in capsys.readouterr().out


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_random_commands_keep_the_resource_invariants(seed):
    """Random held setpoints at the source, the base, the fire and elsewhere, random sprays: tank in
    [0, capacity], battery in [0, capacity] and only rising at a swap, docked in 0..4, DOWN
    final."""
    scn = load_scenario(DATA / "resources_small.toml")
    rng = np.random.default_rng(seed)
    spots = np.array([[400.0, 400.0], [1600.0, 400.0], [1060.0, 1200.0], [1000.0, 400.0]])
    p0 = spots[rng.integers(0, 4, 3)] + rng.normal(0.0, 5.0, (3, 2))
    worlds = [_world(scn, 3, p0, seed=seed)[0]]
    batt, water = rng.uniform(0.2, 1.0, 3) * scn.battery.capacity_j, rng.uniform(0.0, 20.0, 3)
    for w in worlds:
        w.battery_j[:], w.water_kg[:] = batt, water
    target = rng.integers(0, 4, 3)
    for _ in range(90):
        change = rng.random(3) < 0.08                  # targets held for ~12 s: holds happen
        target = np.where(change, rng.integers(0, 4, 3), target)
        cmd = Commands(p_ref=spots[target], v_ff=np.zeros((3, 2)), spray=rng.random(3) < 0.2)
        before = [(w.battery_j.copy(), w.swaps.copy(), w.docked.copy()) for w in worlds]
        for w in worlds:
            w.step(cmd)
        for w, (b0, s0, d0) in zip(worlds, before):
            assert np.all((0.0 <= w.water_kg) & (w.water_kg <= 20.0))
            assert np.all((0.0 <= w.battery_j) & (w.battery_j <= scn.battery.capacity_j))
            rose = w.battery_j > b0
            assert np.all(w.swaps[rose] > s0[rose])
            assert np.all(w.docked[d0 == res.DOWN] == res.DOWN)
            assert set(np.unique(w.docked)) <= {0, 1, 2, 3, 4}


def test_one_swap_per_visit():
    """A vehicle holding at a base is swapped once, not again and again while it hovers there on
    its fresh battery (which drains at once); it is swapped again after it has left the base."""
    from vehicle_sim.scenario.models import PhysicsParams
    from vehicle_sim.seam import Commands
    from vehicle_sim.world.core import World
    scn = load_scenario(DATA / "resources_small.toml")
    base = np.array([[1600.0, 400.0]])
    w = World(scn, PhysicsParams.from_scenario(scn), 1)
    w.reset(base, np.random.default_rng(0))
    w.battery_j[:] = 0.5 * scn.battery.capacity_j
    hold = Commands(p_ref=base.copy(), v_ff=np.zeros((1, 2)), spray=np.zeros(1, bool))
    for _ in range(100):                       # five swap times of 20 s
        w.step(hold)
    assert w.swaps.tolist() == [1] and w.docked.tolist() == [0]
    away = Commands(p_ref=base + [[200.0, 0.0]], v_ff=np.zeros((1, 2)), spray=np.zeros(1, bool))
    for _ in range(30):
        w.step(away)
    for _ in range(60):
        w.step(hold)
    assert w.swaps.tolist() == [2]


def _with_wind(scn):
    """The resource scenario on the wind-driven ellipse (wind_small.toml's [fire_model], [wind])."""
    import tomllib
    wind = tomllib.loads((DATA / "wind_small.toml").read_text())
    data = json.loads(json.dumps(scn.data))
    data["fire_model"], data["wind"] = wind["fire_model"], wind["wind"]
    return parse_scenario(data, "resources_wind.toml")


@pytest.mark.parametrize("method", ["resource_planners:Shuttle", "Levy-DFC"])
def test_resources_on_the_wind_driven_ellipse(rsc, method):
    """Both issue-14 halves at once (the resources' branch and the wind's in one step): the fire
    moves and rotates while tanks refill, the compiled loop equal to the per-tick World."""
    scn = _with_wind(rsc)
    a = run_mission(scn, method, seed=2, time_cap_s=400.0, record=True)
    b = run_mission(scn, method, seed=2, time_cap_s=400.0, record=True, engine="python")
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    centre = np.array(a.timeline["fire_centre_m"])
    assert np.ptp(centre[:, 0, 0]) + np.ptp(centre[:, 0, 1]) > 1.0        # the fire moves
    if "Shuttle" in method:
        assert a.refills > 0
    assert World(scn, PhysicsParams.from_scenario(scn), 1).fires.moving   # the wind's fire
