"""The in-process mission loop, compiled: world and planner ticks inside one numba loop.

``mission.link.runner.run_mission`` written as one compiled loop over the world's step
(``vehicle_sim.world.step.world_tick``, the one implementation of the physics) and the compiled
planners (``mission.planner.compiled``), with the seam's wire rounding in between, so a mission
costs microseconds per simulated second instead of the ~60 us of interpreter overhead a Python
loop pays per tick.  Every scenario flies it: the paper's fires, the wind-driven ellipse and the
resources (tanks, refills, batteries, failsafes) are branches of the world's one step.  The loop
leaves to Python only to record a timeline sample and at the end; the result is the per-tick
loop's bit for bit (tests/test_compiled_planner.py, tests/test_compiled_resources.py).

    fly(...)  ->  RECORD: the time of the next timeline sample is reached (obs is current)
                  DONE:   every fire is out or the time cap is reached

Records: ``WorldParams`` (the physics constants), ``WorldState`` (the world's arrays, shared with
the ``World`` object, stepped in place), the observation arrays in ``OBS_FIELDS`` order (all
defined in ``vehicle_sim.world.step`` and re-exported here for the callers of before).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.compiled import dfc_tick, mscidc_tick  # noqa: E402
from vehicle_sim.world.step import OBS_FIELDS, WorldParams, WorldState, world_tick  # noqa: E402

__all__ = ["RECORD", "DONE", "OBS_FIELDS", "WorldParams", "WorldState", "fly_mscidc", "fly_dfc",
           "world_params", "world_state", "obs_arrays", "world_tick"]

RECORD, DONE = 1, 2


def world_params(world) -> WorldParams:
    """The record of a ``World``'s constants (``World.wp``)."""
    return world.wp


def world_state(world) -> WorldState:
    """The record of a reset ``World``: its own arrays, so the compiled tick steps the object."""
    return world.state


def obs_arrays(obs) -> tuple:
    """The observation's arrays (``OBS_FIELDS``), copies the compiled loop writes in place."""
    from mission.planner.fast import obs_tuple
    return tuple(x.copy() for x in obs_tuple(obs)[1:])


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
def fly_mscidc(PS, W, k_step, obs_arrays, t0, rng_plan, rng_sense, fp, pol, pp, wp, detect,
               t_record, cap):
    """Fly MSCIDC from the observation at t0 until RECORD or DONE: (status, step count, t)."""
    V, S, F = PS
    n = W.p.shape[0]
    p_ref = np.empty((n, 2))
    v_ff = np.empty((n, 2))
    spray = np.empty(n, dtype=np.bool_)
    t = t0
    while True:
        status = _stop(t, obs_arrays[4], detect, W.burning, wp, t_record, cap)
        if status:
            return status, k_step, t
        mscidc_tick(V, S, F, (t,) + obs_arrays, rng_plan, fp, pol, pp, p_ref, v_ff, spray)
        k_step = world_tick(W, k_step, p_ref, v_ff, spray, rng_sense, wp, obs_arrays)
        t = k_step * wp.dt


@njit(cache=True)
def fly_dfc(PS, walk, W, k_step, obs_arrays, t0, rng_plan, rng_sense, fp, pol, pp, wp, detect,
            t_record, cap):
    """fly_mscidc for the DFC baselines."""
    V, F = PS
    n = W.p.shape[0]
    p_ref = np.empty((n, 2))
    v_ff = np.empty((n, 2))
    spray = np.empty(n, dtype=np.bool_)
    t = t0
    while True:
        status = _stop(t, obs_arrays[4], detect, W.burning, wp, t_record, cap)
        if status:
            return status, k_step, t
        dfc_tick(V, F, (t,) + obs_arrays, walk, rng_plan, fp, pol, pp, p_ref, v_ff, spray)
        k_step = world_tick(W, k_step, p_ref, v_ff, spray, rng_sense, wp, obs_arrays)
        t = k_step * wp.dt
