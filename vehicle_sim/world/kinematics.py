"""UAV kinematic model (eqs 5-7): a first-order velocity response with position-to-velocity
reference feedback.

    p_dot = v                                              (eq 5)
    v_dot = -lambda v + lambda v_r
    v_r   = V0 e / (tau + |e|) + p_r_dot,   e = p_r - p      (eqs 6-7)

clipped to the airframe's maximum horizontal speed V_max (|v_r| <= V_max, direction kept), as an
autopilot clips its velocity setpoint (PX4: MPC_XY_VEL_MAX).  The paper's model has no limit, and
the feed-forward p_r_dot of the moving front waypoint (eq 21) can ask for hundreds of m/s when a
quencher's sector changes; below V_max the model is eqs 5-7 exactly.

The velocity equation is integrated exactly over a step with v_r held (zero-order hold), so the
velocity response is unconditionally stable and matches the analytic first-order solution.
"""
from __future__ import annotations

import numpy as np

__all__ = ["reference_velocity", "first_order_step"]


def reference_velocity(p: np.ndarray, p_ref: np.ndarray, v_ff: np.ndarray,
                       V0: float, tau: float, v_max: float = np.inf) -> np.ndarray:
    """Eqs 6-7 for arrays of shape (n, 2): ``V0 e / (tau + |e|) + v_ff``, clipped to ``v_max``."""
    e = p_ref - p
    norm = np.sqrt(e[:, 0] ** 2 + e[:, 1] ** 2)
    v_r = V0 * e / (tau + norm)[:, None] + v_ff
    speed = np.sqrt(v_r[:, 0] * v_r[:, 0] + v_r[:, 1] * v_r[:, 1])
    scale = np.where(speed > v_max, v_max / np.where(speed > 0.0, speed, 1.0), 1.0)
    return v_r * scale[:, None]


def first_order_step(p: np.ndarray, v: np.ndarray, v_r: np.ndarray, lam: float,
                     dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact solution of eq 5 over ``dt`` with ``v_r`` constant.

    v(t+dt) = v_r + (v - v_r) e^{-lambda dt}
    p(t+dt) = p + v_r dt + (v - v_r)(1 - e^{-lambda dt}) / lambda
    """
    k = np.exp(-lam * dt)
    dv = v - v_r
    return p + v_r * dt + dv * ((1.0 - k) / lam), v_r + dv * k
