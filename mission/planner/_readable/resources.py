"""The resource policy: one layer, the same hooks for every method (issue 14, Must 4).

The paper's UAVs spray forever and never land; its conclusion names the next step: "The future
work focuses on the allocation of firefighting tasks considering resource availability and
target capacity."  This module decides, for every method alike (MSCIDC and the four DFC
baselines), from what the seam reports of each UAV (``water_kg``, ``battery_frac``, ``docked``):

* **who leaves, and when** (``ResourcePolicy.update``), checked every planner period:
  - *battery* (first: an empty battery loses the vehicle, an empty tank only a sprayer): a UAV
    leaves for a base when its charge would no longer bring it there above the autopilot's
    failsafe threshold with the documented reserve,
    ``f <= f_failsafe + E_go(d_base, m_water) / E_cap + f_reserve``, ``E_go = P(V0, m) d / V0``
    the energy of the flight at cruise speed from the scenario's power model (``energy_to``);
  - *water*: a UAV leaves for a source when its tank cannot feed one more planner period of
    spraying, ``m_water < W_r dt`` (an empty tank "sprays nothing", the world's rule);
* **where it goes**: the nearest base / source (straight line, the frame the planner flies in);
  it holds on the site's centre (p_ref there, no feed-forward, sprayer off) so the world docks
  it (docked 1 refill, 2 swap);
* **when it is back**: once the world has docked it for that errand and freed it again
  (``docked`` back to 0 after 1 or 2), or, on a water errand, its tank is full;
* **a UAV the autopilot took** (``docked`` 3, the failsafe) or that is down (4, or not alive) is
  away from the mission until the autopilot gives it back (docked 0 again).

While a UAV is away the planners treat it exactly as a vehicle that does not answer (their
``alive`` masked by ``on_duty``): MSCIDC re-divides the front among the quenchers left (eq 18's
equal-area sectors re-assigned, ``MSCIDCPlanner._drop_lost_vehicles``), DFC's spacing law runs
over the remaining members (2 pi / N with the new N).  What each method does when a UAV comes
back (it rejoins its swarm or its fire) and whom it calls in while members are away is the
planner's own rule (mscidc.py, baselines.py; docs/resources.md).  No method sees anything the
others do not: the same seam fields, the same sites, the same thresholds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vehicle_sim.scenario import Scenario, ScenarioError

__all__ = ["ON_DUTY", "WATER", "BATTERY", "AUTOPILOT", "DOWN", "ERRANDS",
           "DOCK_FREE", "DOCK_REFILL", "DOCK_SWAP", "DOCK_FAILSAFE", "DOCK_DOWN",
           "ResourcePolicyParams", "ResourcePolicy", "nearest_site", "energy_to",
           "policy_params_from_scenario"]

# errands (ResourcePolicy.errand)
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


def nearest_site(p: np.ndarray, sites: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For positions ``p`` (n, 2): (index of the nearest site, distance to it, m)."""
    d = np.hypot(p[:, None, 0] - sites[None, :, 0], p[:, None, 1] - sites[None, :, 1])
    i = np.argmin(d, axis=1)
    return i, d[np.arange(p.shape[0]), i]


def energy_to(distance_m: np.ndarray, water_kg: np.ndarray, prm: ResourcePolicyParams) -> np.ndarray:
    """E_go: energy (J) to fly ``distance_m`` at cruise speed V0 carrying ``water_kg``,
    P(V0, m) d / V0 with the scenario's power model (no wind term: the planner does not know
    the wind any better than the paper's planners know the fire's spread rate)."""
    if prm.power_w is None:
        raise ValueError("energy_to: the policy has no power model (scenario without [battery])")
    v0 = prm.cruise_speed_mps
    power = np.array([prm.power_w(v0, float(m)) for m in np.atleast_1d(water_kg)])
    return power * np.asarray(distance_m, dtype=float) / v0


class ResourcePolicy:
    """Per-UAV errands.  ``update`` once per planner period (before the planner plans), then
    ``command`` (after it) overwrites the commands of the UAVs that are away."""

    def __init__(self, prm: ResourcePolicyParams, n: int):
        self.prm = prm
        self.n = n
        self.errand = np.full(n, ON_DUTY, dtype=np.int64)
        self.target = np.full((n, 2), np.nan)
        self.docked_seen = np.zeros(n, dtype=bool)     # docked for the current errand
        self.left = np.zeros(n, dtype=np.int64)         # errands started, per UAV
        self.leave_time = np.full(n, np.nan)

    @property
    def on_duty(self) -> np.ndarray:
        return self.errand == ON_DUTY

    def update_from(self, obs) -> np.ndarray:
        """``update`` on the seam's Observation (every method calls it so, once per tick);
        returns the UAVs back from an errand this period."""
        _, back = self.update(obs.t, obs.p, obs.alive, getattr(obs, "water_kg", None),
                              getattr(obs, "battery_frac", None), getattr(obs, "docked", None))
        return back

    def update(self, t: float, p: np.ndarray, alive: np.ndarray, water_kg, battery_frac,
               docked) -> tuple[np.ndarray, np.ndarray]:
        """Decide this period's departures and returns; returns (left, back) as index arrays.

        ``water_kg``, ``battery_frac``, ``docked``: the seam's arrays (None = feature off)."""
        prm = self.prm
        n = self.n
        docked = np.zeros(n, dtype=np.int64) if docked is None else np.asarray(docked, dtype=np.int64)
        water = np.full(n, np.inf) if water_kg is None else np.asarray(water_kg, dtype=float)
        frac = np.ones(n) if battery_frac is None else np.asarray(battery_frac, dtype=float)
        before = self.errand.copy()
        # -- the autopilot or the world has the UAV: away until it is given back -----------------
        taken = (docked == DOCK_FAILSAFE) | (docked == DOCK_DOWN) | ~np.asarray(alive, dtype=bool)
        self.errand[taken] = np.where(docked[taken] == DOCK_FAILSAFE, AUTOPILOT, DOWN)
        self.target[taken] = np.nan
        # -- errands in progress: docked for them, then free again -------------------------------
        on_water = self.errand == WATER
        on_batt = self.errand == BATTERY
        self.docked_seen |= (on_water & (docked == DOCK_REFILL)) | (on_batt & (docked == DOCK_SWAP))
        free = docked == DOCK_FREE
        done = free & ((on_water & (self.docked_seen | (water >= prm.tank_capacity_kg)))
                       | (on_batt & self.docked_seen))
        back_from_autopilot = (self.errand == AUTOPILOT) & free & ~taken
        finished = done | back_from_autopilot
        self.errand[finished] = ON_DUTY
        self.target[finished] = np.nan
        self.docked_seen[finished] = False
        # -- departures: battery first (an empty battery loses the vehicle) ----------------------
        # checked also while refilling (docked 1: flying off ends the refill), so a UAV the refill
        # made heavier is sent to the base in time
        duty = (self.errand == ON_DUTY) | (self.errand == WATER)
        duty &= ((docked == DOCK_FREE) | (docked == DOCK_REFILL)) & ~taken
        if prm.battery_limited and duty.any():
            k = np.flatnonzero(duty)
            site, dist = nearest_site(p[k], prm.bases)
            go = frac[k] <= self._battery_need(dist, np.where(np.isfinite(water[k]), water[k], 0.0))
            self._send_to_base(k[go], site[go])
        # -- water: a tank that cannot feed one more period of spray --------------------------
        duty = (self.errand == ON_DUTY) & free & ~taken
        if prm.water_limited and duty.any():
            k = np.flatnonzero(duty & (water < prm.spray_rate_kg_per_s * prm.dt))
            if k.size:
                site, _ = nearest_site(p[k], prm.sources)
                self.errand[k] = WATER
                self.target[k] = prm.sources[site]
                self.docked_seen[k] = False
        # -- a water errand must leave enough battery to reach a base from the source with the
        #    tank full; if not, the battery comes first
        if prm.water_limited and prm.battery_limited:
            k = np.flatnonzero((self.errand == WATER) & (docked == DOCK_FREE) & ~taken)
            if k.size:
                to_src = np.hypot(*(self.target[k] - p[k]).T)
                b_site, src_to_base = nearest_site(self.target[k], prm.bases)
                need = self._battery_need(to_src, np.where(np.isfinite(water[k]), water[k], 0.0)) \
                    + energy_to(src_to_base, np.full(k.size, prm.tank_capacity_kg), prm) / prm.battery_capacity_j
                go = frac[k] <= need
                if go.any():
                    site, _ = nearest_site(p[k[go]], prm.bases)
                    self._send_to_base(k[go], site)
        left = np.flatnonzero((before == ON_DUTY) & (self.errand != ON_DUTY))
        back = np.flatnonzero((before != ON_DUTY) & (self.errand == ON_DUTY))
        self.left[np.flatnonzero((self.errand == WATER) & (before != WATER))] += 1
        self.left[np.flatnonzero((self.errand == BATTERY) & (before != BATTERY))] += 1
        self.leave_time[left] = t
        return left, back

    def _battery_need(self, distance_m: np.ndarray, water_kg: np.ndarray) -> np.ndarray:
        """The state of charge below which a UAV ``distance_m`` from a base leaves for it:
        failsafe threshold + reserve + E_go(d, m_water) / E_cap."""
        prm = self.prm
        return prm.failsafe_frac + prm.battery_reserve_frac + \
            energy_to(distance_m, water_kg, prm) / prm.battery_capacity_j

    def _send_to_base(self, k: np.ndarray, site: np.ndarray) -> None:
        self.errand[k] = BATTERY
        self.target[k] = self.prm.bases[site]
        self.docked_seen[k] = False

    def command(self, cmd) -> None:
        """Fly every UAV on an errand to its site and hold there, sprayer off."""
        away = np.flatnonzero((self.errand == WATER) | (self.errand == BATTERY))
        if away.size:
            cmd.p_ref[away] = self.target[away]
            cmd.v_ff[away] = 0.0
        off = np.flatnonzero(self.errand != ON_DUTY)
        cmd.spray[off] = False


def policy_params_from_scenario(scn: Scenario, physics, power_w=None,
                                failsafe_frac: float | None = None) -> ResourcePolicyParams | None:
    """The policy of ``scn``, or None without a ``[resource_policy]`` table (no policy: the
    planners ignore resources, the honest baseline of the contract).

    The sites and capacities are the world's (``scn.water``, ``scn.battery``, validated by the
    scenario loader); ``power_w`` and ``failsafe_frac`` come from the world's battery model
    (``battery_model``); ``physics`` is the scenario's ``PhysicsParams`` (V0, W_r, dt)."""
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
    cap_j, bases = math.inf, np.zeros((0, 2))
    if battery is not None:
        cap_j = float(battery.capacity_j)
        bases = np.array([[b.x_m, b.y_m] for b in battery.bases], dtype=float).reshape(-1, 2)
        if power_w is None or failsafe_frac is None:
            raise ScenarioError(f"{scn.path}: [resource_policy]: a battery policy needs the "
                                "world's power model and failsafe threshold")
    return ResourcePolicyParams(
        dt=physics.planner_dt_s,
        cruise_speed_mps=physics.cruise_speed_mps,
        tank_capacity_kg=cap_kg,
        spray_rate_kg_per_s=physics.quench_rate_m2ps * physics.critical_flow_rate,
        sources=sources,
        bases=bases,
        battery_capacity_j=cap_j,
        failsafe_frac=0.0 if failsafe_frac is None else float(failsafe_frac),
        battery_reserve_frac=pol.float("battery_reserve_frac", lo=0.0, hi=1.0),
        call_in_below_frac=pol.float("call_in_below_frac", lo=0.0, hi=1.0),
        power_w=power_w,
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


def battery_model(scn: Scenario):
    """(P(speed, payload) in W, failsafe state of charge) of the world's battery model, or
    (None, None) without ``[battery]``.  The failsafe threshold is the first level whose
    action takes the vehicle (``low_frac`` unless its action is "none", then
    ``critical_frac``): the policy must send a UAV home before the autopilot does."""
    spec = getattr(scn, "battery", None)
    if spec is None:
        return None, None
    power = _PowerModel(spec.airframe_mass_kg, spec.rotor_disc_area_m2, spec.drag_area_m2,
                        spec.power_efficiency, spec.avionics_power_w, spec.air_density_kg_per_m3)
    frac = spec.low_frac if spec.low_action != "none" else spec.critical_frac
    return power, frac
