"""The resource policy: one layer, the same hooks for every method (issue 14, Must 4).

The paper's UAVs spray forever and never land; its conclusion names the next step: "The future
work focuses on the allocation of firefighting tasks considering resource availability and
target capacity."  From what the seam reports of each UAV (``water_kg``, ``battery_frac``,
``docked``) this module decides, every planner period and for every method alike (MSCIDC and the
four DFC baselines):

* who leaves, and when (``policy_update``): battery first (an empty battery loses the vehicle, an
  empty tank only a sprayer), ``f <= f_failsafe + f_reserve + E_go(d_base, m_water) / E_cap``,
  ``E_go = P(V0, m) d / V0`` at cruise speed from the world's power model (``energy_to``); water
  when the tank cannot feed one more planner period of spray, ``m_water < W_r dt``;
* where it goes: the nearest base / source (straight line); it holds on the site's centre,
  sprayer off, so the world docks it (docked 1 refill, 2 swap);
* when it is back: docked for its errand and freed again, or, for water, with a full tank; a UAV
  the autopilot took (docked 3) or that is down is away until it is given back.

The rules in full: docs/resources.md.

While a UAV is away the planners treat it exactly as a vehicle that does not answer (their
``alive`` masked by the policy): MSCIDC re-divides the front among the quenchers left (eq 18),
DFC's spacing law runs over the remaining members (2 pi / N with the new N).  What a UAV back
does and whom a method calls in is the planner's own rule (mscidc.py, baselines.py).  No method
sees anything the others do not: the same seam fields, the same sites, the same thresholds.

Compiled (numba), UAV by UAV, on two records: ``PolicyParams`` (sites, capacities, the power
model, its two constants) and ``PolicyState``; ``ResourcePolicyParams`` is the same knowledge as
read from the scenario.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass
from typing import Callable, NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from vehicle_sim.scenario import Scenario, ScenarioError  # noqa: E402
from vehicle_sim.world._kernels import power_w  # noqa: E402

__all__ = ["ON_DUTY", "WATER", "BATTERY", "AUTOPILOT", "DOWN", "ERRANDS",
           "DOCK_FREE", "DOCK_REFILL", "DOCK_SWAP", "DOCK_FAILSAFE", "DOCK_DOWN",
           "ResourcePolicyParams", "PolicyParams", "PolicyState", "policy_params", "policy_state",
           "nearest_site", "energy_to", "battery_need", "policy_update", "policy_events",
           "policy_command", "policy_params_from_scenario"]

# errands (PolicyState.errand)
ON_DUTY, WATER, BATTERY, AUTOPILOT, DOWN = 0, 1, 2, 3, 4
ERRANDS = ("on duty", "water", "battery", "autopilot", "down")
# the seam's docked codes (issue 14 contract, vehicle_sim/seam.py)
DOCK_FREE, DOCK_REFILL, DOCK_SWAP, DOCK_FAILSAFE, DOCK_DOWN = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class ResourcePolicyParams:
    """What the policy knows: the scenario's sites and capacities, and its own two constants."""
    dt: float                               # planner period, s
    cruise_speed_mps: float                 # V0
    tank_capacity_kg: float                 # inf without [water]
    spray_rate_kg_per_s: float              # W_r
    sources: np.ndarray                     # (n_s, 2) m, water sources
    bases: np.ndarray                       # (n_b, 2) m, battery bases
    battery_capacity_j: float               # inf without [battery]
    failsafe_frac: float                    # state of charge where the autopilot takes over
    battery_reserve_frac: float             # [resource_policy] battery_reserve_frac
    call_in_below_frac: float               # [resource_policy] call_in_below_frac
    power_w: Callable[[float, float], float] | None = None   # P(speed m/s, payload kg), W

    @property
    def water_limited(self) -> bool:
        return math.isfinite(self.tank_capacity_kg) and self.sources.shape[0] > 0

    @property
    def battery_limited(self) -> bool:
        return math.isfinite(self.battery_capacity_j) and self.bases.shape[0] > 0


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
    mass0: float                # the power model P(V, m), _PowerModel's fields: airframe kg ...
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


# the record of no policy (``policy_params(None)``): nobody limited, nobody leaves
_OFF = ResourcePolicyParams(1.0, 1.0, math.inf, 0.0, np.zeros((0, 2)), np.zeros((0, 2)), math.inf,
                            0.0, 0.0, 0.0)


def policy_params(rp) -> PolicyParams:
    """The record of a ``ResourcePolicyParams`` (None: the policy is off)."""
    on = rp is not None
    rp = rp if on else _OFF
    model = (1.0, 1.0, 0.0, 1.0, 0.0, 1.0) if rp.power_w is None else astuple(rp.power_w)
    f = np.ascontiguousarray
    return PolicyParams(on, float(rp.dt), float(rp.cruise_speed_mps),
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


@njit(cache=True, inline="always")
def nearest_site(x, y, sites):
    """The nearest of ``sites`` to (x, y): (index, distance); the first of equal ones."""
    best = -1
    d_best = np.inf
    for s in range(sites.shape[0]):
        d = math.hypot(x - sites[s, 0], y - sites[s, 1])
        if best < 0 or d < d_best:
            best = s
            d_best = d
    return best, d_best


@njit(cache=True, inline="always")
def energy_to(distance_m, water_kg, pp):
    """E_go = P(V0, m_airframe + m_water) d / V0, the energy of a flight at cruise speed."""
    P = power_w(pp.V0, pp.mass0 + water_kg, pp.disc, pp.drag, pp.eta, pp.avionics, pp.rho)
    return P * distance_m / pp.V0


@njit(cache=True, inline="always")
def battery_need(distance_m, water_kg, pp):
    """The charge a flight of d m needs: f_failsafe + f_reserve + E_go(d, m_water) / E_cap."""
    return pp.failsafe_frac + pp.reserve_frac + energy_to(distance_m, water_kg, pp) / pp.cap_j


@njit(cache=True, inline="always")
def _send(k, pol, sites, site, errand):
    pol.errand[k] = errand
    pol.target[k, 0] = sites[site, 0]
    pol.target[k, 1] = sites[site, 1]
    pol.docked_seen[k] = False


@njit(cache=True, inline="always")
def _errands_in_progress(k, pol, pp, taken, water, docked):
    """Phases 1-2: the autopilot or the world has the UAV; an errand docked for, then free."""
    if taken:
        pol.errand[k] = AUTOPILOT if docked == DOCK_FAILSAFE else DOWN
        pol.target[k] = np.nan
    e = pol.errand[k]
    if (e == WATER and docked == DOCK_REFILL) or (e == BATTERY and docked == DOCK_SWAP):
        pol.docked_seen[k] = True
    free = docked == DOCK_FREE
    done = free and ((e == WATER and (pol.docked_seen[k] or water >= pp.tank_kg))
                     or (e == BATTERY and pol.docked_seen[k]))
    if done or (e == AUTOPILOT and free and not taken):
        pol.errand[k] = ON_DUTY
        pol.target[k] = np.nan
        pol.docked_seen[k] = False


@njit(cache=True, inline="always")
def _departures(k, pol, pp, px, py, taken, water, frac, docked):
    """Phases 3-5: battery first, then a tank that cannot feed one more period of spray, then a
    water errand that would leave too little charge to reach a base with the tank full."""
    if taken:
        return
    w = water if np.isfinite(water) else 0.0
    e = pol.errand[k]
    duty = (e == ON_DUTY or e == WATER) and (docked == DOCK_FREE or docked == DOCK_REFILL)
    if pp.battery_limited and duty:
        site, dist = nearest_site(px, py, pp.bases)
        if frac <= battery_need(dist, w, pp):
            _send(k, pol, pp.bases, site, BATTERY)
    if not pp.water_limited or docked != DOCK_FREE:
        return
    if pol.errand[k] == ON_DUTY and water < pp.W_r * pp.dt:
        site, _ = nearest_site(px, py, pp.sources)
        _send(k, pol, pp.sources, site, WATER)
    if pp.battery_limited and pol.errand[k] == WATER:
        tx, ty = pol.target[k, 0], pol.target[k, 1]
        to_src = math.hypot(tx - px, ty - py)
        _, src_to_base = nearest_site(tx, ty, pp.bases)
        need = battery_need(to_src, w, pp) + energy_to(src_to_base, pp.tank_kg, pp) / pp.cap_j
        if frac <= need:
            site, _ = nearest_site(px, py, pp.bases)
            _send(k, pol, pp.bases, site, BATTERY)


@njit(cache=True)
def policy_update(pol, pp, t, p, alive, water, frac, docked, back):
    """This period's departures and returns.  Writes the UAVs back from an errand into ``back``
    (ascending) and returns how many."""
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


@njit(cache=True, inline="always")
def policy_events(pol, pp, obs, alive, back):
    """``policy_update`` on the planner's observation (``common.Seen``), then the planner's
    ``alive`` masked by the policy; returns how many UAVs are back (their indices in ``back``)."""
    nb = policy_update(pol, pp, obs.t, obs.p, obs.alive, obs.water_kg, obs.battery_frac,
                       obs.docked, back)
    for k in range(alive.shape[0]):                     # a UAV away does not answer
        alive[k] = alive[k] and pol.errand[k] == ON_DUTY
    return nb


@njit(cache=True)
def policy_command(pol, p_ref, v_ff, spray):
    """A UAV on an errand flies to its site and holds, sprayer off."""
    for k in range(p_ref.shape[0]):
        e = pol.errand[k]
        if e == WATER or e == BATTERY:
            p_ref[k, 0] = pol.target[k, 0]
            p_ref[k, 1] = pol.target[k, 1]
            v_ff[k] = 0.0
        if e != ON_DUTY:
            spray[k] = False


# -- the policy read from a scenario ------------------------------------------------------------
def policy_params_from_scenario(scn: Scenario, physics) -> ResourcePolicyParams | None:
    """The policy of ``scn``, or None without a ``[resource_policy]`` table (no policy: the
    planners ignore resources, the honest baseline of the contract).

    The sites and capacities are the world's (``scn.water``, ``scn.battery``, validated by the
    scenario loader), and so are the power model and the failsafe threshold: the first level
    whose action takes the vehicle (``low_frac`` unless its action is "none", then
    ``critical_frac``), since the policy must send a UAV home before the autopilot does;
    ``physics`` is the scenario's ``PhysicsParams`` (V0, W_r, dt)."""
    if "resource_policy" not in scn.data:
        return None
    pol = scn.section("resource_policy")
    water = getattr(scn, "water", None)
    battery = getattr(scn, "battery", None)
    if water is None and battery is None:
        raise ScenarioError(f"{scn.path}: [resource_policy]: needs a [water] or [battery] table "
                            "(nothing to manage)")
    cap_kg, sources = math.inf, np.zeros((0, 2))
    if water is not None:
        cap_kg = float(water.tank_capacity_kg)
        sources = np.array([[s.x_m, s.y_m] for s in water.sources], dtype=float).reshape(-1, 2)
    cap_j, bases, power, failsafe = math.inf, np.zeros((0, 2)), None, 0.0
    if battery is not None:
        cap_j = float(battery.capacity_j)
        bases = np.array([[b.x_m, b.y_m] for b in battery.bases], dtype=float).reshape(-1, 2)
        power = _PowerModel(battery.airframe_mass_kg, battery.rotor_disc_area_m2,
                            battery.drag_area_m2, battery.power_efficiency,
                            battery.avionics_power_w, battery.air_density_kg_per_m3)
        failsafe = battery.low_frac if battery.low_action != "none" else battery.critical_frac
    return ResourcePolicyParams(
        dt=physics.planner_dt_s,
        cruise_speed_mps=physics.cruise_speed_mps,
        tank_capacity_kg=cap_kg,
        spray_rate_kg_per_s=physics.quench_rate_m2ps * physics.critical_flow_rate,
        sources=sources,
        bases=bases,
        battery_capacity_j=cap_j,
        failsafe_frac=float(failsafe),
        battery_reserve_frac=pol.float("battery_reserve_frac", lo=0.0, hi=1.0),
        call_in_below_frac=pol.float("call_in_below_frac", lo=0.0, hi=1.0),
        power_w=power,
    )


@dataclass(frozen=True)
class _PowerModel:
    """P(speed, payload) of the world's power model (``vehicle_sim.world.power``, Stolaroff et al.
    2018) for the scenario's airframe: the planner computes the energy of a flight with the
    same model the world drains the battery with (picklable, for the experiment's workers)."""
    airframe_mass_kg: float
    disc_area_m2: float
    drag_area_m2: float
    efficiency: float
    avionics_w: float
    rho: float

    def __call__(self, speed_mps: float, payload_kg: float) -> float:
        from vehicle_sim.world.power import power_w
        return float(power_w(speed_mps, self.airframe_mass_kg + payload_kg, self.disc_area_m2,
                             self.drag_area_m2, self.efficiency, self.avionics_w, self.rho))
