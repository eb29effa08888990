"""Divide-and-conquer mitigation control (eqs 19-21).

Angles here are parametric angles of the fire ellipse (the angle of eq 21's waypoint), in which
the equal-area sectors of eq 18 are equally spaced (see ``sectors``).

    theta_dot   = omega + K_m (theta - theta_r)        (eq 19), K_m < 0
    theta_r_dot = mu omega
    mu = +1 at the lower edge of the sector moving down, -1 at the upper edge moving up (eq 20)
    p_r = C_f + [a cos theta, b sin theta]             (eq 21)

On a wind-driven fire (orientation theta_f != 0, docs/wind.md) theta is the parametric angle in
the fire's own frame and eq 21's offset is rotated by theta_f: p_r = C_f + R(theta_f) [a cos theta,
b sin theta] (the sectors of eq 18 are equal-area in any frame: a rotation keeps areas).

The linear law is integrated exactly over a planner period.  Compiled (numba); ``front_waypoint``
is eq 21 for Python callers (plug-in planners, examples/lawnmower.py).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["nominal_angular_velocity", "angular_step", "to_and_fro", "front_point",
           "front_waypoint"]


@njit(cache=True, inline="always")
def nominal_angular_velocity(speed_mps, a, b):
    """omega giving a mean ground speed ``speed_mps`` along the front (r_eff = sqrt((a^2+b^2)/2))."""
    r_eff = math.sqrt(0.5 * (a * a + b * b))
    return speed_mps / max(r_eff, 1.0)


@njit(cache=True, inline="always")
def angular_step(theta, theta_r, mu, omega, k_m, dt):
    """Exact solution of eq 19 over dt with mu and omega held.

    With e = theta - theta_r: e_dot = (1 - mu) omega + K_m e, so e tends to
    e* = -(1 - mu) omega / K_m and theta_r advances by mu omega dt.
    Returns (theta, theta_r, theta_dot) at the end of the step.
    """
    e = theta - theta_r
    e_star = -(1.0 - mu) * omega / k_m
    e_new = e_star + (e - e_star) * math.exp(k_m * dt)
    theta_r_new = theta_r + mu * omega * dt
    theta_dot = omega + k_m * e_new
    return theta_r_new + e_new, theta_r_new, theta_dot


@njit(cache=True, inline="always")
def to_and_fro(theta_r, mu, lo, hi, delta_theta):
    """Eq 20: reverse at the sector edges [lo, hi]; otherwise keep mu."""
    if theta_r - lo < delta_theta and mu < 0:
        mu = 1.0
    if hi - theta_r < delta_theta and mu > 0:
        mu = -1.0
    return mu


@njit(cache=True, inline="always")
def front_point(cx, cy, a, b, th, th_dot, theta_f):
    """Eq 21 and its time derivative (the velocity feed-forward p_r_dot of eq 6) for one angle:
    (px, py, vx, vy), the offset rotated by the fire's orientation theta_f (0: the paper's
    axis-aligned form).  The feed-forward is eq 21's derivative at a fixed profile, as the
    paper's: the fire's own growth and drift (a few dm/s) are left to the position loop."""
    c = math.cos(th)
    s = math.sin(th)
    if theta_f == 0.0:
        return cx + a * c, cy + b * s, -a * s * th_dot, b * c * th_dot
    cf = math.cos(theta_f)
    sf = math.sin(theta_f)
    u, w = a * c, b * s                                  # fire frame
    du, dw = -a * s * th_dot, b * c * th_dot
    return cx + cf * u - sf * w, cy + sf * u + cf * w, cf * du - sf * dw, sf * du + cf * dw


def front_waypoint(centre, a: float, b: float, theta, theta_dot,
                   fire_theta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Eq 21 for Python callers: ``front_point`` at each angle of ``theta`` (a scalar or an
    array; ``theta_dot`` broadcast to it), returning (p_r, p_r_dot) of shape theta.shape + (2,)."""
    th = np.asarray(theta, dtype=float)
    th_dot = np.broadcast_to(np.asarray(theta_dot, dtype=float), th.shape)
    px, py, vx, vy = np.vectorize(front_point, otypes=[float] * 4)(
        float(centre[0]), float(centre[1]), float(a), float(b), th, th_dot, float(fire_theta))
    return np.stack([px, py], axis=-1), np.stack([vx, vy], axis=-1)
