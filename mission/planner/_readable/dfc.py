"""Dynamic formation control (DFC) of the baselines (reconstructed, see docs/baselines.md).

The UAVs on one fire fly along its front (parametric angle theta, eq 21's form) at the nominal
angular velocity omega, each steering by the angular gap to its succeeding neighbour:

    theta_dot_i = omega + K_d (Delta_i - 2 pi / N),   Delta_i = (theta_{i+1} - theta_i) mod 2 pi

so the formation converges to equal angular spacing.  Nothing stops two UAVs' spray footprints
from overlapping while they converge or once the shrinking front is shorter than their summed
swaths; the world then wastes that water (``vehicle_sim.world.spray_coverage``).

With ``baselines.dfc_rules = "oms"`` the two rules the MSCIDC paper states for OMS's DFC (Sec. I)
apply on top, each UAV quenching a footprint of area A_fp (``baselines.dfc_footprint_m2``):

* rule 1, "the cumulative area quenched by all the UAVs should be less than the active fire
  area to maintain a non-overlapping area": a UAV takes up a fire only while
  (N + 1) A_fp <= A_f, N the UAVs already committed to it (the first UAV always may: a fire is
  never left alone); a UAV refused keeps searching (``may_join``);
* rule 2, "UAVs mitigate overlapped areas when the area shrinks below a value and the overlapped
  area needs to be accounted as a buffer time in total mission time": once the fire has shrunk
  below N A_fp the N footprints overlap by N A_fp - A_f, which is quenched again, so only
  A_f / A_fp footprints' worth of water meets burning fuel (``effective_sprayers``) and the
  formation loses the fraction 1 - A_f / (N A_fp) of every second to the overlap: its buffer time
  (``buffer_fraction``).  The wasted share is realised through the seam by the sprayer command:
  per tick the formation puts ``sprayers_on`` of its UAVs (in joining order) on burning fuel, a
  running remainder carrying the fraction, so that on average exactly A_f / A_fp of them quench.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["successor_gaps", "dfc_step", "may_join", "effective_sprayers", "buffer_fraction",
           "sprayers_on"]

TWO_PI = 2.0 * np.pi


def successor_gaps(theta: np.ndarray) -> np.ndarray:
    """Delta_i: angle from each UAV to the next one ahead (counter-clockwise), 2 pi for N = 1."""
    n = theta.size
    if n == 1:
        return np.array([TWO_PI])
    th = np.mod(theta, TWO_PI)
    order = np.argsort(th, kind="stable")
    s = th[order]
    gaps_sorted = np.diff(np.concatenate([s, s[:1] + TWO_PI]))
    gaps = np.empty(n)
    gaps[order] = gaps_sorted
    return gaps


def dfc_step(theta: np.ndarray, omega: float, k_d: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One DFC step (explicit Euler at the planner period; stable for k_d dt < 1)."""
    n = theta.size
    theta_dot = omega + k_d * (successor_gaps(theta) - TWO_PI / n)
    return np.mod(theta + theta_dot * dt, TWO_PI), theta_dot


# -- the two rules of OMS's DFC (dfc_rules = "oms") --------------------------------------------------
def may_join(n_committed: int, area_m2: float, footprint_m2: float) -> bool:
    """Rule 1: one more UAV keeps the cumulative footprint within the fire, (N+1) A_fp <= A_f;
    a fire nobody is committed to is always taken up."""
    return n_committed == 0 or (n_committed + 1) * footprint_m2 <= area_m2


def effective_sprayers(n: int, area_m2: float, footprint_m2: float) -> float:
    """Rule 2: footprints' worth of water that meets burning fuel, min(N, max(1, A_f / A_fp)).
    One UAV always quenches at r_q (eq 13 with N = 1): overlap is between UAVs' footprints."""
    return min(float(n), max(1.0, area_m2 / footprint_m2))


def buffer_fraction(n: int, area_m2: float, footprint_m2: float) -> float:
    """Rule 2: share of the formation's quench lost to re-quenching the overlap,
    1 - n_eff / N: (N A_fp - A_f) / (N A_fp) when A_fp <= A_f < N A_fp, 0 when A_f >= N A_fp."""
    if n == 0:
        return 0.0
    return 1.0 - effective_sprayers(n, area_m2, footprint_m2) / n


def sprayers_on(remainder: float, n_eff: float) -> tuple[int, float]:
    """How many sprayers meet burning fuel this tick, and the remainder carried to the next: the
    running sum of n_eff, so the count averages n_eff exactly (deterministic, no random draw)."""
    total = remainder + n_eff
    k = int(math.floor(total))
    return k, total - k
