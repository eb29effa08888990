"""The in-process mission loop, compiled: world and planner ticks inside one numba loop.

``mission.link.runner.run_mission`` as one compiled loop over the world's step
(``vehicle_sim.world.step.world_tick``, the one implementation of the physics) and the compiled
planners (``mission.planner.mscidc``, ``mission.planner.baselines``), with the seam's wire
rounding in between: microseconds per simulated second instead of a Python loop's ~60 us of
interpreter per tick.  The loop leaves to Python only to record a timeline sample and at the
end; the result is the per-tick loop's bit for bit (tests/test_compiled_planner.py,
tests/test_compiled_resources.py).

    fly(...)  ->  RECORD: the time of the next timeline sample is reached (obs is current)
                  DONE:   every fire is out or the time cap is reached
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.baselines import dfc_tick  # noqa: E402
from mission.planner.common import Seen, seen  # noqa: E402
from mission.planner.mscidc import mscidc_tick  # noqa: E402
from vehicle_sim.world.step import OBS_FIELDS, world_tick  # noqa: E402

__all__ = ["RECORD", "DONE", "OBS_FIELDS", "MSCIDC_LOOP", "fly", "detect_fires", "obs_arrays",
           "world_tick"]

RECORD, DONE = 1, 2
MSCIDC_LOOP = -1            # fly's ``walk`` for MSCIDC (the baselines' walks are 0..3)


def obs_arrays(obs) -> tuple:
    """The observation's arrays (``OBS_FIELDS``), copies the compiled loop writes in place."""
    return tuple(x.copy() for x in seen(obs)[1:])


# -- the loops --------------------------------------------------------------------------------------
# ``detect_fires`` and ``_stop`` allocate nothing: compiled without reference counts, as the
# world's step (vehicle_sim.world.step: a compiled function increfs every array it is passed).
@njit(cache=True, _nrt=False)
def detect_fires(t, P, gamma, detect):
    """The mission's detection rule (runner.run_mission, the environment's reward): fire j is
    detected at the first tick t some vehicle has P > gamma (eq 8's threshold); ``detect``
    (NaN where not yet) is updated in place."""
    for j in range(P.shape[1]):
        if math.isnan(detect[j]):
            for k in range(P.shape[0]):
                if P[k, j] > gamma:
                    detect[j] = t
                    break


@njit(cache=True, _nrt=False)
def _stop(t, P, detect, burning, wp, t_record, cap):
    detect_fires(t, P, wp.gamma, detect)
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
