"""The in-process mission loop, compiled: world and planner ticks inside one numba loop.

``mission.link.runner.run_mission`` written as one compiled loop over the same kernels the per-tick
objects use (``vehicle_sim.world._kernels`` for the world, ``mission.planner.mscidc`` and
``mission.planner.baselines`` for the planners), with the seam's wire rounding in between, so a mission costs microseconds per
simulated second instead of the ~60 us of interpreter overhead a Python loop pays per tick.
Every scenario flies it: the paper's fires, the wind-driven ellipse and the resources (tanks,
refills, batteries, failsafes) are branches of one world tick (``world_tick``), as in
``World.step``.  The loop leaves to Python only to record a timeline sample and at the end; the
result is the per-tick loop's bit for bit (tests/test_compiled_planner.py,
tests/test_compiled_resources.py).

    fly(...)  ->  RECORD: the time of the next timeline sample is reached (obs is current)
                  DONE:   every fire is out or the time cap is reached

Records: ``WorldParams`` (the physics constants), ``WorldState`` (the world's arrays, shared with
the ``World`` object, stepped in place), the observation arrays in ``OBS_FIELDS`` order.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.baselines import dfc_tick  # noqa: E402
from mission.planner.common import Seen, seen  # noqa: E402
from mission.planner.mscidc import mscidc_tick  # noqa: E402
from vehicle_sim.world import _kernels  # noqa: E402
from vehicle_sim.world.wind import downwind_angle  # noqa: E402

__all__ = ["RECORD", "DONE", "OBS_FIELDS", "MSCIDC_LOOP", "WorldParams", "WorldState", "fly",
           "world_params", "world_state", "obs_arrays", "world_tick"]

RECORD, DONE = 1, 2
MSCIDC_LOOP = -1            # fly's ``walk`` for MSCIDC (the baselines' walks are 0..3)
# the observation arrays the compiled loop writes (the Observation's fields after t)
OBS_FIELDS = ("p", "v", "T", "dTdt", "P", "fire_centre", "fire_a", "fire_b", "alive",
              "fire_theta", "water_kg", "battery_frac", "docked")


class WorldParams(NamedTuple):
    substeps: int
    dt: float                   # physics step, s
    V0: float                   # eqs 5-7
    tau: float
    lam: float
    v_max: float
    R: float                    # eq 2 (the paper's fire)
    r_q: float                  # eqs 9-13
    swath: float
    spray_range: float
    spread_under_spray: bool
    planner_dt: float
    water_rate: float           # W_r, kg/s (water used without [water])
    dT_front: float             # sensors: temperature and eq 8
    ell: float
    sigma_T: float
    sigma_D: float
    sigma: float
    R_sen: float
    gamma: float
    moving: bool                # the wind-driven ellipse
    resources: bool             # [water] or [battery]
    battery_mah: int            # BATTERY_STATUS's pack (0 without [battery])


class WorldState(NamedTuple):
    p: np.ndarray
    v: np.ndarray
    alive: np.ndarray
    spraying: np.ndarray
    water_used: np.ndarray
    centres: np.ndarray
    a: np.ndarray
    b: np.ndarray
    theta: np.ndarray
    burning: np.ndarray
    peak: np.ndarray
    out_time: np.ndarray
    T_clean: np.ndarray
    RS: _kernels.ResourceState  # tanks, batteries, docked states (World.resource_state)
    RP: np.ndarray              # _kernels' resource parameters (R_*)
    sources: tuple              # (xy, radius, rate, refill time)
    bases: tuple                # (xy, radius, swap steps)
    wind: tuple                 # per wind-schedule entry: (t_s, da/dt, db/dt, dc/dt, phi)


def world_params(world) -> WorldParams:
    prm = world.params
    bs = world.battery_spec
    return WorldParams(
        int(prm.substeps), prm.physics_dt_s, prm.cruise_speed_mps, prm.tau_m, prm.lam,
        prm.max_speed_mps, prm.spread_rate_mps, prm.quench_rate_m2ps, prm.spray_swath_m,
        prm.spray_range_m, bool(prm.spread_under_spray), prm.planner_dt_s, world._water_rate(),
        prm.front_excess_temperature_k, prm.temperature_decay_length_m,
        prm.temperature_noise_k, prm.dtdt_noise_k_per_s, prm.sigma_m, prm.sensing_radius_m,
        prm.gamma, bool(world.fires.moving), bool(world.resources_on),
        0 if bs is None else int(bs.capacity_mah))


def _wind_table(fires) -> tuple:
    """WindFireField.rates_at for each entry of the wind schedule (calm: one entry of 0)."""
    if not fires.moving:
        return tuple(np.zeros(1) for _ in range(5))
    wind = fires.wind
    t_s = np.zeros(1) if wind is None else np.asarray(wind.t_s, dtype=float)
    speed = np.zeros(1) if wind is None else np.asarray(wind.speed_mps, dtype=float)
    phi = np.zeros(1) if wind is None else np.array(
        [downwind_angle(float(d)) for d in wind.direction_deg])
    rates = np.array([fires.spread.rates(float(s)) for s in speed], dtype=float).reshape(-1, 3)
    return (t_s, rates[:, 0].copy(), rates[:, 1].copy(), rates[:, 2].copy(), phi)


def world_state(world) -> WorldState:
    """The record of a reset ``World``: its own arrays, so the compiled tick steps the object."""
    f = world.fires
    RS = world.resource_state()
    sources, bases = world._resource_geometry()
    theta = f.theta if f.moving else np.zeros(f.n)
    return WorldState(world.p, world.v, world.alive, world.spraying, world.water_used_kg,
                      f.centres, f.a, f.b, theta, f.burning, f.peak_area, f.out_time,
                      world._T_clean, RS, world._resource_params, sources, bases,
                      _wind_table(f))


def obs_arrays(obs) -> tuple:
    """The observation's arrays (``OBS_FIELDS``), copies the compiled loop writes in place."""
    return tuple(x.copy() for x in seen(obs)[1:])


# -- one world tick: World.step then seam.wire_observation ---------------------------------------
@njit(cache=True)
def _wind_rates(wind, t):
    """WindFireField.rates_at(t): the schedule entry in force (Wind.index)."""
    t_s = wind[0]
    i = 0
    for m in range(t_s.shape[0]):
        if t_s[m] <= t + 1e-9:
            i = m
    return wind[1][i], wind[2][i], wind[3][i], wind[4][i]


@njit(cache=True)
def _advance_wind(W, k, p_ref, v_ff, wp):
    a_r, b_r, c_r, phi = _wind_rates(W.wind, k * wp.dt)
    return _kernels.advance_wind(W.p, W.v, p_ref, v_ff, W.spraying, W.alive, W.centres, W.a,
                                 W.b, W.theta, W.burning, W.peak, W.out_time, k, wp.substeps,
                                 wp.dt, wp.V0, wp.tau, wp.lam, a_r, b_r, c_r, phi, wp.r_q,
                                 wp.swath, wp.spray_range, wp.v_max, wp.spread_under_spray)


@njit(cache=True)
def _advance_resources(W, k, p_ref, v_ff, wp):
    """World._advance_resources: tanks, batteries and failsafes, on either fire model."""
    sprayed = np.zeros(W.p.shape[0], dtype=np.bool_)
    (src_xy, src_r, src_rate, src_time), (base_xy, base_r, base_steps) = W.sources, W.bases
    if wp.moving:
        a_r, b_r, c_r, phi = _wind_rates(W.wind, k * wp.dt)
        k = _kernels.advance_resources_wind(
            W.p, W.v, p_ref, v_ff, W.spraying, W.alive, W.centres, W.a, W.b, W.theta,
            W.burning, W.peak, W.out_time, k, wp.substeps, wp.dt, wp.V0, wp.tau, wp.lam, a_r,
            b_r, c_r, phi, wp.r_q, wp.swath, wp.spray_range, wp.v_max, wp.spread_under_spray,
            W.RS, W.RP, src_xy, src_r, src_rate, src_time, base_xy, base_r, base_steps, sprayed)
    else:
        k = _kernels.advance_resources(
            W.p, W.v, p_ref, v_ff, W.spraying, W.alive, W.centres, W.a, W.b, W.burning, W.peak,
            W.out_time, k, wp.substeps, wp.dt, wp.V0, wp.tau, wp.lam, wp.R, wp.r_q, wp.swath,
            wp.spray_range, wp.v_max, wp.spread_under_spray, W.RS, W.RP, src_xy, src_r,
            src_rate, src_time, base_xy, base_r, base_steps, sprayed)
    W.spraying[:] = sprayed
    return k


@njit(cache=True)
def _wire_resources(W, wp, water_o, frac_o, docked_o):
    """World._resource_observation through seam.wire_*: the tank in whole mL, the charge in
    whole mAh consumed (truncated), docked as is; 1.0 without [battery]."""
    water, battery, docked = W.RS.water, W.RS.battery, W.RS.docked
    cap = float(wp.battery_mah)
    for k in range(water.shape[0]):
        water_o[k] = np.rint(water[k] * 1000.0) / 1000.0
        if wp.battery_mah > 0:
            frac = battery[k] / W.RP[_kernels.R_CAP_J]
            frac_o[k] = (cap - np.trunc(cap * (1.0 - frac))) / cap
        else:
            frac_o[k] = 1.0
        docked_o[k] = docked[k]


@njit(cache=True)
def _observed_theta(theta, fa, theta_o):
    """World._observed_theta through the wire: the orientation where some vehicle sees it."""
    for j in range(fa.shape[0]):
        theta_o[j] = _kernels.f32(theta[j]) if np.isfinite(fa[j]) else np.nan


@njit(cache=True)
def world_tick(W, k_step, p_ref, v_ff, spray, rng, wp, obs_arrays):
    """``wire_observation(World.step(wire_commands(cmd)))`` in one call, into the observation
    arrays; returns the new step count.  The optional physics are branches (the record ``W``
    goes only to them: the paper's path passes arrays, as cheap as before).  Also called from
    Python (mission.env steps the world with it)."""
    p_o, v_o, T, dTdt, P, fc, fa, fb, alive_o, theta_o, water_o, frac_o, docked_o = obs_arrays
    p, v, alive, spraying, T_clean = W.p, W.v, W.alive, W.spraying, W.T_clean
    centres, a, b, burning = W.centres, W.a, W.b, W.burning
    n = p.shape[0]
    for k in range(n):
        spraying[k] = spray[k] and alive[k]
        p_ref[k, 0] = _kernels.f32(p_ref[k, 0])        # seam.wire_commands
        p_ref[k, 1] = _kernels.f32(p_ref[k, 1])
        v_ff[k, 0] = _kernels.f32(v_ff[k, 0])
        v_ff[k, 1] = _kernels.f32(v_ff[k, 1])
    if wp.resources:
        k_step = _advance_resources(W, k_step, p_ref, v_ff, wp)
    elif wp.moving:
        k_step = _advance_wind(W, k_step, p_ref, v_ff, wp)
    else:
        k_step = _kernels.advance(p, v, p_ref, v_ff, spraying, alive, centres, a, b, burning,
                                  W.peak, W.out_time, k_step, wp.substeps, wp.dt, wp.V0, wp.tau,
                                  wp.lam, wp.R, wp.r_q, wp.swath, wp.spray_range, wp.v_max,
                                  wp.spread_under_spray)
    if not wp.resources:
        water = W.water_used
        for k in range(n):
            water[k] += (1.0 if spraying[k] else 0.0) * wp.planner_dt * wp.water_rate
    T_new = np.empty(n)
    if wp.moving:
        d = _kernels.clean_temperature_rot(p, centres, a, b, W.theta, burning, wp.dT_front,
                                           wp.ell, T_new)
    else:
        d = _kernels.clean_temperature(p, centres, a, b, burning, wp.dT_front, wp.ell, T_new)
    dTdt_clean = np.empty(n)
    for k in range(n):
        dTdt_clean[k] = (T_new[k] - T_clean[k]) / wp.planner_dt
        T_clean[k] = T_new[k]
    _kernels.observe(d, T_clean, dTdt_clean, alive, centres, a, b, rng, wp.sigma_T, wp.sigma_D,
                     wp.sigma, wp.R_sen, wp.gamma, True, T, dTdt, P, fc, fa, fb)
    for k in range(n):
        p_o[k, 0] = _kernels.f32(p[k, 0])
        p_o[k, 1] = _kernels.f32(p[k, 1])
        v_o[k, 0] = _kernels.f32(v[k, 0])
        v_o[k, 1] = _kernels.f32(v[k, 1])
        alive_o[k] = alive[k]
    _observed_theta(W.theta, fa, theta_o)
    if wp.resources:
        _wire_resources(W, wp, water_o, frac_o, docked_o)
    return k_step


# -- the loops --------------------------------------------------------------------------------------
@njit(cache=True)
def _detections(t, P, detect, gamma):
    """runner.run_mission: a fire's detection time is the first tick some vehicle has P > gamma."""
    for j in range(P.shape[1]):
        if math.isnan(detect[j]):
            for k in range(P.shape[0]):
                if P[k, j] > gamma:
                    detect[j] = t
                    break


@njit(cache=True)
def _stop(t, P, detect, burning, wp, t_record, cap):
    _detections(t, P, detect, wp.gamma)
    if t >= t_record - 1e-9:
        return RECORD
    if not burning.any() or t >= cap - 1e-9:
        return DONE
    return 0


@njit(cache=True)
def fly(planner, walk, W, k_step, obs_arrays, t0, rng_plan, rng_sense, tp, pol, pp, wp, detect,
        t_record, cap):
    """Fly a built-in planner from the observation at t0 until RECORD or DONE: (status, step
    count, t).  ``planner``: its records (Vehicles, Swarms, Fires); ``walk``: MSCIDC_LOOP for
    MSCIDC, else the baseline's walk code.  One loop for both, so the world is compiled into one
    mission loop, not two."""
    V, S, F = planner
    n = W.p.shape[0]
    p_ref = np.empty((n, 2))
    v_ff = np.empty((n, 2))
    spray = np.empty(n, dtype=np.bool_)
    t = t0
    while True:
        status = _stop(t, obs_arrays[4], detect, W.burning, wp, t_record, cap)
        if status:
            return status, k_step, t
        obs = Seen(t, *obs_arrays)
        if walk == MSCIDC_LOOP:
            mscidc_tick(V, S, F, obs, rng_plan, tp, pol, pp, p_ref, v_ff, spray)
        else:
            dfc_tick(V, F, obs, walk, rng_plan, tp, pol, pp, p_ref, v_ff, spray)
        k_step = world_tick(W, k_step, p_ref, v_ff, spray, rng_sense, wp, obs_arrays)
        t = k_step * wp.dt
