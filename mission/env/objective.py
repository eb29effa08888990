"""The paper's performance model (Sec. II-F) as the environment's reward (docs/env.md, "Reward"):

    J(t) = w1 sum_{j <= n_df} A_f^j + w2 sum_{j > n_df} A_f^j + w3 sum_{j <= n_df} Q_t^j

rewarded as r_k = J(t_k) - J(t_{k+1}), so an episode's return is J(0) - J(end).  A_f^j(t) is the
largest area fire j has reached by t (its burnt area: burnt forest stays burnt); a fire is
detected (counted in n_df) from the first tick some UAV has P > gamma (eq 8,
``mission.link.engine.detect_fires``); Q_t^j(t) = min(t, extinction) - detection, 0 undetected;
the constraint Q_t^j < Q_tmax is the time cap.  Weights: the scenario's ``[objective]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from vehicle_sim.scenario import Scenario  # noqa: E402

__all__ = ["ObjectiveWeights", "quench_times", "objective", "objective_value"]


@dataclass(frozen=True)
class ObjectiveWeights:
    w1: float            # per m^2 of burnt area of a detected fire
    w2: float            # per m^2 of burnt area of a fire not yet detected
    w3: float            # m^2 per s of quench time of a detected fire

    @classmethod
    def from_scenario(cls, scn: Scenario) -> "ObjectiveWeights":
        sec = scn.section("objective")
        return cls(w1=sec.float("w1", lo=0.0), w2=sec.float("w2", lo=0.0),
                   w3=sec.float("w3_m2_per_s", lo=0.0))


def quench_times(t: float, detect: np.ndarray, out_time: np.ndarray) -> np.ndarray:
    """Q_t^j(t): time since detection, up to the extinction; 0 for a fire not detected."""
    end = np.where(np.isnan(out_time), t, np.minimum(out_time, t))
    q = end - detect
    q[np.isnan(detect)] = 0.0
    return q


def objective(w: ObjectiveWeights, t: float, burnt_m2: np.ndarray, detect: np.ndarray,
              out_time: np.ndarray) -> float:
    """J(t) of Sec. II-F for burnt areas ``burnt_m2``, detection times ``detect`` (NaN where not
    detected) and extinction times ``out_time`` (NaN where burning)."""
    return float(objective_value(w.w1, w.w2, w.w3, float(t), np.asarray(burnt_m2, dtype=float),
                                 np.asarray(detect, dtype=float),
                                 np.asarray(out_time, dtype=float)))


@njit(cache=True)
def objective_value(w1, w2, w3, t, burnt_m2, detect, out_time):
    """``objective`` compiled: the one implementation, called by FireEnv per step and by the
    batched env's kernel (mission.env.batch) per sub-env, so both give the same reward bit for
    bit.  Each term summed fire by fire in index order."""
    a_seen = 0.0
    a_unseen = 0.0
    q = 0.0
    for j in range(burnt_m2.shape[0]):
        if math.isnan(detect[j]):
            a_unseen += burnt_m2[j]
        else:
            a_seen += burnt_m2[j]
            end = t if math.isnan(out_time[j]) else min(out_time[j], t)
            q += end - detect[j]
    return w1 * a_seen + w2 * a_unseen + w3 * q
