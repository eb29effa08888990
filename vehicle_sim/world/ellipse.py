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


def nearest_on_ellipse(dx: np.ndarray, dy: np.ndarray, a: np.ndarray, b: np.ndarray,
                       iterations: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point of the ellipse ``(x/a)^2 + (y/b)^2 = 1`` to the points ``(dx, dy)``.

    All arguments broadcast.  Returns ``(qx, qy, t)``: the nearest point and its parametric angle.
    Method: fixed-point iteration on the evolute (the centre of curvature of the current estimate
    is projected back onto the ellipse along the ray to the query point), which converges from the
    45-degree start in a few iterations for every point, inside or outside.  With 4 iterations the
    distance is exact to 6.2e-5 a for aspect ratios up to 3:1 (measured; the worst points lie near
    the evolute's cusps on the major axis, e.g. 2 cm on a 300 m fire), 5e-5 a at 5:1 away from
    the cusps and 1e-3 a at 10:1.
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
    for _ in range(iterations):
        x = a * tx
        y = b * ty
        ex = ca * (tx * tx * tx)          # centre of curvature (evolute point)
        ey = -cb * (ty * ty * ty)
        rx, ry = x - ex, y - ey
        qx, qy = px - ex, py - ey
        r = np.sqrt(rx * rx + ry * ry)    # (written as the compiled twin in _kernels computes it)
        q = np.sqrt(qx * qx + qy * qy)
        q = np.where(q > 0.0, q, 1e-12)
        s = r / q
        tx = np.clip((qx * s + ex) * ia, 0.0, 1.0)
        ty = np.clip((qy * s + ey) * ib, 0.0, 1.0)
        n = np.sqrt(tx * tx + ty * ty)
        degenerate = n == 0.0        # query at the centre: pick the nearer co-vertex
        inv = 1.0 / np.where(degenerate, 1.0, n)
        tx = np.where(degenerate, np.where(a < b, 1.0, 0.0), tx * inv)
        ty = np.where(degenerate, np.where(a < b, 0.0, 1.0), ty * inv)
    sx = np.where(dx < 0, -1.0, 1.0)
    sy = np.where(dy < 0, -1.0, 1.0)
    qx = sx * a * tx
    qy = sy * b * ty
    t = np.arctan2(sy * ty, sx * tx) % (2.0 * np.pi)
    return qx, qy, t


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
