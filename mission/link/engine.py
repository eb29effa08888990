"""The in-process mission loop, compiled: world and planner ticks inside one numba loop.

``mission.link.runner.run_mission`` written as one compiled loop over the same kernels the per-tick
objects use (``vehicle_sim.world._kernels`` for the world, ``mission.planner.compiled`` for the
planners), with the seam's float32 rounding in between, so a mission costs microseconds per
simulated second instead of the ~60 us of interpreter overhead a Python loop pays per tick.
The loop leaves to Python only to record a timeline sample and at the end; the result is the
per-tick loop's bit for bit (tests/test_compiled_planner.py).

    fly(...)  ->  RECORD: the time of the next timeline sample is reached (obs is current)
                  DONE:   every fire is out or the time cap is reached
"""
from __future__ import annotations

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.compiled import dfc_tick, mscidc_tick  # noqa: E402
from vehicle_sim.world import _kernels  # noqa: E402

__all__ = ["RECORD", "DONE", "fly_mscidc", "fly_dfc", "world_params", "world_tick"]

RECORD, DONE = 1, 2

# world parameter vector
(W_SUBSTEPS, W_DT, W_V0, W_TAU, W_LAM, W_R, W_RQ, W_SWATH, W_RANGE, W_PDT, W_WATER, W_DT_FRONT,
 W_ELL, W_ST, W_SD, W_SIGMA, W_RSEN, W_GAMMA, W_VMAX, W_SPREAD_SPRAYED) = range(20)


def world_params(prm, water_rate: float) -> np.ndarray:
    return np.array([prm.substeps, prm.physics_dt_s, prm.cruise_speed_mps, prm.tau_m, prm.lam,
                     prm.spread_rate_mps, prm.quench_rate_m2ps, prm.spray_swath_m,
                     prm.spray_range_m, prm.planner_dt_s, water_rate,
                     prm.front_excess_temperature_k, prm.temperature_decay_length_m,
                     prm.temperature_noise_k, prm.dtdt_noise_k_per_s, prm.sigma_m,
                     prm.sensing_radius_m, prm.gamma, prm.max_speed_mps,
                     1.0 if prm.spread_under_spray else 0.0], dtype=float)


@njit(cache=True)
def _detections(obs, detect, gamma):
    """runner.run_mission: a fire's detection time is the first tick some vehicle has P > gamma."""
    P = obs[5]
    for j in range(P.shape[1]):
        if np.isnan(detect[j]):
            for k in range(P.shape[0]):
                if P[k, j] > gamma:
                    detect[j] = obs[0]
                    break


@njit(cache=True)
def _burning(burning):
    for j in range(burning.shape[0]):
        if burning[j]:
            return True
    return False


@njit(cache=True)
def _world_tick(W, k_step, p_ref, v_ff, spray, rng, wp, obs_arrays):
    """World.step (numba backend) then seam.wire_observation, writing the observation arrays.
    Returns the new step count."""
    p, v, alive, spraying, water, centres, a, b, burning, peak, out_time, T_clean = W
    p_o, v_o, T, dTdt, P, fc, fa, fb, alive_o = obs_arrays
    n = p.shape[0]
    for k in range(n):
        spraying[k] = spray[k] and alive[k]
        p_ref[k, 0] = _kernels.f32(p_ref[k, 0])        # seam.wire_commands
        p_ref[k, 1] = _kernels.f32(p_ref[k, 1])
        v_ff[k, 0] = _kernels.f32(v_ff[k, 0])
        v_ff[k, 1] = _kernels.f32(v_ff[k, 1])
    k_step = _kernels.advance(p, v, p_ref, v_ff, spraying, alive, centres, a, b, burning, peak,
                              out_time, k_step, int(wp[W_SUBSTEPS]), wp[W_DT], wp[W_V0],
                              wp[W_TAU], wp[W_LAM], wp[W_R], wp[W_RQ], wp[W_SWATH], wp[W_RANGE],
                              wp[W_VMAX], wp[W_SPREAD_SPRAYED] != 0.0)
    for k in range(n):
        water[k] += (1.0 if spraying[k] else 0.0) * wp[W_PDT] * wp[W_WATER]
    T_new = np.empty(n)
    d = _kernels.clean_temperature(p, centres, a, b, burning, wp[W_DT_FRONT], wp[W_ELL], T_new)
    dTdt_clean = np.empty(n)
    for k in range(n):
        dTdt_clean[k] = (T_new[k] - T_clean[k]) / wp[W_PDT]
        T_clean[k] = T_new[k]
    _kernels.observe(d, T_clean, dTdt_clean, alive, centres, a, b, rng, wp[W_ST], wp[W_SD],
                     wp[W_SIGMA], wp[W_RSEN], wp[W_GAMMA], True, T, dTdt, P, fc, fa, fb)
    for k in range(n):
        p_o[k, 0] = _kernels.f32(p[k, 0])
        p_o[k, 1] = _kernels.f32(p[k, 1])
        v_o[k, 0] = _kernels.f32(v[k, 0])
        v_o[k, 1] = _kernels.f32(v[k, 1])
        alive_o[k] = alive[k]
    return k_step


world_tick = _world_tick     # one world tick from Python (mission.env steps the world with it)


@njit(cache=True)
def _stop(obs, detect, burning, wp, t_record, cap):
    _detections(obs, detect, wp[W_GAMMA])
    if obs[0] >= t_record - 1e-9:
        return RECORD
    if not _burning(burning) or obs[0] >= cap - 1e-9:
        return DONE
    return 0


@njit(cache=True)
def fly_mscidc(PS, W, k_step, obs_arrays, t0, rng_plan, rng_sense, fp, wp, detect, t_record, cap):
    """Fly MSCIDC from the observation at t0 until RECORD or DONE: (status, step count, t)."""
    V, S, F = PS
    n = W[0].shape[0]
    p_ref = np.empty((n, 2))
    v_ff = np.empty((n, 2))
    spray = np.empty(n, dtype=np.bool_)
    t = t0
    while True:
        obs = (t,) + obs_arrays
        status = _stop(obs, detect, W[8], wp, t_record, cap)
        if status:
            return status, k_step, t
        mscidc_tick(V, S, F, obs, rng_plan, fp, p_ref, v_ff, spray)
        k_step = _world_tick(W, k_step, p_ref, v_ff, spray, rng_sense, wp, obs_arrays)
        t = k_step * wp[W_DT]


@njit(cache=True)
def fly_dfc(PS, walk, W, k_step, obs_arrays, t0, rng_plan, rng_sense, fp, wp, detect, t_record,
            cap):
    """fly_mscidc for the DFC baselines."""
    V, F = PS
    n = W[0].shape[0]
    p_ref = np.empty((n, 2))
    v_ff = np.empty((n, 2))
    spray = np.empty(n, dtype=np.bool_)
    t = t0
    while True:
        obs = (t,) + obs_arrays
        status = _stop(obs, detect, W[8], wp, t_record, cap)
        if status:
            return status, k_step, t
        dfc_tick(V, F, obs, walk, rng_plan, fp, p_ref, v_ff, spray)
        k_step = _world_tick(W, k_step, p_ref, v_ff, spray, rng_sense, wp, obs_arrays)
        t = k_step * wp[W_DT]

