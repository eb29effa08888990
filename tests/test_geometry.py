"""Geometry: distance to the elliptical front, equal-area sectors (eq 18)."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from mission.planner.sectors import (parametric_to_polar, polar_to_parametric, sector_angles,
                                     sector_area, sector_bounds_parametric)
from vehicle_sim.world import _kernels
from vehicle_sim.world.ellipse import nearest_on_ellipse, perimeter, signed_distance_to_front

axes = st.floats(1.0, 2000.0)


@given(a=axes, ratio=st.floats(1 / 3, 3.0), x=st.floats(-5000, 5000), y=st.floats(-5000, 5000))
@settings(max_examples=200, deadline=None)
@example(a=1.0, ratio=1.0, x=3.6e-172, y=0.0)      # failed on a fresh clone: 1.0000008 off the circle
@example(a=1.0, ratio=1.0, x=5e-324, y=0.0)        # r / q overflowed: NaN
@example(a=1.0, ratio=1.0, x=0.0, y=0.0)           # the centre of a circle
@example(a=1.0, ratio=1.0, x=-1e-160, y=1e-160)
@example(a=2.0, ratio=0.5, x=0.0, y=0.0)           # the centre of an ellipse: the co-vertex
@example(a=1.0, ratio=2.0, x=0.0, y=0.0)
@example(a=2.0, ratio=0.5, x=1e-200, y=0.0)
@example(a=2.0, ratio=0.5, x=1.0, y=0.0)           # the major axis inside the evolute's cusp
@example(a=2.0, ratio=0.5, x=1.5, y=0.0)           # ... at the cusp ((a^2 - b^2) / a)
@example(a=2.0, ratio=0.5, x=-5.0, y=0.0)          # ... outside: the vertex
@example(a=2.0, ratio=0.5, x=0.0, y=-0.3)          # the minor axis: the co-vertex
@example(a=300.0, ratio=1 / 3, x=266.0, y=0.0)     # near the cusp of a 3:1 fire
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
@example(a=1.0, b=1.0, x=3.6e-172, y=0.0)
@example(a=1000.0, b=1e-6, x=500.0, y=3.0)
@example(a=1.0, b=1e9, x=0.3, y=-2.0)
def test_kernel_distance_equals_numpy(a, b, x, y):
    d_np, t_np = signed_distance_to_front(np.array(x), np.array(y), a, b)
    d_k, t_k = _kernels.signed_distance(x, y, a, b)
    assert d_k == pytest.approx(float(d_np), abs=1e-9)
    _same_point(x, y, a, b)


def _same_point(x, y, a, b):
    """The twins agree to the bit on the nearest point (the angle to an ulp: the two atan2s)."""
    qx, qy, t = (float(v) for v in nearest_on_ellipse(np.array(x), np.array(y), a, b))
    kx, ky, kt = _kernels.nearest_point(x, y, a, b)
    assert (kx, ky) == (qx, qy)
    assert kt == pytest.approx(t, rel=1e-15, abs=1e-15)


def _on_ellipse(qx, qy, a, b):
    assert (qx / a) ** 2 + (qy / b) ** 2 == pytest.approx(1.0, rel=1e-9, abs=0)


@given(a=axes, flat=st.floats(8.0, 1e9, exclude_min=True), major_x=st.booleans(), u=st.floats(-3.0, 3.0),
       v=st.floats(-3.0, 3.0))
@settings(max_examples=60, deadline=None)
@example(a=100.0, flat=1e8, major_x=True, u=0.5, v=0.0)     # on the major axis, inside the cusp
@example(a=100.0, flat=1e8, major_x=True, u=0.5, v=1e-9)    # just off it (cancelled before)
@example(a=1.0, flat=1e9, major_x=True, u=0.5, v=0.5)       # 0.2 a off with the evolute
@example(a=1.0, flat=1e9, major_x=False, u=0.5, v=0.5)
@example(a=10.0, flat=8.000001, major_x=True, u=0.9, v=0.0)
@example(a=10.0, flat=1e3, major_x=True, u=0.0, v=0.0)      # the centre of a flat ellipse
@example(a=10.0, flat=1e3, major_x=True, u=0.0, v=2.0)      # the minor axis
def test_flat_ellipse_nearest_point(a, flat, major_x, u, v):
    """Flatter than 8:1 (FLAT_RATIO) the nearest point is exact: never farther than the best of
    20001 front points, whichever axis is the major one; query coordinates scale with each axis
    (v along the minor axis in units of it), so the queries near the flat front are drawn."""
    b = a / flat
    (a, b) = (a, b) if major_x else (b, a)
    x, y = (u * a, v * b * 3.0) if major_x else (u * a * 3.0, v * b)
    qx, qy, _ = nearest_on_ellipse(np.array(x), np.array(y), a, b)
    _on_ellipse(qx, qy, a, b)
    ts = np.linspace(0, 2 * math.pi, 20001)
    brute = np.min(np.hypot(x - a * np.cos(ts), y - b * np.sin(ts)))
    assert math.hypot(x - qx, y - qy) <= brute * (1 + 1e-12) + 1e-15 * max(a, b)
    _same_point(x, y, a, b)


@pytest.mark.parametrize("a,b", [(1.0, 1.0), (3.0, 1.0), (1.0, 5.0), (100.0, 1e-4)])
@pytest.mark.parametrize("x,y", [(1e300, 1e300), (-1e300, 2e299), (0.0, -1e300), (1e308, 1e308),
                                 (7e200, 0.0)])
def test_far_point_nearest_point(a, b, x, y):
    """Far away the nearest point is the one whose normal points at the query: t -> atan2(b uy,
    a ux) for the direction (ux, uy) (squares of 1e300 overflow: hypot is taken there)."""
    qx, qy, t = nearest_on_ellipse(np.array(x), np.array(y), a, b)
    _on_ellipse(qx, qy, a, b)
    far = max(abs(x), abs(y))
    expect = math.atan2(b * (y / far), a * (x / far)) % (2 * math.pi)
    gap = abs((float(t) - expect + math.pi) % (2 * math.pi) - math.pi)
    assert gap < (1e-12 if a == b or max(a, b) > 8 * min(a, b) else 2e-3)
    _same_point(x, y, a, b)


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
