"""The resource policy (mission/planner/resources.py) and the planners' hooks on it: who leaves,
where to, when it is back, how the quenchers left re-divide the front, who is called in."""
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mission.planner.baselines import DFCPlanner
from mission.planner.common import APPROACH, QUENCH, SEARCH
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams
from mission.planner.resources import (AUTOPILOT, BATTERY, DOWN, ON_DUTY, WATER,
                                       ResourcePolicyParams, _PowerModel, energy_to, nearest_site,
                                       policy_command, policy_params, policy_params_from_scenario,
                                       policy_state, policy_update)
from mission.planner.sectors import sector_bounds_parametric
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario import ScenarioError, load_scenario
from vehicle_sim.seam import Observation

from conftest import DATA

SOURCES = np.array([[100.0, 100.0], [1900.0, 1900.0]])
BASES = np.array([[1000.0, 0.0]])


# the world's power model for realistic.toml's airframe: P grows with the payload
hover_power = _PowerModel(20.0, 1.47, 0.3, 0.65, 50.0, 1.225)


def params(**kw) -> ResourcePolicyParams:
    base = dict(dt=1.0, cruise_speed_mps=20.0, tank_capacity_kg=20.0, spray_rate_kg_per_s=1.85,
                sources=SOURCES, bases=BASES, battery_capacity_j=500.0 * 3600, failsafe_frac=0.15,
                battery_reserve_frac=0.05, call_in_below_frac=0.5, power_w=hover_power)
    base.update(kw)
    return ResourcePolicyParams(**base)


class ResourcePolicy:
    """The compiled policy's records, driven as the planners drive them (policy_update, then
    policy_command), with the seam's None fields filled as the planners fill them."""

    def __init__(self, rp: ResourcePolicyParams, n: int):
        self.pp, self.st, self.n = policy_params(rp), policy_state(n), n

    errand = property(lambda self: self.st.errand)
    target = property(lambda self: self.st.target)
    left = property(lambda self: self.st.left)

    def update(self, t, p, alive, water, frac, docked):
        n = self.n
        water = np.full(n, np.inf) if water is None else np.asarray(water, float)
        frac = np.ones(n) if frac is None else np.asarray(frac, float)
        docked = np.zeros(n, np.int8) if docked is None else np.asarray(docked, np.int8)
        before = self.errand.copy()
        back = np.empty(n, dtype=np.int64)
        nb = policy_update(self.st, self.pp, float(t), np.asarray(p, float),
                           np.asarray(alive, bool), water, frac, docked, back)
        left = np.flatnonzero((before == ON_DUTY) & (self.errand != ON_DUTY))
        return left, back[:nb]

    def command(self, cmd) -> None:
        policy_command(self.st, cmd.p_ref, cmd.v_ff, cmd.spray)


def update(pol, p, water=None, frac=None, docked=None, alive=None, t=0.0):
    n = p.shape[0]
    return pol.update(t, p, np.ones(n, bool) if alive is None else alive, water, frac, docked)


# -- who leaves, where to, when it is back ------------------------------------------------------
def test_empty_tank_goes_to_the_nearest_source_and_comes_back_after_the_refill():
    pol = ResourcePolicy(params(), 3)
    p = np.array([[300.0, 200.0], [1800.0, 1700.0], [900.0, 900.0]])
    left, back = update(pol, p, water=np.array([1.0, 10.0, 1.9]))
    assert left.tolist() == [0] and back.size == 0          # 1.0 < W_r dt = 1.85 <= 1.9
    assert pol.errand.tolist() == [WATER, ON_DUTY, ON_DUTY]
    assert pol.target[0].tolist() == [100.0, 100.0]
    from vehicle_sim.seam import Commands
    cmd = Commands(p_ref=p.copy(), v_ff=np.ones((3, 2)), spray=np.ones(3, bool))
    pol.command(cmd)
    assert cmd.p_ref[0].tolist() == [100.0, 100.0] and cmd.v_ff[0].tolist() == [0.0, 0.0]
    assert cmd.spray.tolist() == [False, True, True]
    # flying, then docked for the refill, then free: back on duty
    assert update(pol, p, water=np.array([1.0, 10, 10]))[1].size == 0
    assert update(pol, p, water=np.array([5.0, 10, 10]), docked=np.array([1, 0, 0]))[1].size == 0
    left, back = update(pol, p, water=np.array([20.0, 10, 10]), docked=np.array([0, 0, 0]))
    assert back.tolist() == [0] and pol.errand[0] == ON_DUTY and pol.left[0] == 1


def test_battery_threshold_is_failsafe_plus_reserve_plus_the_flight_to_the_base():
    prm = params()
    p = np.array([[1000.0, 1000.0]])                           # 1000 m from the base
    e_go = energy_to(1000.0, 12.0, policy_params(prm))
    assert e_go == pytest.approx(hover_power(20.0, 12.0) * 1000.0 / 20.0, rel=1e-12)
    need = prm.failsafe_frac + prm.battery_reserve_frac + e_go / prm.battery_capacity_j
    stay = ResourcePolicy(prm, 1)
    update(stay, p, water=np.array([12.0]), frac=np.array([need + 1e-6]))
    assert stay.errand[0] == ON_DUTY
    go = ResourcePolicy(prm, 1)
    update(go, p, water=np.array([12.0]), frac=np.array([need - 1e-6]))
    assert go.errand[0] == BATTERY and go.target[0].tolist() == [1000.0, 0.0]
    # back only after the swap (docked 2), not merely on arriving
    assert update(go, p, frac=np.array([need]), docked=np.array([0]))[1].size == 0
    update(go, p, frac=np.array([need]), docked=np.array([2]))
    assert update(go, p, frac=np.array([1.0]), docked=np.array([0]))[1].tolist() == [0]


def test_battery_preempts_a_water_errand():
    pol = ResourcePolicy(params(), 1)
    p = np.array([[1000.0, 1000.0]])
    update(pol, p, water=np.array([0.0]), frac=np.array([0.9]))
    assert pol.errand[0] == WATER
    update(pol, p, water=np.array([0.0]), frac=np.array([0.2]))
    assert pol.errand[0] == BATTERY and pol.target[0].tolist() == [1000.0, 0.0]


def test_failsafe_and_down():
    pol = ResourcePolicy(params(), 2)
    p = np.zeros((2, 2))
    update(pol, p, docked=np.array([3, 0]), alive=np.array([True, False]))
    assert pol.errand.tolist() == [AUTOPILOT, DOWN]
    _, back = update(pol, p, docked=np.array([0, 0]), alive=np.array([True, False]))
    assert back.tolist() == [0] and pol.errand.tolist() == [ON_DUTY, DOWN]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 2000), st.floats(0, 2000)), min_size=1, max_size=8),
       st.lists(st.tuples(st.floats(0, 2000), st.floats(0, 2000)), min_size=1, max_size=4))
def test_nearest_site_is_the_minimum(points, sites):
    p, s = np.array(points), np.array(sites)
    full = np.hypot(p[:, None, 0] - s[None, :, 0], p[:, None, 1] - s[None, :, 1])
    for k in range(len(p)):
        i, d = nearest_site(p[k, 0], p[k, 1], s)
        assert d == pytest.approx(full[k].min()) and full[k, i] == pytest.approx(d)
        assert i == int(np.argmin(full[k]))                 # the first of equal ones


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 20.0), st.floats(0.0, 2000.0), st.floats(0.0, 2000.0))
def test_leaves_for_the_base_exactly_below_the_threshold(frac, water, x, y):
    """Battery iff the charge would not bring it to the base, directly or (tank empty) after
    the refill with the tank full; else water iff the tank is empty."""
    prm = params()
    pol = ResourcePolicy(prm, 1)
    p = np.array([[x, y]])
    update(pol, p, water=np.array([water]), frac=np.array([frac]))
    e = lambda d, m: hover_power(20.0, m) * d / 20.0 / prm.battery_capacity_j     # noqa: E731
    base = prm.failsafe_frac + prm.battery_reserve_frac
    need = base + e(np.hypot(x - 1000.0, y), water)
    empty = water < prm.spray_rate_kg_per_s * prm.dt
    i, to_src = nearest_site(x, y, SOURCES)
    src = SOURCES[i]
    need_via = base + e(to_src, water) + e(np.hypot(src[0] - 1000.0, src[1]), 20.0)
    assert (pol.errand[0] == BATTERY) == (frac <= need or (empty and frac <= need_via))
    if pol.errand[0] != BATTERY:
        assert (pol.errand[0] == WATER) == empty


def test_a_refill_that_would_strand_the_uav_sends_it_to_the_base_first():
    """Enough charge to reach the base now, not after fetching 20 kg at the far source."""
    prm = params()
    p = np.array([[1900.0, 1800.0]])                    # 100 m from source 1, 2 km from the base
    e = lambda d, m: hover_power(20.0, m) * d / 20.0 / prm.battery_capacity_j     # noqa: E731
    base = prm.failsafe_frac + prm.battery_reserve_frac
    direct = base + e(np.hypot(900.0, 1800.0), 0.0)
    via = base + e(100.0, 0.0) + e(np.hypot(900.0, 1900.0), 20.0)
    frac = 0.5 * (direct + via)
    assert direct < frac < via
    pol = ResourcePolicy(prm, 1)
    update(pol, p, water=np.array([0.0]), frac=np.array([frac]))
    assert pol.errand[0] == BATTERY
    # ... and a UAV refilling is sent to the base when the water it takes on makes it too heavy
    pol = ResourcePolicy(prm, 1)
    at_src = np.array([[1900.0, 1900.0]])
    update(pol, at_src, water=np.array([0.0]), frac=np.array([0.9]))
    assert pol.errand[0] == WATER
    d = np.hypot(900.0, 1900.0)
    low = base + e(d, 10.0) - 1e-4                      # enough empty, not with 10 kg on board
    assert low > base + e(d, 0.0)
    update(pol, at_src, water=np.array([10.0]), frac=np.array([low]), docked=np.array([1]))
    assert pol.errand[0] == BATTERY


# -- the planners' hooks --------------------------------------------------------------------------
@dataclass(frozen=True)
class ResObs(Observation):                 # the seam fields the resources branch appends
    water_kg: np.ndarray | None = None
    battery_frac: np.ndarray | None = None
    docked: np.ndarray | None = None


def _planner_params(call_in=0.5):
    scn = load_scenario(DATA / "small.toml")
    prm = PlannerParams.from_scenario(scn)
    return replace(prm, resources=params(call_in_below_frac=call_in, bases=np.zeros((0, 2)),
                                         battery_capacity_j=np.inf, power_w=None))


def _obs_on_fire(prm, quenchers, n, water, centre=(600.0, 1400.0), a=60.0, b=40.0):
    """UAVs ``quenchers`` on fire 0's front (seeing it), the others far away."""
    p = np.tile([[1800.0, 200.0]], (n, 1)) + np.arange(n)[:, None]
    th = np.linspace(0, 2 * np.pi, len(quenchers), endpoint=False)
    p[quenchers] = np.stack([centre[0] + a * np.cos(th), centre[1] + b * np.sin(th)], 1)
    P = np.zeros((n, prm.n_fires))
    P[quenchers, 0] = 0.99
    nan2 = np.full((prm.n_fires, 2), np.nan)
    nan2[0] = centre
    fa, fb = np.full(prm.n_fires, np.nan), np.full(prm.n_fires, np.nan)
    fa[0], fb[0] = a, b
    return ResObs(t=100.0, p=p, v=np.zeros((n, 2)), T=np.zeros(n), dTdt=np.zeros(n), P=P,
                  fire_centre=nan2, fire_a=fa, fire_b=fb, alive=np.ones(n, bool),
                  water_kg=np.asarray(water, float))


def _quenchers(pl, j) -> list[int]:
    """Fire j's quenchers, in joining order."""
    return pl.F.quen[j, :pl.F.nq[j]].tolist()


def test_mscidc_redivides_the_sectors_and_calls_in_the_nearest_searching_swarm():
    prm = _planner_params(call_in=0.8)
    pl = MSCIDCPlanner(prm, [4, 2, 2], np.random.default_rng(1))
    full = np.full(8, 20.0)
    obs = _obs_on_fire(prm, [0, 1, 2, 3], 8, full)
    obs = replace(obs, p=np.vstack([obs.p[:4], [[900.0, 1400.0]] * 2, [[1900.0, 100.0]] * 2]))
    for _ in range(3):                                   # swarm 0 detects, approaches, quenches
        pl.step(obs)
    assert sorted(_quenchers(pl, 0)) == [0, 1, 2, 3]
    water = full.copy()
    water[1] = 0.0                                       # UAV 1's tank is empty
    cmd = pl.step(replace(obs, water_kg=water))
    assert pl.pol.errand[1] == WATER and not cmd.spray[1]
    assert cmd.p_ref[1].tolist() == [1900.0, 1900.0]    # the nearest source (1379 m vs 1430 m)
    q = np.array(_quenchers(pl, 0))
    assert sorted(q) == [0, 2, 3] and sorted(pl.V.sector[q].tolist()) == [0, 1, 2]
    assert np.array_equal(sector_bounds_parametric(3), 2 * np.pi * np.arange(4) / 3)
    # 3 on the front < 0.8 x 4 committed: the nearest searching swarm (swarm 1) is called in
    assert pl.F.fsw[0, :pl.F.nfs[0]].tolist() == [0, 1] and (pl.role[4:6] == APPROACH).all()
    assert (pl.role[6:] == SEARCH).all()
    # UAV 1 refilled: it approaches its swarm's fire again and takes a sector on the front
    pl.step(replace(obs, water_kg=full, docked=np.array([1, 0, 0, 0, 0, 0, 0, 0])))
    pl.step(replace(obs, water_kg=full, docked=np.zeros(8, int)))
    assert pl.pol.errand[1] == ON_DUTY and pl.role[1] in (APPROACH, QUENCH)
    pl.step(replace(obs, water_kg=full, docked=np.zeros(8, int)))
    assert 1 in _quenchers(pl, 0)


def test_dfc_formation_respaces_and_rejoins():
    prm = _planner_params()
    pl = DFCPlanner(prm, "Levy", 5, np.random.default_rng(1))
    full = np.full(5, 20.0)
    obs = _obs_on_fire(prm, [0, 1, 2], 5, full)
    for _ in range(3):
        pl.step(obs)
    assert sorted(_quenchers(pl, 0)) == [0, 1, 2]
    water = full.copy()
    water[2] = 0.5
    cmd = pl.step(replace(obs, water_kg=water))
    assert sorted(_quenchers(pl, 0)) == [0, 1] and not cmd.spray[2]
    assert cmd.p_ref[2].tolist() == [100.0, 100.0]
    pl.step(replace(obs, water_kg=full, docked=np.array([0, 0, 1, 0, 0])))
    pl.step(replace(obs, water_kg=full, docked=np.zeros(5, int)))
    assert pl.role[2] in (APPROACH, QUENCH) and pl.V.fire_of[2] == 0


def test_fire_found_out_by_a_returning_approacher():
    """Every quencher away when the fire went out: the first one back at the front finds it out."""
    prm = _planner_params()
    pl = DFCPlanner(prm, "Levy", 3, np.random.default_rng(1))
    obs = _obs_on_fire(prm, [0], 3, np.full(3, 20.0))
    for _ in range(3):
        pl.step(obs)
    assert _quenchers(pl, 0) == [0]
    pl.step(replace(obs, water_kg=np.array([0.0, 20, 20])))
    assert _quenchers(pl, 0) == [] and not pl.F.out[0]
    gone = replace(obs, P=np.zeros_like(obs.P), fire_centre=np.full_like(obs.fire_centre, np.nan),
                   fire_a=np.full(prm.n_fires, np.nan), fire_b=np.full(prm.n_fires, np.nan))
    pl.step(replace(gone, water_kg=np.full(3, 20.0), docked=np.array([1, 0, 0])))
    pl.step(replace(gone, water_kg=np.full(3, 20.0), docked=np.zeros(3, int)))   # back, on the front
    pl.step(replace(gone, water_kg=np.full(3, 20.0), docked=np.zeros(3, int)))
    assert pl.F.out[0] and pl.role[0] == SEARCH


def test_no_policy_without_the_table_and_clear_errors():
    scn = load_scenario(DATA / "small.toml")
    phys = PhysicsParams.from_scenario(scn)
    assert policy_params_from_scenario(scn, phys) is None
    assert PlannerParams.from_scenario(scn).resources is None
    bad = scn.with_overrides({"resource_policy": {"battery_reserve_frac": 0.1, "call_in_below_frac": 0.5}})
    with pytest.raises(ScenarioError, match=r"needs a \[water\] or \[battery\]"):
        policy_params_from_scenario(bad, phys)
    bad = scn.with_overrides({"resource_policy": {"battery_reserve_frac": 2.0, "call_in_below_frac": 0.5},
                              "water": {"tank_capacity_kg": 20.0, "hold_speed_mps": 0.5,
                                        "sources": [{"x_m": 1.0, "y_m": 2.0, "radius_m": 30.0,
                                                     "refill_rate_kg_per_s": 2.0}]}})
    with pytest.raises(ScenarioError, match="battery_reserve_frac"):
        policy_params_from_scenario(bad, phys)
    ok = bad.with_overrides({"resource_policy": {"battery_reserve_frac": 0.1}})
    rp = policy_params_from_scenario(ok, phys)
    assert rp.water_limited and not rp.battery_limited
    assert rp.spray_rate_kg_per_s == pytest.approx(phys.quench_rate_m2ps * phys.critical_flow_rate)
