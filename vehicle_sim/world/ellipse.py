"""Geometry of the elliptical fire front: distance to it, nearest point, perimeter.

Table I's fires are axis-aligned ellipses (semi-axis ``a`` along x, ``b`` along y); a wind-driven
fire is rotated: semi-axis ``a`` at angle ``theta`` counter-clockwise from +x (docs/wind.md).  The
fire front is the ellipse's boundary, parametrised by the eccentric (parametric) angle ``t`` in
the fire's own frame: ``C + R(theta) (a cos t, b sin t)`` (the form of eq 21).  Every function
works in the fire's frame: ``to_fire_frame`` takes a point there (rotation by -theta about the
centre), ``from_fire_frame`` brings a result back; with theta = 0 both are the identity and are
skipped, so the paper's geometry is computed exactly as before.
"""
from __future__ import annotations

import numpy as np

__all__ = ["nearest_on_ellipse", "signed_distance_to_front", "perimeter", "to_fire_frame",
           "from_fire_frame", "front_point"]


def to_fire_frame(dx, dy, theta):
    """Offsets from the centre (scenario frame) in the fire's frame: R(-theta) (dx, dy)."""
    if theta is None or not np.any(theta):
        return dx, dy
    c, s = np.cos(theta), np.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy


def from_fire_frame(u, v, theta):
    """Fire-frame offsets back in the scenario frame: R(theta) (u, v)."""
    if theta is None or not np.any(theta):
        return u, v
    c, s = np.cos(theta), np.sin(theta)
    return c * u - s * v, s * u + c * v


def front_point(cx, cy, a, b, t, theta=None):
    """The front point of parametric angle t: C + R(theta) (a cos t, b sin t)."""
    u, v = from_fire_frame(a * np.cos(t), b * np.sin(t), theta)
    return cx + u, cy + v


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


def _norm(x, y, x2y2):
    """|(x, y)| given x2y2 = x*x + y*y: its square root where x2y2 is a normal finite double
    (every point of a mission: the same operations as before), else hypot."""
    ok = (x2y2 >= NORMAL_MIN) & (x2y2 < np.inf)
    return np.where(ok, np.sqrt(np.where(ok, x2y2, 1.0)), np.hypot(x, y))


def nearest_on_ellipse(dx: np.ndarray, dy: np.ndarray, a: np.ndarray, b: np.ndarray,
                       iterations: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point of the ellipse ``(x/a)^2 + (y/b)^2 = 1`` to the points ``(dx, dy)``.

    All arguments broadcast.  Returns ``(qx, qy, t)``: the nearest point and its parametric angle.
    Method: fixed-point iteration on the evolute (the centre of curvature of the current estimate
    is projected back onto the ellipse along the ray to the query point), which converges from the
    45-degree start in a few iterations for every point, inside or outside.  With 4 iterations the
    distance is exact to 6.2e-5 a for aspect ratios up to 3:1 (measured; the worst points lie near
    the evolute's cusps on the major axis, e.g. 2 cm on a 300 m fire), 5e-5 a at 5:1 away from
    the cusps and 6e-4 a at 8:1 (measured, 3000 points); flatter: ``_flat_nearest`` (exact).  On
    the ellipse to rounding for every finite query (the centre, the axes, 1e300 m away).
    """
    px = np.abs(dx)
    py = np.abs(dy)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    tx = np.full(np.broadcast(px, a).shape, np.sqrt(0.5))
    ty = tx.copy()
    a2_b2 = a * a - b * b
    ia = 1.0 / a
    ib = 1.0 / b
    ca = a2_b2 * ia
    cb = a2_b2 * ib
    with np.errstate(over="ignore", invalid="ignore"):   # far queries: _norm takes hypot
        for _ in range(iterations):
            x = a * tx
            y = b * ty
            ex = ca * (tx * tx * tx)          # centre of curvature (evolute point)
            ey = -cb * (ty * ty * ty)
            rx, ry = x - ex, y - ey
            qx, qy = px - ex, py - ey
            r = _norm(rx, ry, rx * rx + ry * ry)    # (as the compiled twin in _kernels computes it)
            q = _norm(qx, qy, qx * qx + qy * qy)
            q = np.where(q > 0.0, q, 1e-12)
            s = np.minimum(r / q, S_MAX)
            tx = np.clip((qx * s + ex) * ia, 0.0, 1.0)
            ty = np.clip((qy * s + ey) * ib, 0.0, 1.0)
            n = _norm(tx, ty, tx * tx + ty * ty)
            degenerate = n == 0.0        # query at the centre: pick the nearer co-vertex
            inv = 1.0 / np.where(degenerate, 1.0, n)
            tx = np.where(degenerate, np.where(a < b, 1.0, 0.0), tx * inv)
            ty = np.where(degenerate, np.where(a < b, 0.0, 1.0), ty * inv)
    flat = (a > FLAT_RATIO * b) | (b > FLAT_RATIO * a)
    if np.any(flat):
        shape = tx.shape
        flat = np.broadcast_to(flat, shape)
        args = (np.broadcast_to(v, shape)[flat] for v in (px, py, a, b))
        tx, ty = tx.copy(), ty.copy()
        tx[flat], ty[flat] = _flat_nearest(*args)
    sx = np.where(dx < 0, -1.0, 1.0)
    sy = np.where(dy < 0, -1.0, 1.0)
    qx = sx * a * tx
    qy = sy * b * ty
    t = np.arctan2(sy * ty, sx * tx) % (2.0 * np.pi)
    return qx, qy, t


def _flat_nearest(px, py, a, b):
    """(cos t, sin t) of the nearest point for queries (px, py) >= 0 (1-D arrays), by bisection.

    With the major axis along the first coordinate (a >= b) and z = (px / a, py / b), the nearest
    point of a query off the axes is (a u, b v) = (a r0 z0 / (s + r0 - 1), b z1 / s),
    r0 = (a / b)^2, where s (Eberly's multiplier plus one, so that a query a hair off the major
    axis keeps its bits) is the one root of F(s) = u^2 + v^2 - 1 in [z1, max(1, |(r0 z0, z1)|)]
    (F decreases there).  On the minor axis it is the co-vertex; on the major axis the point where
    the normal passes through the query (inside the evolute's cusp) or else the vertex."""
    swap = a < b
    a, b, px, py = (np.where(swap, b, a), np.where(swap, a, b), np.where(swap, py, px),
                    np.where(swap, px, py))
    off = (px > 0.0) & (py > 0.0)
    with np.errstate(over="ignore", invalid="ignore"):
        z0 = px / a
        z1 = py / b
        r0 = (a / b) * (a / b)
        n0 = r0 * z0
        g = z0 * z0 + z1 * z1 - 1.0
    r1 = r0 - 1.0
    lo = z1
    hi = np.where(g > 0.0, np.hypot(n0, z1), 1.0)
    s = 0.5 * (lo + hi)
    far = off & ~(hi < np.inf)           # so far that r0 z0 overflows: the normal's limit
    active = off & ~far
    for _ in range(BISECTIONS):
        if not active.any():
            break
        s = np.where(active, 0.5 * (lo + hi), s)
        active &= (s != lo) & (s != hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            f0 = n0 / (s + r1)
            f1 = z1 / s
        f = f0 * f0 + f1 * f1 - 1.0
        lo = np.where(active & (f > 0.0), s, lo)
        hi = np.where(active & (f < 0.0), s, hi)
        active &= f != 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        axis_u = np.minimum(a * px / (a * a - b * b), 1.0)
        u = np.where(off, n0 / (s + r1), np.where(py > 0.0, 0.0, axis_u))
        v = np.where(off, z1 / s, np.where(py > 0.0, 1.0, np.sqrt(np.maximum(1.0 - u * u, 0.0))))
        m = np.maximum(px, py)               # far: (u, v) along (r0 z0, z1), i.e. (a px, b py)
        u = np.where(far, a * (px / m), u)
        v = np.where(far, b * (py / m), v)
    n = np.hypot(u, v)
    u, v = u / n, v / n
    return np.where(swap, v, u), np.where(swap, u, v)


def signed_distance_to_front(dx, dy, a, b, theta=None) -> tuple[np.ndarray, np.ndarray]:
    """Distance from ``(dx, dy)`` (relative to the centre) to the front; negative inside.

    Returns ``(d, t)`` with ``t`` the parametric angle of the nearest front point (fire frame).
    ``theta``: the fire's orientation (None or 0: axis-aligned).
    """
    dx, dy = to_fire_frame(dx, dy, theta)
    qx, qy, t = nearest_on_ellipse(dx, dy, a, b)
    ex, ey = dx - qx, dy - qy
    d = np.sqrt(ex * ex + ey * ey)
    inside = (dx / a) ** 2 + (dy / b) ** 2 < 1.0
    return np.where(inside, -d, d), t


def perimeter(a, b):
    """Ramanujan's second approximation of the ellipse perimeter (relative error < 1e-9 here)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    s = a + b
    h = np.where(s > 0, ((a - b) / np.where(s > 0, s, 1.0)) ** 2, 0.0)
    return np.pi * s * (1.0 + 3.0 * h / (10.0 + np.sqrt(4.0 - 3.0 * h)))
