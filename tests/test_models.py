"""Physical models: eqs 1-2 (spread), 5-7 (UAV), 8 (detection), 9-13 (quench)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vehicle_sim.world import fire, kinematics, sensors
from vehicle_sim.world.fire import FireField, spray_coverage
from vehicle_sim.scenario.models import PhysicsParams


def reference_velocity(p, ref, v_ff, V0, tau, v_max=math.inf):
    """Eqs 6-7 (kinematics.reference_velocity) for each row of arrays."""
    return np.array([kinematics.reference_velocity(p[i, 0], p[i, 1], ref[i, 0], ref[i, 1],
                                                   v_ff[i, 0], v_ff[i, 1], V0, tau, v_max)
                     for i in range(p.shape[0])])


def first_order_step(p, v, v_r, lam, dt):
    """Eq 5's exact step (kinematics.first_order_step) for each row of arrays."""
    decay, gain = kinematics.zoh_gains(lam, dt)
    out = np.array([kinematics.first_order_step(p[i, 0], p[i, 1], v[i, 0], v[i, 1], v_r[i, 0],
                                                v_r[i, 1], dt, decay, gain)
                    for i in range(p.shape[0])])
    return out[:, :2], out[:, 2:]


def test_spread_rate_pine_forest_hand_computed():
    # I_l = 259.833 * 4^2.174 = 5291.4 kW/m ; R = I_l / (18600 * 4)
    intensity = fire.fireline_intensity(259.833, 2.174, 4.0)
    assert intensity == pytest.approx(259.833 * math.exp(2.174 * math.log(4.0)))
    assert intensity == pytest.approx(5291.4, abs=1.0)
    assert fire.spread_rate(intensity, 18600.0, 4.0) == pytest.approx(0.07112, abs=1e-4)


def test_paper_scenario_derived_rates(paper):
    prm = PhysicsParams.from_scenario(paper)
    assert prm.spread_rate_mps == pytest.approx(0.0711, abs=1e-4)
    assert prm.critical_flow_rate == pytest.approx(0.0046 * 4.0)           # eq 10, nu = 1
    assert prm.quench_rate_m2ps == pytest.approx(1.85 / (0.0046 * 4.0))     # eq 12
    # Table I initial total area implied by the paper's single runs: ~0.448 km^2
    assert paper.initial_fire_area_m2 == pytest.approx(0.448e6, rel=2e-3)


def test_fire_grows_at_R_on_both_axes():
    f = FireField(np.array([[0.0, 0.0]]), np.array([300.0]), np.array([250.0]), 0.0711)
    for k in range(1000):
        f.step(0.1, np.zeros(1), (k + 1) * 0.1)
    assert f.a[0] == pytest.approx(300.0 + 0.0711 * 100.0)
    assert f.b[0] == pytest.approx(250.0 + 0.0711 * 100.0)
    assert f.peak_area[0] == pytest.approx(math.pi * f.a[0] * f.b[0])


@given(area=st.floats(1e3, 5e5), n=st.integers(1, 8), rq=st.floats(20.0, 300.0))
@settings(max_examples=40, deadline=None)
def test_quench_time_matches_eq13_without_growth(area, n, rq):
    a = math.sqrt(area / math.pi * 1.5)
    b = area / (math.pi * a)
    f = FireField(np.array([[0.0, 0.0]]), np.array([a]), np.array([b]), 0.0)
    dt = 0.5
    k = 0
    while f.burning[0] and k < 10 ** 6:
        k += 1
        f.step(dt, np.array([n * rq]), k * dt)
    expected = fire.quench_time(area, n, rq)                                  # eq 13
    # within one step; + 1e-9: when A / (N r_q dt) is a whole number up to rounding (area 1000,
    # r_q 20.000000000000004) the last step may leave 1e-13 m^2 and one more step finishes it
    assert f.out_time[0] == pytest.approx(expected, abs=dt + 1e-9)
    assert f.a[0] == 0.0 and not f.burning[0]


def test_quench_keeps_aspect_ratio():
    f = FireField(np.array([[0.0, 0.0]]), np.array([300.0]), np.array([150.0]), 0.0)
    f.step(1.0, np.array([50000.0]), 1.0)
    assert f.a[0] / f.b[0] == pytest.approx(2.0)
    assert math.pi * f.a[0] * f.b[0] == pytest.approx(math.pi * 300 * 150 - 50000.0)


def test_uav_step_response_matches_first_order_solution():
    # far from the waypoint |e| >> tau, so v_r ~ V0 along x: v(t) = V0 (1 - exp(-lambda t))
    lam, V0, tau, dt = 2.0, 20.0, 10.0, 0.1
    p = np.zeros((1, 2))
    v = np.zeros((1, 2))
    target = np.array([[1e9, 0.0]])
    for k in range(1, 31):
        v_r = reference_velocity(p, target, np.zeros((1, 2)), V0, tau)
        p, v = first_order_step(p, v, v_r, lam, dt)
        t = k * dt
        assert v[0, 0] == pytest.approx(V0 * (1 - math.exp(-lam * t)), rel=1e-6)
        assert p[0, 0] == pytest.approx(V0 * (t - (1 - math.exp(-lam * t)) / lam), rel=1e-6)


def test_reference_velocity_eq6_saturates_at_cruise_and_is_linear_near_target():
    p = np.zeros((2, 2))
    ref = np.array([[5000.0, 0.0], [1.0, 0.0]])
    v = reference_velocity(p, ref, np.zeros((2, 2)), 20.0, 10.0)
    assert v[0, 0] == pytest.approx(20.0 * 5000 / 5010)
    assert v[1, 0] == pytest.approx(20.0 * 1.0 / 11.0)


def test_closed_loop_converges_to_waypoint():
    p = np.zeros((1, 2))
    v = np.zeros((1, 2))
    ref = np.array([[300.0, -200.0]])
    for _ in range(600):
        v_r = reference_velocity(p, ref, np.zeros((1, 2)), 20.0, 10.0)
        p, v = first_order_step(p, v, v_r, 2.0, 0.1)
    assert np.hypot(*(p - ref)[0]) < 0.5


def test_detection_probability_eq8():
    d = np.array([-5.0, 0.0, 200.0, 599.0, 601.0])
    P = [sensors.detection_probability(x, 200.0, 600.0) for x in d]
    assert P[0] == 1.0 and P[1] == 1.0
    assert P[2] == pytest.approx(math.exp(-0.5))
    assert P[3] == pytest.approx(math.exp(-599.0 ** 2 / (2 * 200.0 ** 2)))
    assert P[4] == 0.0


def test_temperature_decays_from_front():
    T = [sensors.excess_temperature(x, 300.0, 150.0) for x in (-10.0, 0.0, 150.0)]
    assert T[0] == 300.0 and T[1] == 300.0
    assert T[2] == pytest.approx(300.0 / math.e)


def test_spray_coverage_overlap_wastes_water():
    # two sprayers at the same spot cover one swath; spread far apart they cover two
    assert spray_coverage(np.array([1.0, 1.0]), 2, 2000.0, 40.0) == pytest.approx(40.0)
    assert spray_coverage(np.array([0.0, math.pi]), 2, 2000.0, 40.0) == pytest.approx(80.0)
    # a front shorter than the summed swaths caps the coverage at the perimeter
    assert spray_coverage(np.linspace(0, 2 * math.pi, 5)[:-1], 4, 100.0, 40.0) == pytest.approx(100.0)
    assert spray_coverage(np.array([0.3]), 1, 20.0, 40.0) == pytest.approx(20.0)
    assert spray_coverage(np.array([0.3, 2.0]), 0, 20.0, 40.0) == 0.0      # nobody on the front


@settings(max_examples=200, deadline=None)
@given(e=st.tuples(st.floats(-5000, 5000), st.floats(-5000, 5000)),
       ff=st.tuples(st.floats(-500, 500), st.floats(-500, 500)))
def test_reference_velocity_is_eqs_6_7_below_the_airframe_limit_and_clipped_above(e, ff):
    p = np.zeros((1, 2))
    ref = np.array([e], dtype=float)
    v_ff = np.array([ff], dtype=float)
    free = reference_velocity(p, ref, v_ff, 20.0, 10.0)
    lim = reference_velocity(p, ref, v_ff, 20.0, 10.0, v_max=23.0)
    speed = float(np.hypot(*free[0]))
    if speed <= 23.0:
        assert np.array_equal(lim, free)
    else:
        assert float(np.hypot(*lim[0])) == pytest.approx(23.0, rel=1e-12)
        assert np.allclose(lim[0] * speed / 23.0, free[0], rtol=1e-9, atol=1e-9)   # same direction


def test_no_vehicle_ever_exceeds_the_airframe_limit_in_a_mission(paper):
    """The front waypoint's feed-forward asks for far more than V_max when sectors change
    (hundreds of m/s without the limit); the world flies at most V_max."""
    from mission.link.runner import MissionSetup
    from vehicle_sim.seam import wire_commands, wire_observation
    from vehicle_sim.world.core import World
    setup = MissionSetup.build(paper, "OMS-DFC", None, 1)
    planner, p0, rng = setup.start()
    w = World(paper, setup.physics, p0.shape[0])
    obs = wire_observation(w.reset(p0, rng))
    top_v, top_ff = 0.0, 0.0
    while not w.all_out and w.t < 4000:
        cmd = wire_commands(planner.step(obs))
        top_ff = max(top_ff, float(np.hypot(*cmd.v_ff.T).max()))
        obs = wire_observation(w.step(cmd))
        top_v = max(top_v, float(np.hypot(*w.v.T).max()))
    assert top_ff > 2 * setup.physics.max_speed_mps        # the limit is exercised
    assert top_v <= setup.physics.max_speed_mps * (1 + 1e-9)
