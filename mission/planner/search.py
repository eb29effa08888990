"""Cooperative information-driven search (eqs 14-17) of one swarm.

    k*   = argmax_k dT_k/dt                                 (eq 14)
    Psi  ~ U(phi - phi0, phi + phi0)                        (eq 15)
    phi0 = K_phi / (1 + exp(-K_e T_s))                      (eq 16)
    p_r  = p^{k*} + L_s l [cos Psi, sin Psi]                (eq 17)

phi is k*'s heading (a random one when it is nearly still), or the repulsion leg's heading while
the swarm is repelled; l is a Levy leg while the swarm explores (T_s < xi, or repelled) and a
Brownian one while it exploits (``walks``).  Waypoints are folded into the area
(``swarm.reflect``) and kept together by local attraction (``swarm.attract``).

Three ways a swarm's members get waypoints (``[swarm] member_waypoints``): the whole swarm at
once (``swarm_waypoints``), each member on reaching its own, or the swarm's leg as k*'s waypoint
with the members free around it (both ``member_waypoints``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.common import heading_of  # noqa: E402
from mission.planner.swarm import FILL, attract, keep_in_projected_boundary, reflect  # noqa: E402
from mission.planner.walks import brownian_leg, levy_leg  # noqa: E402

__all__ = ["max_information_member", "max_temperature", "cone_half_angle", "search_angle",
           "search_waypoint", "search_heading", "leg", "swarm_waypoints", "member_waypoints",
           "SWARM", "PER_MEMBER", "LEADER"]

# [swarm] member_waypoints, as TickParams.member_waypoints codes
SWARM, PER_MEMBER, LEADER = 0, 1, 2
_LOG_MAX = 709.782712893384          # exp above this overflows: numba gives inf, Python raises


@njit(cache=True, inline="always")
def max_information_member(live, nl, dTdt):
    """Eq 14: the index (into ``live``) of k* = argmax_k dT_k/dt, the first of equal ones."""
    ks = 0
    for m in range(1, nl):
        if dTdt[live[m]] > dTdt[live[ks]]:
            ks = m
    return ks


@njit(cache=True, inline="always")
def max_temperature(live, nl, T):
    """T_s: the swarm's maximum excess temperature."""
    T_s = T[live[0]]
    for m in range(1, nl):
        if T[live[m]] > T_s:
            T_s = T[live[m]]
    return T_s


@njit(cache=True, inline="always")
def cone_half_angle(T_s, k_phi, k_e):
    """Eq 16: phi0 = K_phi / (1 + exp(-K_e T_s)).

    With K_e < 0, phi0 = K_phi / 2 when no heat is sensed (T_s = 0) and the cone narrows towards 0
    as the swarm's maximum excess temperature grows.  K_phi = 2 pi (the first reading) makes the
    no-heat cone a full circle, plain Levy, which Sec. III-A-1 names as the special case phi0 = pi;
    K_phi = pi (the second reading) keeps every waypoint "in the maximum information direction"
    (a positive component along it) even with no heat.
    """
    x = -k_e * T_s
    return k_phi / (1.0 + (math.exp(x) if x <= _LOG_MAX else math.inf))


@njit(cache=True, inline="always")
def search_angle(rng, phi, phi0):
    """Eq 15: Psi ~ U(phi - phi0, phi + phi0)."""
    return rng.uniform(phi - phi0, phi + phi0)


@njit(cache=True, inline="always")
def search_waypoint(px, py, step_m, l, psi, width, height):
    """Eq 17 from k*'s position (px, py), folded into the area."""
    r = step_m * l
    return reflect(px + r * math.cos(psi), width), reflect(py + r * math.sin(psi), height)


@njit(cache=True, inline="always")
def search_heading(live, nl, phi_repel, v, T, dTdt, rng, tp):
    """A swarm's search decision from its live members' sensing (Seen.v, T, dTdt):
    (index of k* in ``live``, phi, phi0, explore); ``phi_repel`` its repulsion leg's heading
    (Swarms.repel_phi, NaN for none)."""
    T_s = max_temperature(live, nl, T)
    ks = max_information_member(live, nl, dTdt)                        # eq 14
    k_star = live[ks]
    phi = heading_of(v[k_star, 0], v[k_star, 1], rng.uniform(-math.pi, math.pi))
    repel = not np.isnan(phi_repel)
    if repel:
        phi = phi_repel
    phi0 = cone_half_angle(max(T_s, 0.0), tp.k_phi, tp.k_e)            # eq 16
    return ks, phi, phi0, T_s < tp.xi_k or repel


@njit(cache=True, _nrt=False)
def leg(explore, rng, tp):
    """One leg: (l, L_s), Levy while exploring, Brownian while exploiting."""
    if explore:
        return levy_leg(rng, tp.levy_mu, tp.levy_max_leg), tp.levy_step_m
    return brownian_leg(rng, tp.brownian_abs), tp.brownian_step_m


@njit(cache=True, _nrt=False)
def swarm_waypoints(i, live, nl, repel_phi, replan, p, v, T, dTdt, wp, rng, tp, draws):
    """Eqs 14-17 for the whole swarm i (every heading drawn, then every leg), kept within
    FILL r_s of k*'s waypoint; returns the index of k* in ``live``.  ``draws``: a work array
    of 3 rows of n floats."""
    ks, phi, phi0, explore = search_heading(live, nl, repel_phi[i], v, T, dTdt, rng, tp)
    kx, ky = p[live[ks], 0], p[live[ks], 1]
    psi, x, y = draws[0], draws[1], draws[2]
    for m in range(nl):
        psi[m] = search_angle(rng, phi, phi0)                          # eq 15
    for m in range(nl):                                                # eq 17
        l, step = leg(explore, rng, tp)
        x[m], y[m] = search_waypoint(kx, ky, step, l, psi[m], tp.width_m, tp.height_m)
    cx, cy = x[ks], y[ks]
    for m in range(nl):                                                # local attraction
        ax, ay = attract(x[m], y[m], cx, cy, FILL * tp.swarm_radius_m)
        wp[live[m], 0] = reflect(ax, tp.width_m)
        wp[live[m], 1] = reflect(ay, tp.height_m)
    replan[i] = False
    return ks


@njit(cache=True, _nrt=False)
def member_waypoints(live, nl, due, phi_repel, cx, cy, p, v, T, dTdt, wp, rng, tp):
    """Eqs 14-17 for the members ``due``, from the current k*, each kept within FILL r_s of the
    swarm's destination (cx, cy) (Swarms.dest), or in the swarm's projected boundary when cx is
    NaN."""
    ks, phi, phi0, explore = search_heading(live, nl, phi_repel, v, T, dTdt, rng, tp)
    kx, ky = p[live[ks], 0], p[live[ks], 1]
    for k in due:
        psi = search_angle(rng, phi, phi0)                             # eq 15
        l, step = leg(explore, rng, tp)
        x, y = search_waypoint(kx, ky, step, l, psi, tp.width_m, tp.height_m)
        if np.isnan(cx):
            x, y = keep_in_projected_boundary(k, x, y, live, nl, wp, tp.swarm_radius_m)
        else:
            x, y = attract(x, y, cx, cy, FILL * tp.swarm_radius_m)
        wp[k, 0] = reflect(x, tp.width_m)
        wp[k, 1] = reflect(y, tp.height_m)
