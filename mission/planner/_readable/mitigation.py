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

The linear law is integrated exactly over a planner period.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["nominal_angular_velocity", "angular_step", "to_and_fro", "front_waypoint"]


def nominal_angular_velocity(speed_mps: float, a: float, b: float) -> float:
    """omega giving a mean ground speed ``speed_mps`` along the front (r_eff = sqrt((a^2+b^2)/2))."""
    r_eff = np.sqrt(0.5 * (a * a + b * b))
    return speed_mps / max(r_eff, 1.0)


def angular_step(theta, theta_r, mu, omega, k_m, dt):
    """Exact solution of eq 19 over dt with mu and omega held.

    With e = theta - theta_r: e_dot = (1 - mu) omega + K_m e, so e tends to
    e* = -(1 - mu) omega / K_m and theta_r advances by mu omega dt.
    Returns (theta, theta_r, theta_dot) at the end of the step.
    """
    e = theta - theta_r
    e_star = -(1.0 - mu) * omega / k_m
    decay = math.exp(k_m * dt)          # libm, as the compiled planner
    e_new = e_star + (e - e_star) * decay
    theta_r_new = theta_r + mu * omega * dt
    theta_dot = omega + k_m * e_new
    return theta_r_new + e_new, theta_r_new, theta_dot


def to_and_fro(theta_r, mu, lo, hi, delta_theta):
    """Eq 20: reverse at the sector edges [lo, hi]; otherwise keep mu."""
    mu = np.where((theta_r - lo < delta_theta) & (mu < 0), 1.0, mu)
    mu = np.where((hi - theta_r < delta_theta) & (mu > 0), -1.0, mu)
    return mu


def front_waypoint(centre, a, b, theta, theta_dot, fire_theta: float = 0.0):
    """Eq 21 and its time derivative (the velocity feed-forward p_r_dot of eq 6), on a fire of
    orientation ``fire_theta`` (0: the paper's axis-aligned form, computed exactly as before).
    The feed-forward is eq 21's derivative at a fixed profile, as the paper's: the fire's own
    growth and drift (at most a few dm/s) are left to the position loop."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    p = np.empty(theta.shape + (2,))
    v = np.empty(theta.shape + (2,))
    if fire_theta == 0.0:
        p[..., 0] = centre[..., 0] + a * c
        p[..., 1] = centre[..., 1] + b * s
        v[..., 0] = -a * s * theta_dot
        v[..., 1] = b * c * theta_dot
        return p, v
    cf, sf = math.cos(fire_theta), math.sin(fire_theta)
    u, w = a * c, b * s                          # fire frame
    du, dw = -a * s * theta_dot, b * c * theta_dot
    p[..., 0] = centre[..., 0] + cf * u - sf * w
    p[..., 1] = centre[..., 1] + sf * u + cf * w
    v[..., 0] = cf * du - sf * dw
    v[..., 1] = sf * du + cf * dw
    return p, v
