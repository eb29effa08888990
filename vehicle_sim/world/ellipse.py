"""Geometry of the elliptical fire front: distance to it, nearest point, perimeter.

A fire is an ellipse with semi-axis ``a`` at angle ``theta`` counter-clockwise from +x (0 for Table
I's axis-aligned fires; docs/wind.md), its front the boundary ``C + R(theta) (a cos t, b sin t)``,
t the eccentric (parametric) angle in the fire's own frame (the form of eq 21).  The functions work
in that frame: ``to_fire_frame`` takes a point there, ``from_fire_frame`` brings a result back.
The scalar functions are compiled (the world's step, the compiled planners call them);
``nearest_on_ellipse`` and ``signed_distance_to_front`` run them over arrays for Python callers.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["nearest_on_ellipse", "signed_distance_to_front", "perimeter", "to_fire_frame",
           "from_fire_frame", "front_point", "nearest_point", "signed_distance",
           "front_distance", "front_distances", "front_distances_into"]

TWO_PI = 2.0 * math.pi
SQRT_HALF = math.sqrt(0.5)

# Below NORMAL_MIN a square is subnormal and its square root loses bits (a query 3.6e-172 m from
# the centre of a unit circle came back 1.0000008 off it); hypot does not.  Flatter than
# FLAT_RATIO the evolute iteration needs more than 4 steps (1e-3 a at 10:1) and, beyond ~1e5:1,
# cancels catastrophically (ey = -(a^2 - b^2) / b * ty^3 dwarfs b); there the nearest point comes
# from bisection on the Lagrange multiplier instead (Eberly, "Distance from a point to an
# ellipse", 2013), to the last bit.  8:1 is the wind model's cap on the length-to-breadth ratio
# (spread.LB_MAX), so every fire of the paper's and the wind's models keeps the 4 iterations.
NORMAL_MIN = 2.2250738585072014e-308     # the smallest normal double
S_MAX = 1e300                            # r / q of a query a few subnormals off the centre: inf
FLAT_RATIO = 8.0
BISECTIONS = 1200                        # enough to bisect any double interval to one ulp
EVOLUTE_ITERATIONS = 4


@njit(cache=True)
def to_fire_frame(dx, dy, theta):
    """Offsets from the centre (scenario frame) in the fire's frame: R(-theta) (dx, dy); the
    identity for theta = 0 (the paper's fires: no rounding added)."""
    if theta == 0.0:
        return dx, dy
    c = math.cos(theta)
    s = math.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy


def from_fire_frame(u, v, theta):
    """Fire-frame offsets back in the scenario frame: R(theta) (u, v) (arrays broadcast)."""
    if theta is None or not np.any(theta):
        return u, v
    c, s = np.cos(theta), np.sin(theta)
    return c * u - s * v, s * u + c * v


def front_point(cx, cy, a, b, t, theta=None):
    """The front point of parametric angle t: C + R(theta) (a cos t, b sin t)."""
    u, v = from_fire_frame(a * np.cos(t), b * np.sin(t), theta)
    return cx + u, cy + v


@njit(cache=True)
def _norm(x, y, x2y2):
    """|(x, y)| given x2y2 = x*x + y*y: its square root where x2y2 is a normal finite double
    (every point of a mission), else hypot, which neither underflows near the centre nor
    overflows far away."""
    if NORMAL_MIN <= x2y2 < math.inf:
        return math.sqrt(x2y2)
    return math.hypot(x, y)


@njit(cache=True)
def _unit_nearest(px, py, a, b):
    """(cos t, sin t) of the nearest point's parametric angle for a query (px, py) >= 0, in the
    first quadrant: fixed-point iteration on the evolute (the centre of curvature of the current
    estimate is projected back onto the ellipse along the ray to the query point) from the
    45-degree start.  With 4 iterations the distance is exact to 6.2e-5 a for aspect ratios up
    to 3:1 (measured; the worst points lie near the evolute's cusps on the major axis), 5e-5 a
    at 5:1 away from the cusps and 6e-4 a at 8:1; flatter than ``FLAT_RATIO``: ``_flat_nearest``
    (exact)."""
    if a > FLAT_RATIO * b or b > FLAT_RATIO * a:
        return _flat_nearest(px, py, a, b)
    tx = SQRT_HALF
    ty = SQRT_HALF
    a2_b2 = a * a - b * b
    ia = 1.0 / a                     # divisions hoisted out of the loop (the loop is latency bound)
    ib = 1.0 / b
    ca = a2_b2 * ia
    cb = a2_b2 * ib
    for _ in range(EVOLUTE_ITERATIONS):
        ex = ca * (tx * tx * tx)     # the centre of curvature (evolute point)
        ey = -cb * (ty * ty * ty)
        rx = a * tx - ex
        ry = b * ty - ey
        qx = px - ex
        qy = py - ey
        r = _norm(rx, ry, rx * rx + ry * ry)
        q = _norm(qx, qy, qx * qx + qy * qy)
        if q <= 0.0:
            q = 1e-12
        s = min(r / q, S_MAX)
        tx = min(max((qx * s + ex) * ia, 0.0), 1.0)
        ty = min(max((qy * s + ey) * ib, 0.0), 1.0)
        n = _norm(tx, ty, tx * tx + ty * ty)
        if n == 0.0:                 # query at the centre: pick the nearer co-vertex
            tx, ty = (1.0, 0.0) if a < b else (0.0, 1.0)
        else:
            inv = 1.0 / n
            tx *= inv
            ty *= inv
    return tx, ty


@njit(cache=True)
def _flat_nearest(px, py, a, b):
    """(cos t, sin t) of the nearest point of a very flat ellipse, by bisection.

    With the major axis along the first coordinate (a >= b) and z = (px / a, py / b), the nearest
    point of a query off the axes is (a u, b v) = (a r0 z0 / (s + r0 - 1), b z1 / s),
    r0 = (a / b)^2, where s (Eberly's multiplier plus one, so that a query a hair off the major
    axis keeps its bits) is the one root of F(s) = u^2 + v^2 - 1 in [z1, max(1, |(r0 z0, z1)|)]
    (F decreases there).  On the minor axis it is the co-vertex; on the major axis the point where
    the normal passes through the query (inside the evolute's cusp) or else the vertex."""
    swap = a < b
    if swap:                          # the major axis along the first coordinate
        a, b, px, py = b, a, py, px
    if py > 0.0 and px > 0.0:
        z0 = px / a
        z1 = py / b
        r0 = (a / b) * (a / b)
        n0 = r0 * z0
        r1 = r0 - 1.0
        g = z0 * z0 + z1 * z1 - 1.0
        lo = z1
        hi = math.hypot(n0, z1) if g > 0.0 else 1.0
        s = 0.5 * (lo + hi)
        if not hi < math.inf:         # so far that r0 z0 overflows: the normal's limit
            m = max(px, py)
            u, v = a * (px / m), b * (py / m)
        else:
            for _ in range(BISECTIONS):
                s = 0.5 * (lo + hi)
                if s == lo or s == hi:
                    break
                f0 = n0 / (s + r1)
                f1 = z1 / s
                f = f0 * f0 + f1 * f1 - 1.0
                if f > 0.0:
                    lo = s
                elif f < 0.0:
                    hi = s
                else:
                    break
            u = n0 / (s + r1)         # x / a and y / b of the nearest point
            v = z1 / s
    elif py > 0.0:                    # on the minor axis: the co-vertex
        u, v = 0.0, 1.0
    else:                             # on the major axis: inside the evolute's cusp, or the vertex
        u = min(a * px / (a * a - b * b), 1.0)
        v = math.sqrt(max(1.0 - u * u, 0.0))
    n = math.hypot(u, v)
    return (v / n, u / n) if swap else (u / n, v / n)


@njit(cache=True)
def nearest_point(dx, dy, a, b):
    """The point of the ellipse (x/a)^2 + (y/b)^2 = 1 nearest (dx, dy), and its parametric
    angle in [0, 2 pi): (qx, qy, t).  On the ellipse to rounding for every finite query."""
    tx, ty = _unit_nearest(abs(dx), abs(dy), a, b)
    sx = -1.0 if dx < 0 else 1.0
    sy = -1.0 if dy < 0 else 1.0
    t = math.atan2(sy * ty, sx * tx) % TWO_PI
    return sx * a * tx, sy * b * ty, t


@njit(cache=True)
def _signed(dx, dy, a, b, ex, ey):
    """|(ex, ey)|, negative when (dx, dy) is inside the ellipse."""
    d = math.sqrt(ex * ex + ey * ey)
    return -d if (dx / a) ** 2 + (dy / b) ** 2 < 1.0 else d


@njit(cache=True)
def signed_distance(dx, dy, a, b):
    """(d, t): the distance from (dx, dy) (fire frame, from the centre) to the front, negative
    inside, and the parametric angle of the nearest front point."""
    qx, qy, t = nearest_point(dx, dy, a, b)
    return _signed(dx, dy, a, b, dx - qx, dy - qy), t


@njit(cache=True)
def front_distance(dx, dy, a, b):
    """``signed_distance`` without the angle (the atan2 is a tenth of a mission's cost)."""
    tx, ty = _unit_nearest(abs(dx), abs(dy), a, b)
    sx = -1.0 if dx < 0 else 1.0
    sy = -1.0 if dy < 0 else 1.0
    return _signed(dx, dy, a, b, dx - sx * a * tx, dy - sy * b * ty)


@njit(cache=True)
def front_distances(p, centres, a, b, theta, burning):
    """(n, n_f) signed distances of the points p to each burning front (inf for fires out)."""
    out = np.empty((p.shape[0], centres.shape[0]))
    front_distances_into(p, centres, a, b, theta, burning, out)
    return out


@njit(cache=True, _nrt=False)
def front_distances_into(p, centres, a, b, theta, burning, out):
    """``front_distances`` into ``out`` (n, n_f): the world's sensing writes its scratch array."""
    for j in range(centres.shape[0]):
        if not burning[j]:
            for k in range(p.shape[0]):
                out[k, j] = np.inf
            continue
        c = math.cos(theta[j])          # to_fire_frame's rotation, once per fire
        s = math.sin(theta[j])
        for k in range(p.shape[0]):
            u = p[k, 0] - centres[j, 0]
            w = p[k, 1] - centres[j, 1]
            if theta[j] != 0.0:
                u, w = c * u + s * w, -s * u + c * w
            out[k, j] = front_distance(u, w, a[j], b[j])


@njit(cache=True)
def perimeter(a, b):
    """Ramanujan's second approximation of the ellipse perimeter (relative error < 1e-9 here)."""
    s = a + b
    if s <= 0.0:
        return 0.0
    h = ((a - b) / s) ** 2
    return math.pi * s * (1.0 + 3.0 * h / (10.0 + math.sqrt(4.0 - 3.0 * h)))


@njit(cache=True)
def _signed_distance_rotated(dx, dy, a, b, theta):
    u, w = to_fire_frame(dx, dy, theta)
    return signed_distance(u, w, a, b)


def _over_arrays(kernel, n_out: int, *args):
    """The compiled scalar ``kernel`` over arrays (the arguments broadcast, as floats; its inf and
    NaN arithmetic as compiled, without NumPy's floating-point warnings)."""
    with np.errstate(all="ignore"):
        return np.vectorize(kernel, otypes=[float] * n_out)(*(np.asarray(x, dtype=float)
                                                                for x in args))


def nearest_on_ellipse(dx, dy, a, b):
    """``nearest_point`` over arrays (all arguments broadcast): (qx, qy, t)."""
    return _over_arrays(nearest_point, 3, dx, dy, a, b)


def signed_distance_to_front(dx, dy, a, b, theta=None):
    """``signed_distance`` over arrays (broadcast): (d, t), d negative inside, t the parametric
    angle of the nearest front point (fire frame).  ``theta``: the fires' orientation (None or 0:
    axis-aligned)."""
    return _over_arrays(_signed_distance_rotated, 2, dx, dy, a, b, 0.0 if theta is None else theta)
