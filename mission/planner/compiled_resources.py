"""The resource policy compiled (numba): ``mission.planner.resources.ResourcePolicy`` per UAV.

The readable policy decides for every UAV at once with NumPy masks; each of its phases touches
only the UAV's own row (its docked state, tank, charge, position), so the same rules applied UAV
by UAV, in the readable order of phases, give the same errands, targets and counters bit for bit
(tests/test_compiled_resources.py flies both side by side).  The planners' own resource rules
(who rejoins what, MSCIDC's call-in) are in ``mission.planner.compiled`` beside the ticks they
hook into.

Records (NamedTuples, fields named as in resources.py):
    PolicyParams  what the policy knows: sites, capacities, the power model, its two constants
    PolicyState   errand, target (n, 2), docked_seen, left, leave_time
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from vehicle_sim.world._kernels import power_w  # noqa: E402

__all__ = ["PolicyParams", "PolicyState", "policy_params", "policy_state", "policy_update",
           "policy_command", "ON_DUTY", "WATER", "BATTERY", "AUTOPILOT", "DOWN"]

# errands and the seam's docked codes (resources.py)
ON_DUTY, WATER, BATTERY, AUTOPILOT, DOWN = 0, 1, 2, 3, 4
DOCK_FREE, DOCK_REFILL, DOCK_SWAP, DOCK_FAILSAFE, DOCK_DOWN = 0, 1, 2, 3, 4


class PolicyParams(NamedTuple):
    on: bool                    # a [resource_policy] table: the policy flies
    dt: float                   # planner period, s
    V0: float                   # cruise speed, m/s
    tank_kg: float              # inf without [water]
    W_r: float                  # spray rate, kg/s
    sources: np.ndarray         # (n_s, 2) m
    bases: np.ndarray           # (n_b, 2) m
    cap_j: float                # battery capacity, J (inf without [battery])
    failsafe_frac: float
    reserve_frac: float
    call_in_frac: float
    mass0: float                # the power model P(V, m): airframe mass, kg
    disc: float
    drag: float
    eta: float
    avionics: float
    rho: float
    water_limited: bool
    battery_limited: bool


class PolicyState(NamedTuple):
    errand: np.ndarray          # (n,) int64, ON_DUTY ... DOWN
    target: np.ndarray          # (n, 2) the site an errand flies to
    docked_seen: np.ndarray     # (n,) bool: docked for the current errand
    left: np.ndarray            # (n,) int64: errands started
    leave_time: np.ndarray      # (n,) s


def policy_params(rp) -> PolicyParams:
    """The record of a ``ResourcePolicyParams`` (None: the policy is off)."""
    if rp is None:
        none = np.zeros((0, 2))
        return PolicyParams(False, 1.0, 1.0, math.inf, 0.0, none, none.copy(), math.inf, 0.0,
                            0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, False, False)
    pw = rp.power_w
    model = (1.0, 1.0, 0.0, 1.0, 0.0, 1.0) if pw is None else (
        pw.airframe_mass_kg, pw.disc_area_m2, pw.drag_area_m2, pw.efficiency, pw.avionics_w,
        pw.rho)
    f = np.ascontiguousarray
    return PolicyParams(True, float(rp.dt), float(rp.cruise_speed_mps),
                        float(rp.tank_capacity_kg), float(rp.spray_rate_kg_per_s),
                        f(rp.sources, dtype=float).reshape(-1, 2),
                        f(rp.bases, dtype=float).reshape(-1, 2), float(rp.battery_capacity_j),
                        float(rp.failsafe_frac), float(rp.battery_reserve_frac),
                        float(rp.call_in_below_frac), *map(float, model),
                        bool(rp.water_limited), bool(rp.battery_limited))


def policy_state(n: int) -> PolicyState:
    return PolicyState(np.full(n, ON_DUTY, dtype=np.int64), np.full((n, 2), np.nan),
                       np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.int64),
                       np.full(n, np.nan))


@njit(cache=True)
def nearest_site(x, y, sites):
    """resources.nearest_site for one position: (index, distance); the first of equal ones."""
    best = -1
    d_best = np.inf
    for s in range(sites.shape[0]):
        d = math.hypot(x - sites[s, 0], y - sites[s, 1])
        if best < 0 or d < d_best:
            best = s
            d_best = d
    return best, d_best


@njit(cache=True)
def energy_to(distance_m, water_kg, pp):
    """E_go = P(V0, m_airframe + m_water) d / V0 (resources.energy_to)."""
    P = power_w(pp.V0, pp.mass0 + water_kg, pp.disc, pp.drag, pp.eta, pp.avionics, pp.rho)
    return P * distance_m / pp.V0


@njit(cache=True)
def battery_need(distance_m, water_kg, pp):
    """f_failsafe + f_reserve + E_go(d, m_water) / E_cap (ResourcePolicy._battery_need)."""
    return pp.failsafe_frac + pp.reserve_frac + energy_to(distance_m, water_kg, pp) / pp.cap_j


@njit(cache=True)
def _send(k, pol, sites, site, errand):
    pol.errand[k] = errand
    pol.target[k, 0] = sites[site, 0]
    pol.target[k, 1] = sites[site, 1]
    pol.docked_seen[k] = False


@njit(cache=True)
def _errands_in_progress(k, pol, pp, taken, water, docked):
    """Phases 1-2: the autopilot or the world has the UAV; an errand docked for, then free."""
    if taken:
        pol.errand[k] = AUTOPILOT if docked == DOCK_FAILSAFE else DOWN
        pol.target[k, 0] = np.nan
        pol.target[k, 1] = np.nan
    e = pol.errand[k]
    if (e == WATER and docked == DOCK_REFILL) or (e == BATTERY and docked == DOCK_SWAP):
        pol.docked_seen[k] = True
    free = docked == DOCK_FREE
    done = free and ((e == WATER and (pol.docked_seen[k] or water >= pp.tank_kg))
                     or (e == BATTERY and pol.docked_seen[k]))
    if done or (e == AUTOPILOT and free and not taken):
        pol.errand[k] = ON_DUTY
        pol.target[k, 0] = np.nan
        pol.target[k, 1] = np.nan
        pol.docked_seen[k] = False


@njit(cache=True)
def _departures(k, pol, pp, px, py, taken, water, frac, docked):
    """Phases 3-5: battery first, then a tank that cannot feed one more period of spray, then a
    water errand that would leave too little charge to reach a base with the tank full."""
    w = water if np.isfinite(water) else 0.0
    e = pol.errand[k]
    duty = (e == ON_DUTY or e == WATER) and (docked == DOCK_FREE or docked == DOCK_REFILL)
    if pp.battery_limited and duty and not taken:
        site, dist = nearest_site(px, py, pp.bases)
        if frac <= battery_need(dist, w, pp):
            _send(k, pol, pp.bases, site, BATTERY)
    free = docked == DOCK_FREE
    if pp.water_limited and pol.errand[k] == ON_DUTY and free and not taken and \
            water < pp.W_r * pp.dt:
        site, _ = nearest_site(px, py, pp.sources)
        _send(k, pol, pp.sources, site, WATER)
    if pp.water_limited and pp.battery_limited and pol.errand[k] == WATER and free and \
            not taken:
        tx, ty = pol.target[k, 0], pol.target[k, 1]
        to_src = math.hypot(tx - px, ty - py)
        _, src_to_base = nearest_site(tx, ty, pp.bases)
        need = battery_need(to_src, w, pp) + energy_to(src_to_base, pp.tank_kg, pp) / pp.cap_j
        if frac <= need:
            site, _ = nearest_site(px, py, pp.bases)
            _send(k, pol, pp.bases, site, BATTERY)


@njit(cache=True)
def policy_update(pol, pp, t, p, alive, water, frac, docked, back):
    """ResourcePolicy.update: this period's departures and returns.  Writes the UAVs back from
    an errand into ``back`` (ascending) and returns how many."""
    nb = 0
    for k in range(p.shape[0]):
        before = pol.errand[k]
        dk = docked[k]
        taken = dk == DOCK_FAILSAFE or dk == DOCK_DOWN or not alive[k]
        _errands_in_progress(k, pol, pp, taken, water[k], dk)
        _departures(k, pol, pp, p[k, 0], p[k, 1], taken, water[k], frac[k], dk)
        e = pol.errand[k]
        if (e == WATER and before != WATER) or (e == BATTERY and before != BATTERY):
            pol.left[k] += 1
        if before == ON_DUTY and e != ON_DUTY:
            pol.leave_time[k] = t
        if before != ON_DUTY and e == ON_DUTY:
            back[nb] = k
            nb += 1
    return nb


@njit(cache=True)
def on_duty_only(pol, alive):
    """The planners' ``alive`` masked by the policy: a UAV away does not answer."""
    for k in range(alive.shape[0]):
        alive[k] = alive[k] and pol.errand[k] == ON_DUTY


@njit(cache=True)
def policy_command(pol, p_ref, v_ff, spray):
    """ResourcePolicy.command: a UAV on an errand flies to its site and holds, sprayer off."""
    for k in range(p_ref.shape[0]):
        e = pol.errand[k]
        if e == WATER or e == BATTERY:
            p_ref[k, 0] = pol.target[k, 0]
            p_ref[k, 1] = pol.target[k, 1]
            v_ff[k, 0] = 0.0
            v_ff[k, 1] = 0.0
        if e != ON_DUTY:
            spray[k] = False
