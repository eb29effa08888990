"""Issue 12's reading flags: the first reading stays runnable byte for byte, and the second reading's
pieces have the properties their paper sentences give them (docs/parameters.md, "Readings")."""
import hashlib
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.lab.ablation import ISSUE12_VARIANTS, first_reading_path, parse_variant
from mission.planner.search import cone_half_angle, search_angle, search_waypoint
from mission.planner.swarm import FILL, keep_in_projected_boundary
from mission.planner.walks import brownian_leg, levy_leg
from mission.link.runner import REPULSION_KEYS, run_mission
from vehicle_sim.world.fire import FireField
from vehicle_sim.scenario import ScenarioError, load_scenario

from conftest import DATA

T3 = [3, 2, 2, 2, 2, 2, 2]


@pytest.fixture(scope="module")
def first():
    return load_scenario(first_reading_path())


@pytest.mark.parametrize("method,seed", [("MSCIDC", 1), ("MSCIDC", 2), ("OMS-DFC", 1),
                                         ("Levy-DFC", 1), ("Normal-DFC", 2), ("Uniform-DFC", 1)])
def test_first_reading_flies_the_first_readings_missions_byte_for_byte(first, method, seed):
    """tests/data/first_reading_missions.json was written by main before issue 12 (commit 56adc40,
    paper.toml as it then was): the whole mission record, timeline included, hashes the same.
    The MSCIDC entries were re-written by the repulsion fix of issue 22 (one repulsion per leg,
    docs/results.md), which changes MSCIDC's missions in every reading; the baselines' are
    main's of before issue 12."""
    expected = json.loads((DATA / "first_reading_missions.json").read_text())[f"{method}/{seed}"]
    r = run_mission(first, method, T3 if method == "MSCIDC" else None, seed, record=True,
                    record_every_s=60.0)
    d = r.to_dict()
    assert d.pop("dfc_buffer_s", 0.0) == 0.0         # a field added since (DFC rule 2), 0 here
    for k in REPULSION_KEYS:                        # MSCIDC's repulsion counts (issue 22)
        d.pop(k, None)
    assert hashlib.sha256(json.dumps(d).encode()).hexdigest() == expected["sha256"]
    assert r.fer == expected["fer"]


def test_paper_scenario_is_the_second_reading(paper, first):
    def flags(s):
        return (s.data["search"]["k_phi_rad"], s.data["search"]["brownian_leg"],
                s.data["quench"]["model"], s.data["swarm"]["member_waypoints"])
    assert flags(paper) == (math.pi, "abs", "paper", "leader")
    assert flags(first) == (2 * math.pi, "signed", "coupled", "swarm")
    # apart from the four flags (and the name), the two readings are the same scenario
    second_as_first = paper.with_overrides(ISSUE12_VARIANTS["second reading"])
    first_as_second = first.with_overrides(ISSUE12_VARIANTS["second reading"])
    strip = lambda d: {k: v for k, v in d.items() if k != "scenario"}     # noqa: E731
    assert strip(first_as_second.data) == strip(second_as_first.data)


@pytest.mark.parametrize("table,key,bad,match", [
    ("quench", "model", "spread", r"\[quench\] model: expected one of 'paper', 'coupled'"),
    ("search", "brownian_leg", 1.0, r"\[search\] brownian_leg: expected one of 'abs', 'signed'"),
    ("swarm", "member_waypoints", "free", r"\[swarm\] member_waypoints: expected one of"),
])
def test_bad_reading_flag_is_named(small, table, key, bad, match):
    from mission.planner.params import PlannerParams
    from vehicle_sim.scenario.models import PhysicsParams
    scn = small.with_overrides({table: {key: bad}})
    with pytest.raises(ScenarioError, match=match):
        PlannerParams.from_scenario(scn, PhysicsParams.from_scenario(scn))


def test_ablation_variant_parsing():
    assert parse_variant("cone=search.k_phi_rad=3.14;quench.model=paper") == (
        "cone", {"search": {"k_phi_rad": 3.14}, "quench": {"model": "paper"}})
    assert parse_variant("n=merging.delta_s=4") == ("n", {"merging": {"delta_s": 4}})
    with pytest.raises(ValueError, match="--variant"):
        parse_variant("no-overrides")


# -- item 1: the cone of eq 16 ---------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(T_s=st.floats(0.0, 2000.0), phi=st.floats(-10.0, 10.0), seed=st.integers(0, 2**32 - 1),
       k_e=st.floats(-1.0, -1e-4))
def test_cone_bounds_every_heading_and_no_waypoint_lies_behind_k_star(T_s, phi, seed, k_e):
    """Eq 15 draws within phi0 of phi; with K_phi = pi, phi0 <= pi/2, so every eq 17 waypoint
    (a non-negative leg) has a non-negative component along k*'s heading: none lies behind it."""
    rng = np.random.default_rng(seed)
    phi0 = cone_half_angle(T_s, math.pi, k_e)
    assert 0.0 <= phi0 <= math.pi / 2 + 1e-15
    psi = np.array([search_angle(rng, phi, phi0) for _ in range(64)])
    assert np.all(np.abs(psi - phi) <= phi0 + 1e-12)
    legs = [levy_leg(rng, 2.0, 20.0) for _ in range(32)] + \
        [brownian_leg(rng, True) for _ in range(32)]
    k_star = np.array([5e5, 5e5])
    for leg, angle in zip(legs, psi):        # an area large enough that nothing is folded back
        wp = np.array(search_waypoint(5e5, 5e5, 500.0, leg, angle, 1e6, 1e6))
        along = (wp - k_star) @ np.array([math.cos(phi), math.sin(phi)])
        assert along >= -1e-9 * 500.0 * leg


# -- item 2: half-normal legs ----------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), size=st.integers(1, 50))
def test_half_normal_legs_are_lengths_and_draw_as_the_signed_ones(seed, size):
    ra, rs = np.random.default_rng(seed), np.random.default_rng(seed)
    a = np.array([brownian_leg(ra, True) for _ in range(size)])
    s = np.array([brownian_leg(rs, False) for _ in range(size)])
    assert np.all(a >= 0.0) and np.array_equal(a, np.abs(s))     # one draw per leg either way
    assert a.tolist() == np.abs(np.random.default_rng(seed).standard_normal(size)).tolist()


# -- item 3: the quench model of eqs 12-13 --------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(a=st.floats(10.0, 150.0), ratio=st.floats(0.3, 1.0), n=st.integers(1, 6),
       r_q=st.floats(50.0, 200.0), spray_after=st.integers(0, 50))
def test_paper_quench_never_grows_a_sprayed_fire_and_meets_eq_13(a, ratio, n, r_q, spray_after):
    """In the "paper" model a fire grows until it is sprayed, never while sprayed, and N UAVs put
    out area A_f in A_f / (N r_q) (eq 13) to within one step (at most ~1400 steps of 0.5 s)."""
    dt, R = 0.5, 0.0711
    f = FireField(np.zeros((1, 2)), np.array([a]), np.array([a * ratio]), R,
                  spread_under_spray=False)
    for k in range(spray_after):
        before = f.area[0]
        f.step(dt, np.zeros(1), (k + 1) * dt)
        assert f.area[0] > before                                  # unsprayed: it spreads
    A_f, t0, k = f.area[0], spray_after * dt, spray_after
    while f.burning[0]:
        before = f.area[0]
        k += 1
        f.step(dt, np.array([n * r_q]), k * dt)
        assert f.area[0] <= before                                 # sprayed: never grows
        assert k < 10**6
    assert f.out_time[0] - t0 == pytest.approx(A_f / (n * r_q), abs=dt + 1e-9)
    assert f.peak_area[0] == pytest.approx(A_f)                    # burnt area: as sprayed


def test_coupled_quench_keeps_spreading_under_the_spray():
    f = FireField(np.zeros((1, 2)), np.array([100.0]), np.array([100.0]), 0.0711,
                  spread_under_spray=True)
    g = FireField(np.zeros((1, 2)), np.array([100.0]), np.array([100.0]), 0.0711)
    for k in range(100):
        f.step(0.1, np.array([10.0]), (k + 1) * 0.1)      # 10 m^2/s < the growth of 2 pi R r
        g.step(0.1, np.array([10.0]), (k + 1) * 0.1)
    assert f.area[0] > np.pi * 100.0 ** 2 > g.area[0]


def test_the_quench_model_changes_the_world_only_under_the_spray(small):
    """The two quench models fly the same mission bit for bit until the first spray; then the
    "coupled" fires (growing under the spray) burn at least as much as the "paper" ones on
    that tick, and the missions part."""
    from mission.link.runner import MissionSetup
    from vehicle_sim.world.core import World
    worlds = []
    for model in ("paper", "coupled"):
        scn = small.with_overrides({"quench": {"model": model}})
        setup = MissionSetup.build(scn, "OMS-DFC", None, 2)
        planner, p0, rng = setup.start()
        w = World(scn, setup.physics, p0.shape[0])
        worlds.append((planner, w, w.reset(p0, rng)))
    for _ in range(300):
        stepped = []
        for planner, w, obs in worlds:
            stepped.append((planner, w, w.step(planner.step(obs))))
        worlds = stepped
        (_, wp, op), (_, wc, oc) = worlds
        if wp.spraying.any():
            assert np.all(wc.fires.peak_area >= wp.fires.peak_area)
            break
        assert np.array_equal(op.p, oc.p) and np.array_equal(wp.fires.a, wc.fires.a)
    else:
        pytest.fail("nobody sprayed in 300 s")
    for _ in range(60):
        worlds = [(pl, w, w.step(pl.step(obs))) for pl, w, obs in worlds]
    assert not np.array_equal(worlds[0][1].fires.a, worlds[1][1].fires.a)


# -- item 6: members free inside the swarm ---------------------------------------------------------
coord = st.floats(-3000.0, 3000.0)


@settings(max_examples=300, deadline=None)
@given(w=st.tuples(coord, coord), others=st.lists(st.tuples(coord, coord), max_size=6),
       r_s=st.floats(50.0, 1000.0))
def test_per_member_waypoint_lies_inside_the_projected_swarm_boundary(w, others, r_s):
    o = np.array(others, dtype=float).reshape(-1, 2)
    wp = np.vstack([np.full((1, 2), np.nan), o])          # member 0 replans, the others fly
    live = np.arange(wp.shape[0], dtype=np.int64)
    out = np.array(keep_in_projected_boundary(0, w[0], w[1], live, wp.shape[0], wp, r_s))
    if not len(others):
        assert np.array_equal(out, np.array(w))                  # a swarm of one is free
        return
    centre = np.vstack([o, out[None, :]]).mean(axis=0)             # eq 3 on the destinations
    assert math.dist(out, centre) <= FILL * r_s * (1 + 1e-9) + 1e-6
    # a waypoint already inside is left alone; one outside moves along the same direction
    m = o.mean(axis=0)
    if math.dist(w, m) * len(others) / (len(others) + 1) <= FILL * r_s * (1 - 1e-9):
        assert np.allclose(out, w)
    else:
        u, v = np.subtract(w, m), out - m
        assert abs(u[0] * v[1] - u[1] * v[0]) <= 1e-6 * (np.hypot(*u) * np.hypot(*v) + 1.0)


def test_per_member_swarm_replans_member_by_member(small):
    """Per-member waypoints: on a tick where one member reaches its waypoint, only it replans."""
    from mission.planner.mscidc import MSCIDCPlanner
    from mission.link.runner import MissionSetup
    from vehicle_sim.seam import wire_commands, wire_observation
    from vehicle_sim.world.core import World
    small = small.with_overrides(ISSUE12_VARIANTS["6 per-member waypoints"])
    setup = MissionSetup.build(small, "MSCIDC", [3, 3], 8)
    planner, p0, rng = setup.start()
    assert isinstance(planner, MSCIDCPlanner)
    world = World(small, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    lone = 0
    for _ in range(600):
        V, S = planner.V, planner.S
        before = V.wp.copy()
        cmd = wire_commands(planner.step(obs))
        searching = S.fire[S.of] < 0
        changed = np.any(before != V.wp, axis=1) & searching & np.isfinite(before[:, 0])
        for m in _members(planner):
            c = changed[m]
            if 0 < c.sum() < m.size:
                lone += 1
        obs = wire_observation(world.step(cmd))
    assert lone > 10


# -- item 6, second candidate: the swarm flies k*'s leg, its members free around it ---------------
LEADER = {"swarm": {"member_waypoints": "leader"}}


def _members(planner) -> list[np.ndarray]:
    """Each swarm's members (a contiguous block of vehicles, ``Swarms.bounds``)."""
    b = planner.S.bounds
    return [np.arange(b[i], b[i + 1]) for i in range(b.size - 1)]


def _fly_leader(scn, splits, seed, ticks):
    """Fly the planner with member_waypoints = "leader"; yield (obs before, planner,
    waypoints before, destinations before) after each planner tick."""
    from mission.link.runner import MissionSetup
    from vehicle_sim.seam import wire_commands, wire_observation
    from vehicle_sim.world.core import World
    setup = MissionSetup.build(scn.with_overrides(LEADER), "MSCIDC", splits, seed)
    planner, p0, rng = setup.start()
    world = World(setup.scenario, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    for _ in range(ticks):
        before, dest = planner.V.wp.copy(), planner.S.dest.copy()
        cmd = wire_commands(planner.step(obs))
        yield obs, planner, before, dest
        if world.all_out:
            return
        obs = wire_observation(world.step(cmd))


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), splits=st.sampled_from([[3, 3], [2, 2, 2], [6]]))
def test_leader_member_waypoints_stay_within_the_boundary_of_the_swarm_destination(small, seed,
                                                                                   splits):
    """Every searching member's waypoint lies within 0.9 r_s of its swarm's destination (k*'s
    waypoint at the last swarm replan), and the leader's waypoint is that destination."""
    checked = 0
    for _, pl, _, _ in _fly_leader(small, splits, seed, 500):
        r_s = pl.prm.swarm_radius_m
        V, S = pl.V, pl.S
        for i, m in enumerate(_members(pl)):
            if S.fire[i] >= 0:
                continue
            live = m[V.alive[m]]
            assert np.array_equal(V.wp[S.leader[i]], S.dest[i])
            d = np.hypot(*(V.wp[live] - S.dest[i]).T)
            assert np.all(d <= FILL * r_s * (1 + 1e-12)), d
            checked += live.size
    assert checked > 0


def test_leader_members_replan_individually_and_the_leader_replans_the_swarm(small):
    """Between swarm replans, exactly the members that reached their own waypoint draw a new one
    (the others keep theirs, the destination stays); the swarm replans when the leader arrives."""
    lone = swarm_replans = 0
    for obs, pl, before, dest in _fly_leader(small, [3, 3], 8, 1500):
        tol = pl.prm.waypoint_tolerance_m
        reached = ~(np.hypot(*(obs.p - before).T) >= tol)
        V, S = pl.V, pl.S
        changed = np.any(before != V.wp, axis=1)
        for i, m in enumerate(_members(pl)):
            if S.fire[i] >= 0 or not np.isfinite(before[m, 0]).all():
                continue
            if not np.array_equal(dest[i], S.dest[i]):          # a swarm replan
                swarm_replans += 1
                continue
            assert not reached[S.leader[i]]                     # the leader has not arrived
            assert np.array_equal(changed[m], reached[m])       # only the arrivals replan
            if 0 < changed[m].sum() < m.size:
                lone += 1
    assert lone > 10 and swarm_replans > 2
