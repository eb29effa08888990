"""Planner building blocks, the compiled functions themselves: eqs 3-4, 14-22, the walks and DFC
(hypothesis properties per equation and hand-checked cases)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.planner import dfc, merging, mitigation, search, sectors, swarm, walks
from mission.planner.common import fires, profile, stable_order, vehicles
from mission.planner.params import PlannerParams, tick_params
from vehicle_sim.scenario import load_scenario

TWO_PI = 2 * math.pi


def _swarm(p):
    """One swarm of len(p) live members."""
    return swarm.swarms([len(p)]), np.ones(len(p), dtype=bool)


def test_swarm_centre_and_boundary_eqs_3_4():
    p = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 30.0]])
    S, alive = _swarm(p)
    assert swarm.swarm_centre(S.bounds, 0, alive, p) == pytest.approx((5.0, 10.0))
    wp = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    p_ref = np.zeros((3, 2))
    swarm.swarm_commands(S.bounds, 0, alive, p, wp, 15.0, p_ref)
    # the third is 20 m from the centre (eq 4 broken): it flies back to the centre
    assert p_ref.tolist() == [[1.0, 1.0], [2.0, 2.0], [5.0, 10.0]]
    alive[2] = False                     # a lost member leaves the centre
    assert swarm.swarm_centre(S.bounds, 0, alive, p) == pytest.approx((5.0, 0.0))


@given(st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=1, max_size=8),
       st.floats(10.0, 2000.0))
@settings(max_examples=100, deadline=None)
def test_local_attraction_keeps_waypoints_inside_swarm_boundary(pts, r_s):
    cx, cy = pts[0]
    lim = swarm.FILL * r_s
    for x, y in pts:
        ax, ay = swarm.attract(x, y, cx, cy, lim)
        assert math.hypot(ax - cx, ay - cy) <= lim + 1e-6
        if math.hypot(x - cx, y - cy) <= lim:          # points already inside are not moved
            assert (ax, ay) == pytest.approx((x, y))


@given(st.lists(st.tuples(st.floats(0, 1e4), st.floats(0, 1e4)), min_size=2, max_size=8),
       st.floats(10.0, 500.0))
@settings(max_examples=100, deadline=None)
def test_projected_boundary_keeps_the_projected_centre_within_fill_r_s(pts, r_s):
    """keep_in_projected_boundary: the new waypoint lies within FILL r_s of the mean of every
    member's destination, itself included."""
    wp = np.array(pts, dtype=float)
    live = np.arange(len(pts), dtype=np.int64)
    x, y = swarm.keep_in_projected_boundary(0, 5e4, -3e4, live, len(pts), wp, r_s)
    wp[0] = (x, y)
    centre = wp.mean(axis=0)
    assert math.hypot(x - centre[0], y - centre[1]) <= swarm.FILL * r_s * (1 + 1e-9) + 1e-6


@given(st.floats(-5e4, 5e4), st.floats(-5e4, 5e4))
def test_reflection_keeps_points_in_area(x, y):
    assert 0.0 <= swarm.reflect(x, 1000.0) <= 1000.0 and 0.0 <= swarm.reflect(y, 2000.0) <= 2000.0


def test_reflection_hand_checked():
    assert swarm.reflect(1100.0, 1000.0) == 900.0 and swarm.reflect(-50.0, 1000.0) == 50.0


def test_max_information_member_eq14():
    live = np.array([4, 7, 9], dtype=np.int64)
    dTdt = np.zeros(10)
    dTdt[[4, 7, 9]] = [0.1, 2.0, -3.0]
    assert search.max_information_member(live, 3, dTdt) == 1
    dTdt[9] = 2.0                                       # ties: the first
    assert search.max_information_member(live, 3, dTdt) == 1


def test_cone_half_angle_eq16_full_circle_without_heat_and_narrowing():
    assert search.cone_half_angle(0.0, 2 * math.pi, -0.05) == pytest.approx(math.pi)
    phis = [search.cone_half_angle(T, 2 * math.pi, -0.05) for T in (0.0, 5.0, 20.0, 80.0)]
    assert all(a > b for a, b in zip(phis, phis[1:]))
    assert phis[-1] < 0.2
    assert search.cone_half_angle(1e6, math.pi, -1.0) == 0.0     # exp overflows: a closed cone


def test_search_waypoints_eq17_and_cone_eq15():
    rng = np.random.default_rng(0)
    psi = np.array([search.search_angle(rng, 1.0, 0.25) for _ in range(5000)])
    assert psi.min() >= 0.75 and psi.max() <= 1.25
    assert search.search_waypoint(100.0, 200.0, 50.0, 2.0, 0.0, 1e4, 1e4) == \
        pytest.approx((200.0, 200.0))
    # folded into the area
    assert search.search_waypoint(100.0, 200.0, 50.0, 4.0, math.pi, 1e4, 1e4) == \
        pytest.approx((100.0, 200.0))


def test_levy_tail_exponent():
    # Hill/MLE estimate of the power-law exponent of p(l) ~ l^-mu on [1, l_max] (l_max large)
    rng = np.random.default_rng(7)
    for mu in (1.5, 2.0, 2.5):
        l = np.array([walks.levy_leg(rng, mu, 1e9) for _ in range(100000)])
        assert l.min() >= 1.0
        mu_hat = 1.0 + l.size / np.log(l).sum()
        assert mu_hat == pytest.approx(mu, abs=0.03)


def test_levy_truncation_and_mean():
    rng = np.random.default_rng(3)
    l = np.array([walks.levy_leg(rng, 2.0, 20.0) for _ in range(200000)])
    assert l.max() <= 20.0
    assert l.mean() == pytest.approx(walks.levy_mean(2.0, 20.0), rel=0.015)
    assert walks.levy_mean(2.0, 20.0) == pytest.approx(math.log(20) / (1 - 1 / 20))


def test_brownian_legs_standard_normal_and_half_normal():
    rng = np.random.default_rng(1)
    l = np.array([walks.brownian_leg(rng, False) for _ in range(100000)])
    assert l.mean() == pytest.approx(0.0, abs=0.015) and l.std() == pytest.approx(1.0, abs=0.015)
    h = np.array([walks.brownian_leg(rng, True) for _ in range(100000)])
    assert h.min() >= 0.0 and h.mean() == pytest.approx(math.sqrt(2 / math.pi), abs=0.015)


def test_one_draw_per_leg():
    """Every leg is one draw from the planner's stream (the stream's position is the seed's)."""
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    walks.levy_leg(a, 2.0, 20.0)
    walks.brownian_leg(a, True)
    walks.uniform_leg(a)
    walks.normal_leg(a)
    b.random()
    b.standard_normal()
    b.random()
    b.standard_normal()
    assert a.random() == b.random()


@given(e0=st.floats(-2.0, 2.0), omega=st.floats(0.001, 0.1), k_m=st.floats(-2.0, -0.05))
@settings(max_examples=50, deadline=None)
def test_angular_law_eq19_converges_to_reference(e0, omega, k_m):
    th, th_r = 1.0 + e0, 1.0
    for _ in range(int(40 / -k_m)):
        th, th_r, th_dot = mitigation.angular_step(th, th_r, 1.0, omega, k_m, 0.5)
    assert th - th_r == pytest.approx(0.0, abs=1e-7)
    assert th_dot == pytest.approx(omega, abs=1e-7)


def test_angular_step_is_exact_solution():
    th, th_r, _ = mitigation.angular_step(0.5, 0.0, 1.0, 0.0, -0.5, 2.0)
    assert th == pytest.approx(0.5 * math.exp(-1.0))


def test_to_and_fro_eq20_reverses_at_sector_edges():
    f = mitigation.to_and_fro
    assert [f(1.99, 1.0, 1.0, 2.0, 0.05), f(1.01, -1.0, 1.0, 2.0, 0.05),
            f(1.5, 1.0, 1.0, 2.0, 0.05)] == [-1.0, 1.0, 1.0]


def test_to_and_fro_keeps_reference_inside_sector():
    lo, hi, w, dt = 1.0, 2.0, 0.05, 1.0
    th, th_r, mu = 1.2, 1.2, 1.0
    for _ in range(500):
        mu = mitigation.to_and_fro(th_r, mu, lo, hi, 0.06)
        th, th_r, _ = mitigation.angular_step(th, th_r, mu, w, -0.5, dt)
        assert lo - 0.06 <= th_r <= hi + 0.06


def test_front_waypoint_eq21_on_front_with_tangent_feed_forward():
    p, v = mitigation.front_waypoint(np.array([10.0, 20.0]), 300.0, 200.0,
                                     np.array([0.0, math.pi / 2]), 0.1)
    assert p[0] == pytest.approx([310.0, 20.0]) and p[1] == pytest.approx([10.0, 220.0])
    assert v[0] == pytest.approx([0.0, 20.0]) and v[1] == pytest.approx([-30.0, 0.0])


@given(st.floats(0.0, TWO_PI), st.floats(-1.0, 1.0), st.floats(5.0, 500.0), st.floats(0.3, 1.0),
       st.floats(-math.pi, math.pi))
@settings(max_examples=100, deadline=None)
def test_front_point_eq21_lies_on_the_rotated_ellipse(th, th_dot, a, ratio, theta_f):
    b = a * ratio
    px, py, vx, vy = mitigation.front_point(3.0, -4.0, a, b, th, th_dot, theta_f)
    c, s = math.cos(theta_f), math.sin(theta_f)
    u, w = c * (px - 3.0) + s * (py + 4.0), -s * (px - 3.0) + c * (py + 4.0)
    assert (u / a) ** 2 + (w / b) ** 2 == pytest.approx(1.0, abs=1e-9)
    # the feed-forward is the derivative along the front
    h = 1e-6
    qx, qy, _, _ = mitigation.front_point(3.0, -4.0, a, b, th + h * th_dot, th_dot, theta_f)
    assert (qx - px) / h == pytest.approx(vx, abs=1e-3 * a) and \
        (qy - py) / h == pytest.approx(vy, abs=1e-3 * a)


def test_merge_condition_eq22():
    f = merging.merge_condition
    assert f(3e5, 4, 1, 2.5e5, 2, 2)            # large fire, room
    assert f(1e4, 1, 1, 2.5e5, 2, 2)            # few fires remaining
    assert not f(1e4, 4, 1, 2.5e5, 2, 2)        # small fire, many remaining
    assert not f(3e5, 1, 2, 2.5e5, 2, 2)        # no room: N_qs = delta_s


@given(st.lists(st.floats(0.0, TWO_PI - 1e-9), min_size=1, max_size=9))
@settings(max_examples=100, deadline=None)
def test_sectors_eq18_partition_the_front_in_the_cyclic_order(angles):
    """assign_sectors: n quenchers take the n equal-area sectors 2 pi m / n in the order of their
    angles, each reference angle inside its own sector."""
    n = len(angles)
    V, F = vehicles(n), fires(1, n, 1)
    V.theta[:] = angles
    F.quen[0, :n] = np.arange(n)
    F.nq[0] = n
    sectors.assign_sectors(0, F.quen, F.nq, V.theta, V.theta_r, V.sector, np.empty(n),
                           np.empty((2, n), dtype=np.int64))
    assert sorted(V.sector.tolist()) == list(range(n))
    order = np.argsort(np.asarray(angles), kind="stable")
    assert V.sector[order].tolist() == list(range(n))
    for k in range(n):
        lo, hi = sectors.sector_bounds(V.sector[k], n)
        assert lo <= V.theta_r[k] <= hi
        assert hi - lo == pytest.approx(TWO_PI / n)


def test_dfc_converges_to_equal_spacing():
    n = 4
    V, F = vehicles(n), fires(1, n, 0)
    F.centre[0] = (0.0, 0.0)
    F.a[0], F.b[0] = 300.0, 200.0
    F.quen[0, :n] = np.arange(n)
    F.nq[0] = n
    V.theta[:] = [0.0, 0.1, 0.2, 0.3]
    tp = tick_params(PlannerParams.from_scenario(load_scenario(None)))._replace(
        quench_speed_mps=3.0, dfc_gain=0.5, dt=1.0, dfc_rules=False)
    p_ref, v_ff, spray = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, dtype=bool)
    for _ in range(200):
        dfc.formation(0, F.quen, F.nq, V.theta, profile(0, (F.centre, F.a, F.b, F.theta)),
                      F.remainder, F.buffer, tp, np.empty(n), np.empty(n),
                      np.empty((2, n), dtype=np.int64), p_ref, v_ff, spray)
    gaps = _gaps(np.sort(V.theta % TWO_PI), n)
    assert np.allclose(gaps, math.pi / 2, atol=1e-3) and spray.all()


def test_successor_gaps_hand_checked():
    th = np.array([0.5, 0.0, 3.0])
    assert _gaps(th, 3) == pytest.approx([2.5, 0.5, TWO_PI - 3.0])
    assert _gaps(np.array([1.0]), 1).tolist() == [TWO_PI]


def _gaps(th, n):
    gaps = np.empty(n)
    dfc.successor_gaps(th, n, gaps, np.empty((2, n), dtype=np.int64))
    return gaps


@settings(max_examples=300, deadline=None)
@given(keys=st.lists(st.one_of(st.sampled_from([0.0, -0.0, 1.0, 2.5, math.nan, math.inf]),
                               st.floats(-10.0, 10.0)), min_size=1, max_size=40))
def test_stable_order_is_numpys_stable_argsort(keys):
    """The allocation-free sort the ticks use (sectors, DFC gaps) orders as NumPy's stable
    argsort: ties in index order, NaN last."""
    k = np.array(keys)
    order = np.full(len(k), -1, dtype=np.int64)
    stable_order(k, len(k), order, np.full(len(k), -1, dtype=np.int64))
    assert order.tolist() == np.argsort(k, kind="stable").tolist()
