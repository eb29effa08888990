"""The simulated world: fires and vehicles stepped together, Gymnasium style.

``reset(positions, rng)`` returns the first observation; ``step(commands)`` holds the commands for
one planner period (``planner_dt_s``), integrates the physics in ``physics_dt_s`` sub-steps and
returns the next observation.  State lives in arrays (one row per vehicle / fire).
"""
from __future__ import annotations

import numpy as np

from vehicle_sim.world import _kernels
from vehicle_sim.world.ellipse import signed_distance_to_front
from vehicle_sim.world.fire import make_fire_field
from vehicle_sim.world.kinematics import first_order_step, reference_velocity
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.world import resources as res
from vehicle_sim.world.power import power_w
from vehicle_sim.scenario import Scenario
from vehicle_sim.seam import Commands, Observation
from vehicle_sim.world.sensors import detection_probability, excess_temperature

__all__ = ["World", "spray_coverage"]


def spray_coverage(t_angles: np.ndarray, perimeter_m: float, swath_m: float) -> float:
    """Length of fire front covered by the union of the sprayers' swaths.

    Each sprayer covers an arc of ``swath_m`` centred on its nearest front point (parametric angle
    mapped linearly to arc length).  Overlapping swaths waste water: the quench rate of a fire is
    ``r_q * coverage / swath`` rather than ``N r_q``.
    """
    n = t_angles.shape[0]
    if n == 0:
        return 0.0
    if n == 1:
        return min(swath_m, perimeter_m)
    s = np.sort(t_angles % (2 * np.pi)) * (perimeter_m / (2 * np.pi))
    gaps = np.diff(np.concatenate([s, s[:1] + perimeter_m]))
    return float(np.minimum(gaps, swath_m).sum())


class World:
    """``backend="numba"`` (default) runs the compiled kernels of ``_kernels``; ``"numpy"`` is the
    straightforward reference implementation the kernels are tested against.

    Resources (issue 14; on when the scenario has ``[water]`` or ``[battery]``,
    ``vehicle_sim.world.resources``), per vehicle: ``water_kg`` (inf without [water]), ``battery_j``
    (inf without [battery]), ``battery_frac``, ``docked`` (int8, resources.FREE ... DOWN), the
    counters ``refills``, ``swaps``, ``failsafes`` and ``home`` (where an RTL returns to: the
    start position, or where the SITL vehicle armed).  Per physics step (``_kernels.advance_resources``,
    ``_advance_numpy_resources``):
    * spraying takes W_r kg/s from the tank; an empty tank sprays nothing;
    * a free vehicle that holds (speed < ``[battery] hold_speed_mps``) inside a base's radius with
      a battery not full is swapped: docked = SWAPPING for ``swap_time_s`` (it does not move, its
      setpoints are ignored), then the battery is full and it is free; once per visit: it is
      not swapped again before it has left every base's radius (its fresh battery drains at once
      while it hovers there, and a crew does not swap a fresh battery);
    * a free vehicle that holds (speed < ``[water] hold_speed_mps``) inside a source's radius with
      a tank not full, not spraying, refills (docked = REFILLING) at the source's rate (or from
      its level to full in ``refill_time_s``) until full, then it is free; moving away, or
      spraying, ends the refill;
    * the battery drains at ``power.power_w(|v|, airframe + water on board)`` except while
      swapping or down (or, in the SITL, with the motors off: ``motors_on``); empty = DOWN
      (stops where it is);
    * the state of charge below ``low_frac`` / ``critical_frac``: that level's action (once per
      level and battery): "rtl" flies home (spray off, setpoints ignored) and lands within
      ``rtl_acceptance_radius_m`` of it, "land" lands where it is; a landing lasts
      altitude / ``land_speed_mps``, then the vehicle is DOWN.  The failsafe is final: the
      mission layer never commands a vehicle out of it (docs/sitl.md).
    """

    def __init__(self, scenario: Scenario, params: PhysicsParams, n_vehicles: int,
                 backend: str = "numba"):
        if backend not in ("numba", "numpy"):
            raise ValueError(f"World backend must be 'numba' or 'numpy', got {backend!r}")
        self.backend = backend
        self.scenario = scenario
        self.params = params
        self.n = int(n_vehicles)
        self.fires = make_fire_field(scenario, params)
        self.t = 0.0
        self.p = np.zeros((self.n, 2))
        self.v = np.zeros((self.n, 2))
        self.alive = np.ones(self.n, dtype=bool)
        self.spraying = np.zeros(self.n, dtype=bool)
        self.water_used_kg = np.zeros(self.n)
        self._rng: np.random.Generator | None = None
        self._T_clean = np.zeros(self.n)
        self.water_spec = scenario.water
        self.battery_spec = scenario.battery
        self.resources_on = self.water_spec is not None or self.battery_spec is not None
        self._reset_resources()

    # -- Gymnasium-style API -------------------------------------------------------------------
    def reset(self, positions: np.ndarray, rng: np.random.Generator) -> Observation:
        self.fires = make_fire_field(self.scenario, self.params)
        self.t = 0.0
        self._k = 0
        self.p = np.array(positions, dtype=float).reshape(self.n, 2)
        self.v = np.zeros((self.n, 2))
        self.alive = np.ones(self.n, dtype=bool)
        self.spraying = np.zeros(self.n, dtype=bool)
        self.water_used_kg = np.zeros(self.n)
        self._reset_resources()
        self._rng = rng
        if self.backend == "numba":
            self._T_clean = np.empty(self.n)
            d = self._clean_temperature_numba(self._T_clean)
            return self._observe_numba(d, np.zeros(self.n))
        d, _ = self._front_distance(self.p)
        self._T_clean = self._temperature(d)
        return self._observe(d, dTdt_clean=np.zeros(self.n))

    def step(self, cmd: Commands) -> Observation:
        prm = self.params
        spray = np.asarray(cmd.spray, dtype=bool) & self.alive
        self.spraying = spray
        p_ref = np.ascontiguousarray(cmd.p_ref, dtype=float)
        v_ff = np.ascontiguousarray(cmd.v_ff, dtype=float)
        if self.resources_on:
            self._advance_resources(p_ref, v_ff, spray)
        elif self.backend == "numba" and self.fires.moving:
            self._k = self._advance_wind_numba(p_ref, v_ff, spray)
            self.t = self._k * prm.physics_dt_s
        elif self.backend == "numba":
            f = self.fires
            self._k = _kernels.advance(
                self.p, self.v, p_ref, v_ff, spray, self.alive, f.centres, f.a, f.b, f.burning,
                f.peak_area, f.out_time, self._k, prm.substeps, prm.physics_dt_s,
                prm.cruise_speed_mps, prm.tau_m, prm.lam, prm.spread_rate_mps,
                prm.quench_rate_m2ps, prm.spray_swath_m, prm.spray_range_m, prm.max_speed_mps,
                prm.spread_under_spray)
            self.t = self._k * prm.physics_dt_s
        else:
            self._advance_numpy(p_ref, v_ff, spray)
        if not self.resources_on:
            self.water_used_kg += spray * prm.planner_dt_s * self._water_rate()
        if self.backend == "numba":
            T_clean = np.empty(self.n)
            d = self._clean_temperature_numba(T_clean)
            dTdt = (T_clean - self._T_clean) / prm.planner_dt_s
            self._T_clean = T_clean
            return self._observe_numba(d, dTdt)
        d, _ = self._front_distance(self.p)
        T_clean = self._temperature(d)
        dTdt = (T_clean - self._T_clean) / prm.planner_dt_s
        self._T_clean = T_clean
        return self._observe(d, dTdt)

    def _advance_wind_numba(self, p_ref: np.ndarray, v_ff: np.ndarray, spray: np.ndarray) -> int:
        """One planner period on the wind-driven ellipse, the wind read at its start."""
        prm = self.params
        f = self.fires
        a_r, b_r, c_r, phi = f.rates_at(self.t)
        return _kernels.advance_wind(
            self.p, self.v, p_ref, v_ff, spray, self.alive, f.centres, f.a, f.b, f.theta,
            f.burning, f.peak_area, f.out_time, self._k, prm.substeps, prm.physics_dt_s,
            prm.cruise_speed_mps, prm.tau_m, prm.lam, a_r, b_r, c_r, phi,
            prm.quench_rate_m2ps, prm.spray_swath_m, prm.spray_range_m, prm.max_speed_mps,
            prm.spread_under_spray)

    def _advance_numpy(self, p_ref: np.ndarray, v_ff: np.ndarray, spray: np.ndarray) -> None:
        prm = self.params
        dt = prm.physics_dt_s
        cmd = Commands(p_ref=p_ref, v_ff=v_ff, spray=spray)
        # the wind-driven fire reads the wind once per planner period, as the compiled kernel
        grow = {"rates": self.fires.rates_at(self.t)} if self.fires.moving else {}
        for _ in range(prm.substeps):
            v_r = reference_velocity(self.p, cmd.p_ref, cmd.v_ff, prm.cruise_speed_mps, prm.tau_m,
                                     prm.max_speed_mps)
            v_r[~self.alive] = 0.0
            self.p, self.v = first_order_step(self.p, self.v, v_r, prm.lam, dt)
            quench = self._quench_rates(spray) if spray.any() else 0.0
            self._k += 1
            self.fires.step(dt, quench, self._k * dt, **grow)
            self.t = self._k * dt   # counted in steps: no drift from repeated float addition

    # -- internals -----------------------------------------------------------------------------
    def _clean_temperature_numba(self, out: np.ndarray) -> np.ndarray:
        prm = self.params
        f = self.fires
        if f.moving:
            return _kernels.clean_temperature_rot(self.p, f.centres, f.a, f.b, f.theta, f.burning,
                                                  prm.front_excess_temperature_k,
                                                  prm.temperature_decay_length_m, out)
        return _kernels.clean_temperature(self.p, f.centres, f.a, f.b, f.burning,
                                          prm.front_excess_temperature_k,
                                          prm.temperature_decay_length_m, out)

    def _observe_numba(self, d: np.ndarray, dTdt_clean: np.ndarray, wire: bool = False) -> Observation:
        """``_observe`` in one compiled call (same draws in the same order)."""
        prm = self.params
        f = self.fires
        n, nf = d.shape
        T, dTdt, P = np.empty(n), np.empty(n), np.empty((n, nf))
        fc, fa, fb = np.empty((nf, 2)), np.empty(nf), np.empty(nf)
        _kernels.observe(d, self._T_clean, dTdt_clean, self.alive, f.centres, f.a, f.b, self._rng,
                         prm.temperature_noise_k, prm.dtdt_noise_k_per_s, prm.sigma_m,
                         prm.sensing_radius_m, prm.gamma, wire, T, dTdt, P, fc, fa, fb)
        return Observation(t=self.t, p=self.p.copy(), v=self.v.copy(), T=T, dTdt=dTdt, P=P,
                           fire_centre=fc, fire_a=fa, fire_b=fb, alive=self.alive.copy(),
                           fire_theta=self._observed_theta(np.isfinite(fa)),
                           **self._resource_observation())

    def _observed_theta(self, seen: np.ndarray) -> np.ndarray | None:
        """Observation.fire_theta: the orientation of the fires someone sees (NaN elsewhere);
        None for the paper's axis-aligned fires (the seam's "all 0")."""
        if not self.fires.moving:
            return None
        return np.where(seen, self.fires.theta, np.nan)

    def _water_rate(self) -> float:
        return self.params.quench_rate_m2ps * self.params.critical_flow_rate

    def _front_distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        f = self.fires
        if self.backend == "numba" and f.moving:
            return _kernels.front_distances_rot(p, f.centres, f.a, f.b, f.theta, f.burning), None
        if self.backend == "numba":
            return _kernels.front_distances(p, f.centres, f.a, f.b, f.burning), None
        dx = p[:, None, 0] - f.centres[None, :, 0]
        dy = p[:, None, 1] - f.centres[None, :, 1]
        a = np.where(f.burning, f.a, 1.0)[None, :]
        b = np.where(f.burning, f.b, 1.0)[None, :]
        theta = f.theta[None, :] if f.moving else None
        d, t = signed_distance_to_front(dx, dy, a, b, theta)
        d = np.where(f.burning[None, :], d, np.inf)
        return d, t

    def _temperature(self, d: np.ndarray) -> np.ndarray:
        prm = self.params
        return excess_temperature(d, prm.front_excess_temperature_k,
                                  prm.temperature_decay_length_m).sum(axis=1)

    def _quench_rates(self, spray: np.ndarray) -> np.ndarray:
        """Area removed per second from each fire by the sprayers within range of its front."""
        prm = self.params
        f = self.fires
        idx = np.flatnonzero(spray)
        d, t = self._front_distance(self.p[idx])
        near = np.abs(d) <= prm.spray_range_m
        # A sprayer near two fronts sprays the nearest one.
        nearest = np.argmin(np.abs(d), axis=1)
        rates = np.zeros(f.n)
        per = f.perimeter
        for j in np.flatnonzero(f.burning):
            on_j = near[:, j] & (nearest == j)
            if on_j.any():
                cover = spray_coverage(t[on_j, j], float(per[j]), prm.spray_swath_m)
                rates[j] = prm.quench_rate_m2ps * cover / prm.spray_swath_m
        return rates

    def _observe(self, d: np.ndarray, dTdt_clean: np.ndarray) -> Observation:
        prm = self.params
        rng = self._rng
        n = self.n
        T = self._T_clean + rng.normal(0.0, prm.temperature_noise_k, n) if prm.temperature_noise_k else self._T_clean.copy()
        dTdt = dTdt_clean + rng.normal(0.0, prm.dtdt_noise_k_per_s, n) if prm.dtdt_noise_k_per_s else dTdt_clean.copy()
        P = detection_probability(d, prm.sigma_m, prm.sensing_radius_m)
        P[~self.alive] = 0.0
        seen = (P > prm.gamma).any(axis=0)
        f = self.fires
        centre = np.where(seen[:, None], f.centres, np.nan)
        return Observation(
            t=self.t, p=self.p.copy(), v=self.v.copy(), T=T, dTdt=dTdt, P=P,
            fire_centre=centre, fire_a=np.where(seen, f.a, np.nan), fire_b=np.where(seen, f.b, np.nan),
            alive=self.alive.copy(), fire_theta=self._observed_theta(seen),
            **self._resource_observation(),
        )

    # -- resources (issue 14) -------------------------------------------------------------------
    def _reset_resources(self) -> None:
        n = self.n
        ws, bs = self.water_spec, self.battery_spec
        self.water_kg = np.full(n, np.inf if ws is None else ws.tank_capacity_kg)
        self.battery_j = np.full(n, np.inf if bs is None else bs.capacity_j)
        self.docked = np.zeros(n, dtype=np.int8)
        self.refills = np.zeros(n, dtype=np.int64)
        self.swaps = np.zeros(n, dtype=np.int64)
        self.failsafes = np.zeros(n, dtype=np.int64)
        self.fs_level = np.zeros(n, dtype=np.int64)      # highest failsafe level reached (0, 1, 2)
        self.fs_action = np.zeros(n, dtype=np.int64)     # resources.ACTION_* while FAILSAFE
        self._dock_steps = np.zeros(n, dtype=np.int64)   # steps left of a swap / a landing
        self._refill_rate = np.zeros(n)
        self._dock_src = np.zeros(n, dtype=np.int64)
        # swapped at a base and not yet out of every base's radius: no second swap this visit
        self._swapped = np.zeros(n, dtype=bool)
        self.home = self.p.copy()
        self.hold = self.p.copy()
        # motors running (the battery drains): always in-process; the SITL clears it for a
        # vehicle disarmed or on the ground
        self.motors_on = np.ones(n, dtype=bool)
        self._resource_params = self._make_resource_params()

    @property
    def battery_frac(self) -> np.ndarray:
        """(n,) state of charge, 0..1 (1.0 without a [battery] table)."""
        if self.battery_spec is None:
            return np.ones(self.n)
        return self.battery_j / self.battery_spec.capacity_j

    def set_home(self, i: int, xy) -> None:
        """Vehicle i's home (where an RTL returns): the SITL sets it where the vehicle arms."""
        self.home[i] = np.asarray(xy, dtype=float)

    def release(self, i: int) -> None:
        """A client took vehicle i back from the failsafe (PX4 user takeover, ArduPilot mode
        change; the SITL calls this): free again, the level already reached does not re-trigger."""
        if self.docked[i] == res.FAILSAFE and self._dock_steps[i] <= 0:
            self.docked[i] = res.FREE
            self.fs_action[i] = res.ACTION_NONE

    def _resource_observation(self) -> dict:
        if not self.resources_on:
            return {}
        return {"water_kg": None if self.water_spec is None else self.water_kg.copy(),
                "battery_frac": None if self.battery_spec is None else self.battery_frac,
                "docked": self.docked.copy()}

    def _make_resource_params(self) -> np.ndarray:
        """The resource parameter vector of ``_kernels.advance_resources`` (``_kernels.R_*``)."""
        K = _kernels
        rp = np.zeros(K.N_RESOURCE_PARAMS)
        ws, bs, prm = self.water_spec, self.battery_spec, self.params
        rp[K.R_WR] = self._water_rate()
        rp[K.R_TANK] = np.inf if ws is None else ws.tank_capacity_kg
        rp[K.R_HOLD_W] = 0.0 if ws is None else ws.hold_speed_mps
        rp[K.R_HAS_WATER] = ws is not None
        if bs is not None:
            rp[[K.R_CAP_J, K.R_MASS0, K.R_DISC, K.R_DRAG, K.R_ETA, K.R_AVIONICS, K.R_RHO,
                K.R_HOLD_B, K.R_LOW, K.R_LOW_ACT, K.R_CRIT, K.R_CRIT_ACT, K.R_RTL_RADIUS]] = (
                bs.capacity_j, bs.airframe_mass_kg, bs.rotor_disc_area_m2, bs.drag_area_m2,
                bs.power_efficiency, bs.avionics_power_w, bs.air_density_kg_per_m3,
                bs.hold_speed_mps, bs.low_frac, bs.low_code, bs.critical_frac, bs.critical_code,
                bs.rtl_acceptance_radius_m)
            rp[K.R_LAND_STEPS] = self.land_steps
            rp[K.R_HAS_BATTERY] = 1.0
        else:
            rp[K.R_CAP_J] = np.inf
        return rp

    @property
    def land_steps(self) -> int:
        """Physics steps of a failsafe landing: flight altitude / land speed."""
        bs = self.battery_spec
        return int(round(self.params.altitude_m / bs.land_speed_mps / self.params.physics_dt_s))

    def _resource_geometry(self):
        ws, bs, dt = self.water_spec, self.battery_spec, self.params.physics_dt_s
        if ws is None:
            src = (np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0))
        else:
            src = ws.source_arrays()
        if bs is None:
            base = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64))
        else:
            xy, r, t = bs.base_arrays()
            base = (xy, r, np.round(t / dt).astype(np.int64))
        return src, base

    def resource_state(self) -> _kernels.ResourceState:
        """The resource arrays as the kernels' record (the arrays themselves: stepped in place)."""
        return _kernels.ResourceState(
            self.water_kg, self.battery_j, self.docked, self._dock_steps, self._refill_rate,
            self._dock_src, self.fs_level, self.fs_action, self.home, self.hold, self.refills,
            self.swaps, self.failsafes, self.water_used_kg, self._swapped, self.motors_on)

    def _advance_resources(self, p_ref: np.ndarray, v_ff: np.ndarray, spray: np.ndarray) -> None:
        prm = self.params
        (src_xy, src_r, src_rate, src_time), (base_xy, base_r, base_steps) = self._resource_geometry()
        if self.backend == "numpy":
            self._advance_numpy_resources(p_ref, v_ff, spray, src_xy, src_r, src_rate, src_time,
                                          base_xy, base_r, base_steps)
            return
        f = self.fires
        RS = self.resource_state()
        sprayed = np.zeros(self.n, dtype=bool)
        if f.moving:                # resources on the wind-driven ellipse (wind read per period)
            a_r, b_r, c_r, phi = f.rates_at(self.t)
            self._k = _kernels.advance_resources_wind(
                self.p, self.v, p_ref, v_ff, spray, self.alive, f.centres, f.a, f.b, f.theta,
                f.burning, f.peak_area, f.out_time, self._k, prm.substeps, prm.physics_dt_s,
                prm.cruise_speed_mps, prm.tau_m, prm.lam, a_r, b_r, c_r, phi,
                prm.quench_rate_m2ps, prm.spray_swath_m, prm.spray_range_m, prm.max_speed_mps,
                prm.spread_under_spray, RS, self._resource_params, src_xy, src_r, src_rate,
                src_time, base_xy, base_r, base_steps, sprayed)
            self.spraying = sprayed
            self.t = self._k * prm.physics_dt_s
            return
        self._k = _kernels.advance_resources(
            self.p, self.v, p_ref, v_ff, spray, self.alive, f.centres, f.a, f.b, f.burning,
            f.peak_area, f.out_time, self._k, prm.substeps, prm.physics_dt_s,
            prm.cruise_speed_mps, prm.tau_m, prm.lam, prm.spread_rate_mps, prm.quench_rate_m2ps,
            prm.spray_swath_m, prm.spray_range_m, prm.max_speed_mps, prm.spread_under_spray, RS,
            self._resource_params, src_xy, src_r, src_rate, src_time, base_xy, base_r,
            base_steps, sprayed)
        self.spraying = sprayed
        self.t = self._k * prm.physics_dt_s

    def _advance_numpy_resources(self, p_ref, v_ff, spray, src_xy, src_r, src_rate, src_time,
                                 base_xy, base_r, base_steps) -> None:
        """The reference of ``_kernels.advance_resources``: the same rules, written plainly."""
        prm = self.params
        dt = prm.physics_dt_s
        # the wind-driven fire reads the wind once per planner period, as the compiled kernel
        grow = {"rates": self.fires.rates_at(self.t)} if self.fires.moving else {}
        for _ in range(prm.substeps):
            st = self.docked.copy()
            sprayed = spray & self.alive & (st == res.FREE) & (self.water_kg > 0.0)
            frozen = self.alive & ((st == res.SWAPPING) | (st == res.DOWN))
            taken = self.alive & (st == res.FAILSAFE)
            target = np.where((self.fs_action == res.ACTION_RTL)[:, None], self.home, self.hold)
            pr = np.where(taken[:, None], target, p_ref)
            vf = np.where(taken[:, None], 0.0, v_ff)
            v_r = reference_velocity(self.p, pr, vf, prm.cruise_speed_mps, prm.tau_m,
                                     prm.max_speed_mps)
            v_r[~self.alive] = 0.0
            p_new, v_new = first_order_step(self.p, self.v, v_r, prm.lam, dt)
            p_new[frozen] = self.p[frozen]
            v_new[frozen] = 0.0
            self.p, self.v = p_new, v_new
            quench = self._quench_rates(sprayed) if sprayed.any() else 0.0
            self._k += 1
            self.fires.step(dt, quench, self._k * dt, **grow)
            self.t = self._k * dt
            for i in np.flatnonzero(self.alive):
                self._resources_after_step(int(i), bool(spray[i]), bool(sprayed[i]), src_xy,
                                           src_r, src_rate, src_time, base_xy, base_r, base_steps)
            self.spraying = sprayed

    def _resources_after_step(self, i, spray_cmd, sprayed, src_xy, src_r, src_rate, src_time,
                              base_xy, base_r, base_steps) -> None:
        """Vehicle i's tank, battery and docked state after one physics step."""
        ws, bs, dt = self.water_spec, self.battery_spec, self.params.physics_dt_s
        st = int(self.docked[i])
        speed = float(np.sqrt(self.v[i, 0] * self.v[i, 0] + self.v[i, 1] * self.v[i, 1]))
        p = self.p[i]
        if sprayed and ws is not None:
            use = self._water_rate() * dt
            self.water_used_kg[i] += use
            self.water_kg[i] = max(self.water_kg[i] - use, 0.0)
        if bs is not None and st not in (res.SWAPPING, res.DOWN) and self.motors_on[i]:
            m = bs.airframe_mass_kg + (self.water_kg[i] if ws is not None else 0.0)
            self.battery_j[i] -= power_w(speed, m, bs.rotor_disc_area_m2, bs.drag_area_m2,
                                         bs.power_efficiency, bs.avionics_power_w,
                                         bs.air_density_kg_per_m3) * dt
            if self.battery_j[i] <= 0.0:
                self.battery_j[i] = 0.0
                self.docked[i] = res.DOWN
                return
        if st == res.REFILLING:
            s = self._dock_src[i]
            if spray_cmd or speed >= ws.hold_speed_mps or np.sum((p - src_xy[s]) ** 2) > src_r[s] ** 2:
                self.docked[i] = res.FREE
            else:
                self.water_kg[i] += self._refill_rate[i] * dt
                if self.water_kg[i] >= ws.tank_capacity_kg:
                    self.water_kg[i] = ws.tank_capacity_kg
                    self.docked[i] = res.FREE
                    self.refills[i] += 1
        elif st == res.SWAPPING:
            self._dock_steps[i] -= 1
            if self._dock_steps[i] <= 0:
                self._full_battery(i)
                self.docked[i] = res.FREE
                self.swaps[i] += 1
                self._swapped[i] = True
            return
        elif st == res.FAILSAFE:
            if self._dock_steps[i] > 0:
                self._dock_steps[i] -= 1
                if self._dock_steps[i] == 0:
                    self.docked[i] = res.DOWN
                    return
            elif self.fs_action[i] == res.ACTION_RTL and \
                    np.sum((p - self.home[i]) ** 2) <= bs.rtl_acceptance_radius_m ** 2:
                self._dock_steps[i] = self.land_steps
                if self._dock_steps[i] == 0:
                    self.docked[i] = res.DOWN
                    return
        if st == res.DOWN:
            return
        if bs is not None:
            frac = self.battery_j[i] / bs.capacity_j
            if self.fs_level[i] < 2 and frac < bs.critical_frac:
                self.fs_level[i] = 2
                self._failsafe(i, bs.critical_code)
            elif self.fs_level[i] < 1 and frac < bs.low_frac:
                self.fs_level[i] = 1
                self._failsafe(i, bs.low_code)
            if self.docked[i] == res.FAILSAFE and self.fs_action[i] == res.ACTION_LAND and \
                    self._dock_steps[i] < 0:
                self._dock_steps[i] = self.land_steps
                if self._dock_steps[i] == 0:
                    self.docked[i] = res.DOWN
        if self._swapped[i] and not any(np.sum((p - base_xy[b]) ** 2) <= base_r[b] ** 2
                                        for b in range(base_xy.shape[0])):
            self._swapped[i] = False       # one swap per visit (the kernel's rule)
        if st != res.FREE or self.docked[i] != res.FREE or spray_cmd:
            return
        if bs is not None and not self._swapped[i] and speed < bs.hold_speed_mps and \
                self.battery_j[i] < bs.capacity_j:
            for b in range(base_xy.shape[0]):
                if np.sum((p - base_xy[b]) ** 2) <= base_r[b] ** 2:
                    self.v[i] = 0.0
                    if base_steps[b] <= 0:
                        self._full_battery(i)
                        self.swaps[i] += 1
                        self._swapped[i] = True
                    else:
                        self.docked[i] = res.SWAPPING
                        self._dock_steps[i] = base_steps[b]
                    return
        if ws is not None and speed < ws.hold_speed_mps and self.water_kg[i] < ws.tank_capacity_kg:
            for s in range(src_xy.shape[0]):
                if np.sum((p - src_xy[s]) ** 2) <= src_r[s] ** 2:
                    self.docked[i] = res.REFILLING
                    self._dock_src[i] = s
                    self._refill_rate[i] = src_rate[s] if not np.isnan(src_rate[s]) else \
                        (ws.tank_capacity_kg - self.water_kg[i]) / src_time[s]
                    return

    def _full_battery(self, i: int) -> None:
        self.battery_j[i] = self.battery_spec.capacity_j
        self.fs_level[i] = 0

    def _failsafe(self, i: int, code: int) -> None:
        """A failsafe level's action taking vehicle i: RTL does not override a landing."""
        if code == res.ACTION_NONE:
            return
        if self.docked[i] != res.FAILSAFE:
            self.failsafes[i] += 1
            self.docked[i] = res.FAILSAFE
            self._dock_steps[i] = -1
            self.fs_action[i] = res.ACTION_NONE
        if code == res.ACTION_RTL and self.fs_action[i] == res.ACTION_NONE:
            self.fs_action[i] = res.ACTION_RTL
        elif code == res.ACTION_LAND and self.fs_action[i] != res.ACTION_LAND:
            self.fs_action[i] = res.ACTION_LAND
            self.hold[i] = self.p[i]

    # -- metrics ---------------------------------------------------------------------------------
    @property
    def all_out(self) -> bool:
        return not self.fires.burning.any()

    def fer(self) -> float:
        """Fire expansion ratio: (total burnt area - total initial area) / total initial area."""
        init = self.fires.initial_area.sum()
        return float((self.fires.peak_area.sum() - init) / init)
