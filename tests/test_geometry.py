"""Geometry: distance to the elliptical front, equal-area sectors (eq 18)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.planner.sectors import (parametric_to_polar, polar_to_parametric, sector_angles,
                                     sector_area, sector_bounds_parametric)
from vehicle_sim.world import _kernels
from vehicle_sim.world.ellipse import nearest_on_ellipse, perimeter, signed_distance_to_front

axes = st.floats(1.0, 2000.0)


@given(a=axes, ratio=st.floats(1 / 3, 3.0), x=st.floats(-5000, 5000), y=st.floats(-5000, 5000))
@settings(max_examples=200, deadline=None)
def test_nearest_point_matches_dense_sampling(a, ratio, x, y):
    # fires are ellipses of modest aspect ratio; 4 iterations are exact to 6.2e-5 a up to 3:1
    b = a * ratio
    qx, qy, t = nearest_on_ellipse(np.array(x), np.array(y), a, b)
    assert (qx / a) ** 2 + (qy / b) ** 2 == pytest.approx(1.0, abs=1e-9)
    ts = np.linspace(0, 2 * math.pi, 20001)
    brute = np.min(np.hypot(x - a * np.cos(ts), y - b * np.sin(ts)))
    d = math.hypot(x - qx, y - qy)
    assert d <= brute * (1 + 1e-5) + 1e-4 * max(a, b)
    assert d == pytest.approx(brute, rel=1e-3, abs=max(a, b) * 2e-4)


@given(a=axes, b=axes, x=st.floats(-3000, 3000), y=st.floats(-3000, 3000))
@settings(max_examples=100, deadline=None)
def test_kernel_distance_equals_numpy(a, b, x, y):
    d_np, t_np = signed_distance_to_front(np.array(x), np.array(y), a, b)
    d_k, t_k = _kernels.signed_distance(x, y, a, b)
    assert d_k == pytest.approx(float(d_np), abs=1e-9)


def test_signed_distance_inside_negative():
    d, _ = signed_distance_to_front(np.array([0.0, 500.0]), np.array([0.0, 0.0]), 300.0, 100.0)
    assert d[0] == pytest.approx(-100.0)
    assert d[1] == pytest.approx(200.0)


def test_perimeter_circle_and_kernel():
    assert perimeter(100.0, 100.0) == pytest.approx(2 * math.pi * 100)
    assert _kernels.perimeter(300.0, 250.0) == pytest.approx(float(perimeter(300.0, 250.0)))


def _polar_sector_area_numeric(g0, g1, a, b, n=20001):
    g = np.linspace(g0, g1, n)
    r2 = (a * b) ** 2 / ((b * np.cos(g)) ** 2 + (a * np.sin(g)) ** 2)
    return 0.5 * np.trapezoid(r2, g)


@given(a=st.floats(5.0, 1000.0), b=st.floats(5.0, 1000.0), n=st.integers(1, 12))
@settings(max_examples=100, deadline=None)
def test_sectors_equal_area_and_sum_to_ellipse(a, b, n):
    G = sector_angles(a, b, n)
    assert G[0] == 0.0 and G[-1] == pytest.approx(2 * math.pi)
    assert np.all(np.diff(G) > 0)
    areas = np.array([sector_area(G[m], G[m + 1], a, b) for m in range(n)])
    assert np.allclose(areas, math.pi * a * b / n, rtol=1e-9)
    assert areas.sum() == pytest.approx(math.pi * a * b, rel=1e-9)


@given(a=st.floats(5.0, 1000.0), b=st.floats(5.0, 1000.0), n=st.integers(1, 6))
@settings(max_examples=30, deadline=None)
def test_eq18_against_polar_integration(a, b, n):
    G = sector_angles(a, b, n)
    for m in range(n):
        assert _polar_sector_area_numeric(G[m], G[m + 1], a, b) == pytest.approx(math.pi * a * b / n, rel=1e-4)


def test_circle_sectors_are_equal_angles():
    G = sector_angles(100.0, 100.0, 8)
    assert np.allclose(np.diff(G), 2 * math.pi / 8)


def test_parametric_bounds_agree_with_polar_angles():
    a, b, n = 300.0, 120.0, 5
    G = sector_angles(a, b, n)
    t = polar_to_parametric(G[:-1], a, b)
    assert np.allclose(t, sector_bounds_parametric(n)[:-1])
    assert np.allclose(parametric_to_polar(t, a, b), G[:-1])


def test_sector_angles_rejects_no_sector():
    with pytest.raises(ValueError, match="at least one sector"):
        sector_angles(1.0, 1.0, 0)
