"""Cooperative information-driven search (eqs 14-17)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["max_information_member", "cone_half_angle", "search_angles", "search_waypoints"]


def max_information_member(dTdt: np.ndarray) -> int:
    """Eq 14: k* = argmax_k dT_k/dt (index into the swarm's members)."""
    return int(np.argmax(dTdt))


def cone_half_angle(T_s: float, k_phi: float, k_e: float) -> float:
    """Eq 16: phi0 = K_phi / (1 + exp(-K_e T_s)).

    With K_e < 0, phi0 = K_phi / 2 when no heat is sensed (T_s = 0) and the cone narrows towards 0
    as the swarm's maximum excess temperature grows.  K_phi = 2 pi (the first reading) makes the
    no-heat cone a full circle, plain Levy, which Sec. III-A-1 names as the special case phi0 = pi;
    K_phi = pi (the second reading) keeps every waypoint "in the maximum information direction"
    (a positive component along it) even with no heat.
    """
    try:
        e = math.exp(-k_e * T_s)                     # libm, as the compiled planner
    except OverflowError:                            # numba's exp gives inf there: phi0 = 0
        e = math.inf
    return k_phi / (1.0 + e)


def search_angles(rng: np.random.Generator, phi: float, phi0: float, size: int) -> np.ndarray:
    """Eq 15: Psi ~ U(phi - phi0, phi + phi0)."""
    return rng.uniform(phi - phi0, phi + phi0, size)


def search_waypoints(p_kstar: np.ndarray, step_m: float, legs: np.ndarray,
                     psi: np.ndarray) -> np.ndarray:
    """Eq 17: p_r^k = p^{k*} + L_s l^k [cos Psi^k, sin Psi^k]."""
    r = step_m * legs
    out = np.empty((psi.shape[0], 2))
    out[:, 0] = p_kstar[0] + r * np.cos(psi)
    out[:, 1] = p_kstar[1] + r * np.sin(psi)
    return out
