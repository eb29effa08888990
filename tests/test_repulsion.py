"""MSCIDC's global regulative repulsion (issue 22): one exploration leg away from the fire.

"The repelled swarm uses cooperative information-driven exploration in the direction opposite to
the maximum information direction" (Sec. III-B) and "only after reaching the current waypoint, a
new waypoint is generated" (Sec. III-A): the heading is taken once, when the repulsion begins, and
flown as a leg to its waypoint; a new repulsion only after that waypoint is reached.

The property test flies the planner against a synthetic world: one circular fire that
swarm 0 mitigates, swarm 1 arriving in the repulsion band, the sensors of vehicle_sim.world.sensors
on the exact front distance (no noise) and the vehicles on the kinematic model of eqs 5-7
(vehicle_sim.world.kinematics).  The area is made large enough that no leg meets its edge (a leg
reflected at the boundary may come back: ``swarm.reflect``)."""
import dataclasses

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from mission.link.runner import MissionSetup, run_mission
from mission.planner.common import fire_update, seen
from mission.planner.merging import join
from mission.planner.mscidc import MSCIDCPlanner
from mission.planner.params import PlannerParams
from mission.planner.search import cone_half_angle
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.seam import Observation, wire_commands, wire_observation
from vehicle_sim.world.core import World
from vehicle_sim.world import kinematics, sensors

excess_temperature = np.vectorize(sensors.excess_temperature)        # the world's, per element
detection_probability = np.vectorize(sensors.detection_probability)

SIZE = 200_000.0                       # the synthetic area, m (no leg reaches its edge)
C = np.array([SIZE / 2, SIZE / 2])     # the fire's centre
R = 150.0                              # its radius, m
SPLIT = [3, 3]                         # swarm 0 mitigates, swarm 1 is repelled
SWARMS = {"small": [2, 2, 2], "small-leader": [2, 2, 2], "paper": None}


def _setup(paper, seed):
    phys = PhysicsParams.from_scenario(paper)
    prm = dataclasses.replace(PlannerParams.from_scenario(paper, phys), width_m=SIZE,
                              height_m=SIZE)
    pl = MSCIDCPlanner(prm, SPLIT, np.random.default_rng(seed))
    return phys, prm, pl


def _observe(t, p, v, phys, n_f):
    """The sensors on the exact distance to the circular front (noise-free)."""
    off = p - C
    r = np.hypot(off[:, 0], off[:, 1])
    d = r - R
    T = excess_temperature(d, phys.front_excess_temperature_k, phys.temperature_decay_length_m)
    radial = np.einsum("ij,ij->i", v, off / r[:, None])          # outward speed
    dTdt = np.where(d > 0, -T / phys.temperature_decay_length_m * radial, 0.0)
    P = np.zeros((p.shape[0], n_f))
    P[:, 0] = detection_probability(d, phys.sigma_m, phys.sensing_radius_m)
    fc = np.full((n_f, 2), np.nan)
    fa, fb = np.full(n_f, np.nan), np.full(n_f, np.nan)
    fc[0], fa[0], fb[0] = C, R, R
    return Observation(t=t, p=p.copy(), v=v.copy(), T=T, dTdt=dTdt, P=P, fire_centre=fc,
                       fire_a=fa, fire_b=fb, alive=np.ones(p.shape[0], dtype=bool))


def _fly(phys, cmd, p, v):
    """One planner period of eqs 5-7, as the world integrates it (physics steps, p_ref held)."""
    decay, gain = kinematics.zoh_gains(phys.lam, phys.physics_dt_s)
    p, v = p.copy(), v.copy()
    for _ in range(phys.substeps):
        for i in range(p.shape[0]):
            v_r = kinematics.reference_velocity(*p[i], *cmd.p_ref[i], *cmd.v_ff[i],
                                                phys.cruise_speed_mps, phys.tau_m,
                                                phys.max_speed_mps)
            p[i, 0], p[i, 1], v[i, 0], v[i, 1] = kinematics.first_order_step(
                *p[i], *v[i], *v_r, phys.physics_dt_s, decay, gain)
    return p, v


@pytest.fixture(scope="module")
def paper_scn():
    from vehicle_sim.scenario import load_scenario
    return load_scenario()


@settings(max_examples=12, derandomize=True)
@example(seed=449, dist=373.0, bearing=0.0, approach=1.0, spread=0.0)   # 5.0 m turn-around
@given(seed=st.integers(0, 2**31 - 1), dist=st.floats(120.0, 540.0),
       bearing=st.floats(-np.pi, np.pi), approach=st.floats(-1.0, 1.0),
       spread=st.floats(0.0, 1.0))
def test_a_repelled_swarm_flies_one_leg_away_from_the_fire(paper_scn, seed, dist, bearing,
                                                            approach, spread):
    """Swarm 1 arrives at ``dist`` m from the front of a fire swarm 0 mitigates (inside the band
    gamma0 < P < gamma, 64-559 m), flying at cruise speed at an angle to the bearing of the fire
    within which every search angle of the repulsion cone (eq 15, phi0 of eq 16 at the swarm's
    T_s) points away from the fire: then the repulsion begins once, its heading and destination
    do not change until the leader reaches that destination, the leader's distance to the fire
    does not fall over the leg (but for its turn-around: at most its speed toward the fire / lambda, eq 5), and no member's falls
    by more than the local attraction's 0.9 r_s below the leader's at the start."""
    phys, prm, pl = _setup(paper_scn, seed)
    n_f = prm.n_fires
    # swarm 0 sits on the fire, mitigating it (approachers that see it: P > gamma)
    to_fire = np.array([np.cos(bearing), np.sin(bearing)])       # from swarm 1 to the fire
    p = np.empty((6, 2))
    p[:3] = C + np.array([[R, 0.0], [0.0, R], [-R, 0.0]])
    centre1 = C - to_fire * (R + dist)
    side = np.array([-to_fire[1], to_fire[0]])
    p[3:] = centre1 + np.outer([-1.0, 0.0, 1.0], side) * 100.0 * spread
    obs = _observe(0.0, p, np.zeros_like(p), phys, n_f)
    S, V, F = pl.S, pl.V, pl.F
    join(0, 0, 0.0, F.nfs, F.fsw, F.detected_at, S.fire, S.repel_phi, S.bounds, V.role, V.fire_of)
    o = seen(obs)
    fire_update(0, (F.centre, F.a, F.b, F.theta), (o.fire_centre, o.fire_a, o.fire_b, o.fire_theta))
    T_s = float(obs.T[3:].max())
    phi0 = cone_half_angle(T_s, prm.k_phi, prm.k_e)
    limit = np.pi / 2 - phi0 - 0.05                  # every cone angle > 90 deg from the fire
    assume(limit > 0.0)
    alpha = approach * limit
    heading = bearing + alpha
    v = np.zeros_like(p)
    v[3:] = phys.cruise_speed_mps * np.array([np.cos(heading), np.sin(heading)])
    obs = _observe(0.0, p, v, phys, n_f)
    assert prm.gamma0 < obs.P[3:, 0].max() < prm.gamma               # in the band
    cmd = pl.step(obs)
    assert pl.S.repel_n[1, 0] == 1 and np.isfinite(pl.S.repel_phi[1])     # the repulsion begins
    phi, dest, lead = pl.S.repel_phi[1], pl.S.dest[1].copy(), pl.S.leader[1]
    d0 = float(np.hypot(*(p[lead] - C)))
    # the turn-around: under eq 5 (first-order velocity, pole lambda) a velocity v_r0 toward the
    # fire decays with the reference pointing away, so it carries the leader at most v_r0 / lambda
    # nearer (10 m at cruise head-on); 1 m more for the path's curvature around the centre
    toward = (C - p[lead]) / d0
    turn_m = max(float(v[lead] @ toward), 0.0) / phys.lam + 1.0
    lowest_leader, lowest_member = d0, d0
    for tick in range(1, 2000):
        p, v = _fly(phys, cmd, p, v)
        obs = _observe(float(tick), p, v, phys, n_f)
        cmd = pl.step(obs)
        if np.isnan(pl.S.repel_phi[1]) or pl.S.repel_n[1, 0] > 1:
            break
        assert pl.S.repel_phi[1] == phi and np.array_equal(pl.S.dest[1], dest)   # one leg
        r = np.hypot(*(p[3:] - C).T)
        lowest_leader = min(lowest_leader, float(np.hypot(*(p[lead] - C))))
        lowest_member = min(lowest_member, float(r.min()))
    else:
        pytest.fail("the repulsion leg did not end in 2000 s")
    # the leg ended at its waypoint: counted as flown, the leader there; a second repulsion can
    # only have begun at that end (a short leg whose end is still in the band: the rule allows it)
    assert pl.S.repel_n[1, 1] == 1 and pl.S.repel_n[1, 0] in (1, 2)
    assert np.hypot(*(p[lead] - dest)) < prm.waypoint_tolerance_m
    assert lowest_leader >= d0 - turn_m
    assert lowest_member >= d0 - 0.9 * prm.swarm_radius_m


def _members(pl) -> list[np.ndarray]:
    b = pl.S.bounds
    return [np.arange(b[i], b[i + 1]) for i in range(b.size - 1)]


def _mission(scn, seed, swarms=None):
    """The planner flown tick by tick on the numba world: yield (planner, obs) after each
    planner step."""
    setup = MissionSetup.build(scn, "MSCIDC", swarms, seed)
    pl, p0, rng = setup.start()
    world = World(scn, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    for _ in range(int(setup.physics.time_cap_s)):
        if world.all_out:
            return
        phi_before, n_before = pl.S.repel_phi.copy(), pl.S.repel_n.copy()
        cmd = pl.step(obs)
        yield pl, obs, phi_before, n_before
        obs = wire_observation(world.step(wire_commands(cmd)))


def _destination(pl, i):
    """The waypoints that make a swarm's leg: "leader": the swarm's destination (the leader's
    waypoint at the swarm replan); "swarm" (small.toml's first reading): every member's."""
    return pl.S.dest[i].copy() if pl.prm.member_waypoints == "leader" else pl.V.wp[_members(pl)[i]].copy()


def _at_destination(pl, i, lead, dest, p):
    tol = pl.prm.waypoint_tolerance_m
    if pl.prm.member_waypoints == "leader":
        return np.hypot(*(p[lead] - dest)) < tol
    gap = p[_members(pl)[i]] - dest
    return bool((np.hypot(gap[:, 0], gap[:, 1]) < tol).any())


@pytest.mark.parametrize("scenario,seed", [("small", 3), ("small-leader", 3),
                                           pytest.param("small", 6, marks=pytest.mark.slow),
                                           pytest.param("paper", 1, marks=pytest.mark.slow)])
def test_no_repulsion_re_triggers_within_a_leg(request, scenario, seed):
    """Whole missions (small.toml's with its first reading ("swarm") and
    with "leader", and one of the paper's in the slow slice): a swarm begins a repulsion only
    when it flies none, or in the tick its repulsion leg reached its waypoint; while a leg lasts,
    its heading and the swarm's destination stay; every leg that ends at its waypoint ends there
    (the leader, or under "swarm" a member, within the waypoint tolerance of it)."""
    scn = request.getfixturevalue("paper_scn" if scenario == "paper" else "small")
    if scenario == "small-leader":
        scn = scn.with_overrides({"swarm": {"member_waypoints": "leader"}})
    begun = 0
    legs = {}
    for pl, obs, phi_before, n_before in _mission(scn, seed, SWARMS[scenario]):
        for i in range(len(_members(pl))):
            new = pl.S.repel_n[i, 0] - n_before[i, 0]
            reached = pl.S.repel_n[i, 1] - n_before[i, 1]
            assert new in (0, 1) and reached in (0, 1)
            if reached:
                lead, dest = legs.pop(i)
                assert _at_destination(pl, i, lead, dest, obs.p), "leg ended short of its waypoint"
            if new:
                assert np.isnan(phi_before[i]) or reached, "re-triggered within a leg"
                legs[i] = (pl.S.leader[i], _destination(pl, i))
                begun += 1
            elif np.isfinite(pl.S.repel_phi[i]):
                assert pl.S.repel_phi[i] == phi_before[i]
                assert np.array_equal(_destination(pl, i), legs[i][1])
            elif i in legs:
                assert pl.S.fire[i] >= 0        # a leg ends at its waypoint or on a fire
                legs.pop(i)
    assert begun >= 2                  # these missions do repel


def test_repulsion_counts_reach_the_mission_result(small):
    """The counts in the result, equal on the compiled loop and the per-tick loop; none for a
    baseline."""
    a = run_mission(small, "MSCIDC", [2, 2, 2], 6)
    b = run_mission(small, "MSCIDC", [2, 2, 2], 6, engine="python")
    assert (a.repulsions, a.repulsion_legs, a.repulsion_time_s) == \
        (b.repulsions, b.repulsion_legs, b.repulsion_time_s)
    assert a.repulsions >= a.repulsion_legs >= 1 and a.repulsion_time_s > 0
    assert "repulsions" in a.to_dict()
    base = run_mission(small, "Levy-DFC", None, 1, time_cap_s=60.0)
    assert base.repulsions is None and "repulsions" not in base.to_dict()


def test_runs_csv_counts_repulsions_and_old_files_still_read(small, tmp_path):
    """runs.csv gains the three repulsion columns at the end (MSCIDC's counts; empty for a
    baseline) and the summary their means; a runs file of before (the archived default, no
    resource or repulsion columns) still reads and summarises, with no repulsion means."""
    from pathlib import Path

    from mission.lab.experiment import (CSV_FIELDS, REPULSION_FIELDS, read_runs, run_experiment,
                                        summarise)
    summary = run_experiment(tmp_path, runs=1, seed=6, scenario_path=str(small.path), workers=1,
                             progress=False, methods=["MSCIDC", "Levy-DFC"])
    rows = read_runs(tmp_path / "runs.csv")
    assert list(rows[0]) == CSV_FIELDS and CSV_FIELDS[-3:] == REPULSION_FIELDS
    ms = [r for r in rows if r["method"] == "MSCIDC" and r["swarm_sizes"] == "2-2-2"]
    direct = run_mission(small, "MSCIDC", [2, 2, 2], int(ms[0]["seed"]))
    assert ms[0]["repulsions"] == repr(direct.repulsions)
    assert ms[0]["repulsion_time_s"] == repr(direct.repulsion_time_s)
    assert all(r["repulsions"] == "" for r in rows if r["method"] == "Levy-DFC")
    assert summary["table3"]["MSCIDC"]["repulsion"]["repulsions"] == direct.repulsions
    assert summary["table3"]["Levy-DFC"]["repulsion"]["repulsions"] is None
    old = Path(__file__).parents[1] / "docs" / "data" / "leader-100-runs.csv"
    old_rows = read_runs(old)
    assert "repulsions" not in old_rows[0] and len(old_rows) == 800
    from vehicle_sim.scenario import load_scenario
    cell = summarise(old_rows, load_scenario())["table3"]["MSCIDC"]
    assert cell["completed"] == 100 and cell["repulsion"]["repulsions"] is None


def test_swarmfire_run_shows_the_repulsions(small, capsys):
    from mission.cli.main import main
    main(["run", "--scenario", str(small.path), "--swarms", "2,2,2", "--seed", "6"])
    direct = run_mission(small, "MSCIDC", [2, 2, 2], 6)
    out = capsys.readouterr().out
    assert (f"repulsions      {direct.repulsions} begun, {direct.repulsion_legs} legs flown to "
            f"their waypoint") in out
    main(["run", "--scenario", str(small.path), "--swarms", "2,2,2", "--seed", "6", "--json"])
    assert f'"repulsions": {direct.repulsions}' in capsys.readouterr().out
