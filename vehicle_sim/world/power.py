"""Electrical power of a multirotor in level flight: momentum theory with a power-transfer
efficiency, a parasitic-drag speed term and the mass on board (water included).

The model of Stolaroff et al. (2018), "Energy use and life cycle greenhouse gas emissions of
drones for commercial package delivery", Nature Communications 9:409 (Methods), for steady level
flight at airspeed V with total mass m:

    W   = m g                                           weight
    D   = 1/2 rho (C_D A) V^2                           parasitic drag of the body
    T   = sqrt(W^2 + D^2),  sin(alpha) = D / T          thrust balancing both; alpha: disc tilt
    v_i = T / (2 rho A sqrt((V cos alpha)^2 + (V sin alpha + v_i)^2))     Glauert induced velocity
    P   = T (V sin alpha + v_i) / eta + P_avionics

A is the total rotor disc area, eta the power-transfer efficiency (motors, ESCs and the rotor's
profile losses: at hover P = T^{3/2} / (eta sqrt(2 rho A)), so eta is the figure of merit times
the drive efficiency).  T V sin(alpha) = D V is the parasitic power, T v_i the induced power; at
hover (V = 0) v_i = sqrt(T / (2 rho A)), the ideal hover power of momentum theory.  Stolaroff et
al. write T = W + D; the vector sum used here is the same balance of forces for a tilted disc.

v_i is solved by ``NEWTON_STEPS`` Newton steps from the hover value (f(v) = v g(v) - v_h^2 is
increasing and convex and f(v_h) >= 0, so Newton converges monotonically from the right); the
count is fixed (the same operations whatever the speed).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["G", "NEWTON_STEPS", "power_w", "powers_into", "hover_power_w", "endurance_s"]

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


def endurance_s(spec, speed_mps: float = 0.0, payload_kg: float = 0.0) -> float:
    """Flight time [s] on a full battery of a ``resources.BatterySpec`` at a constant speed and
    payload (a figure for the docs and the scenario check, not used by the world)."""
    p = power_w(float(speed_mps), float(spec.airframe_mass_kg + payload_kg),
                spec.rotor_disc_area_m2, spec.drag_area_m2, spec.power_efficiency,
                spec.avionics_power_w,
                spec.air_density_kg_per_m3)
    return float(spec.capacity_j / p)
