"""UAV kinematic model (eqs 5-7): a first-order velocity response with position-to-velocity
reference feedback.

    p_dot = v                                              (eq 5)
    v_dot = -lambda v + lambda v_r
    v_r   = V0 e / (tau + |e|) + p_r_dot,   e = p_r - p      (eqs 6-7)

|v_r| is clipped to the airframe's V_max (direction kept), as an autopilot clips its velocity
setpoint (PX4: MPC_XY_VEL_MAX): the paper has no limit, and the feed-forward of the moving front
waypoint (eq 21) can ask for hundreds of m/s when a quencher's sector changes.  The velocity
equation is integrated exactly over a step with v_r held (zero-order hold): unconditionally stable.
"""
from __future__ import annotations

import math

from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["reference_velocity", "first_order_step", "zoh_gains"]


@njit(cache=True, inline="always")
def reference_velocity(px, py, prx, pry, vfx, vfy, V0, tau, v_max):
    """Eqs 6-7: v_r = V0 e / (tau + |e|) + v_ff, e = p_r - p, clipped to ``v_max``."""
    ex = prx - px
    ey = pry - py
    s = V0 / (tau + math.hypot(ex, ey))
    vrx = s * ex + vfx
    vry = s * ey + vfy
    sp = math.sqrt(vrx * vrx + vry * vry)
    if sp > v_max:                        # the airframe's limit
        f = v_max / sp
        vrx *= f
        vry *= f
    return vrx, vry


@njit(cache=True, inline="always")
def zoh_gains(lam, dt):
    """(e^{-lambda dt}, (1 - e^{-lambda dt}) / lambda): eq 5's exact step, once per period."""
    decay = math.exp(-lam * dt)
    return decay, (1.0 - decay) / lam


@njit(cache=True, inline="always")
def first_order_step(px, py, vx, vy, vrx, vry, dt, decay, gain):
    """Exact solution of eq 5 over ``dt`` with v_r constant (``zoh_gains``):

    v(t+dt) = v_r + (v - v_r) e^{-lambda dt}
    p(t+dt) = p + v_r dt + (v - v_r)(1 - e^{-lambda dt}) / lambda
    """
    dvx = vx - vrx
    dvy = vy - vry
    return (px + (vrx * dt + dvx * gain), py + (vry * dt + dvy * gain),
            vrx + dvx * decay, vry + dvy * decay)
