"""Electrical power of a multirotor in level flight at airspeed V with total mass m (water on
board): Stolaroff et al. (2018), Nature Communications 9:409 (Methods); docs/parameters.md, "The
power model", gives its derivation and figures.

    W = m g,   D = 1/2 rho (C_D A) V^2,   T = sqrt(W^2 + D^2),   sin(alpha) = D / T
    v_i = T / (2 rho A sqrt((V cos alpha)^2 + (V sin alpha + v_i)^2))     Glauert induced velocity
    P   = T (V sin alpha + v_i) / eta + P_avionics

A: total rotor disc area; eta: power-transfer efficiency (figure of merit times drive efficiency).
Stolaroff et al. write T = W + D; the vector sum is the same balance for a tilted disc.  v_i takes
``NEWTON_STEPS`` Newton steps from the hover value (f(v) = v g(v) - v_h^2 is increasing and convex
and f(v_h) >= 0: monotone convergence from the right), a fixed count (the same operations at any
speed).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["G", "NEWTON_STEPS", "power_w", "powers_into", "hover_power_w"]

G = 9.80665           # m/s^2, standard gravity
NEWTON_STEPS = 6


@njit(cache=True, inline="always")
def _power(V, m, disc_area_m2, drag_area_m2, efficiency, avionics_w, rho):
    """The model (module docstring) at speed V with m kg on board: ``power_w``'s body, inlined
    into its two entry points."""
    W = m * G
    D = 0.5 * rho * drag_area_m2 * V * V
    T = math.sqrt(W * W + D * D)
    sin_a = D / T
    cos_a = W / T
    u = V * cos_a                      # airflow parallel to the disc
    w = V * sin_a                      # airflow through the disc
    vh2 = T / (2.0 * rho * disc_area_m2)
    vi = math.sqrt(vh2)
    for _ in range(NEWTON_STEPS):
        s = w + vi
        g = math.sqrt(u * u + s * s)
        f = vi * g - vh2
        df = g + vi * s / g
        vi = vi - f / df
    return T * (w + vi) / efficiency + avionics_w


@njit(cache=True)
def power_w(V, m, disc_area_m2, drag_area_m2, efficiency, avionics_w, rho):
    """Electrical power [W] at horizontal speed ``V`` with ``m`` kg on board (scalars; the
    SITL's BATTERY_STATUS current and the resource policy's energy estimates call this, the
    world's battery drain ``powers_into``: the same operations)."""
    return _power(V, m, disc_area_m2, drag_area_m2, efficiency, avionics_w, rho)


# error_model="numpy": no zero-division branches (T, g and the efficiency are > 0), so LLVM
# vectorises the loop (AVX: 4-8 vehicles per instruction, the Newton steps' sqrt and divisions
# correctly rounded as in the scalar code: the same bits, tests/test_resources.py).
@njit(cache=True, _nrt=False, error_model="numpy")
def powers_into(V, m, disc_area_m2, drag_area_m2, efficiency, avionics_w, rho, out):
    """``power_w`` of every vehicle, speeds ``V`` and masses ``m`` (n,), into ``out`` (n,)."""
    for i in range(V.shape[0]):
        out[i] = _power(V[i], m[i], disc_area_m2, drag_area_m2, efficiency, avionics_w, rho)


def hover_power_w(mass_kg, disc_area_m2: float, efficiency: float, avionics_w: float,
                  rho: float):
    """P at V = 0 in closed form: (m g)^{3/2} / (eta sqrt(2 rho A)) + P_avionics."""
    T = np.asarray(mass_kg, dtype=float) * G
    return T * np.sqrt(T / (2.0 * rho * disc_area_m2)) / efficiency + avionics_w

