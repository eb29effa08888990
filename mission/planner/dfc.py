"""Dynamic formation control (DFC) of the baselines (reconstructed, see docs/baselines.md).

The UAVs on one fire fly along its front (parametric angle theta, eq 21's form) at the nominal
angular velocity omega, each steering by the angular gap to its succeeding neighbour:

    theta_dot_i = omega + K_d (Delta_i - 2 pi / N),   Delta_i = (theta_{i+1} - theta_i) mod 2 pi

so the formation converges to equal angular spacing (explicit Euler at the planner period, stable
for K_d dt < 1).  Nothing stops two UAVs' spray footprints from overlapping while they converge
or once the shrinking front is shorter than their summed swaths; the world then wastes that water
(``vehicle_sim.world.spray_coverage``).

With ``baselines.dfc_rules = "oms"`` the two rules the MSCIDC paper states for OMS's DFC (Sec. I;
quoted and read in docs/baselines.md) apply on top, each UAV quenching a footprint of area A_fp
(``baselines.dfc_footprint_m2``):

* rule 1: a UAV takes up a fire only while (N + 1) A_fp <= A_f, N the UAVs already committed to
  it (the first UAV always may: a fire is never left alone); a UAV refused keeps searching
  (``may_join``);
* rule 2: once the fire has shrunk below N A_fp the N footprints overlap by N A_fp - A_f, which
  is quenched again, so only A_f / A_fp footprints' worth of water meets burning fuel
  (``effective_sprayers``) and the formation loses the fraction 1 - A_f / (N A_fp) of every
  second to the overlap: its buffer time (``buffer_fraction``).  Through the seam, per tick the
  formation puts ``sprayers_on`` of its UAVs (in joining order) on burning fuel, a running
  remainder carrying the fraction, so that on average exactly A_f / A_fp of them quench.
"""
from __future__ import annotations

import math

from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.common import TWO_PI, command_front, fire_area, stable_order  # noqa: E402
from mission.planner.mitigation import nominal_angular_velocity  # noqa: E402

__all__ = ["successor_gaps", "may_join", "effective_sprayers", "buffer_fraction", "sprayers_on",
           "formation"]


@njit(cache=True, inline="always")
def successor_gaps(th, n, gaps, order):
    """Delta_i for th[:n] (angles in [0, 2 pi)) into ``gaps``: the angle from each UAV to the
    next one ahead (counter-clockwise), 2 pi for N = 1; equal angles in joining order (a stable
    sort; ``order``: a work array of (2, n) ints)."""
    if n == 1:
        gaps[0] = TWO_PI
        return
    rank = order[0]
    stable_order(th, n, rank, order[1])
    for m in range(n):
        nxt = th[rank[m + 1]] if m + 1 < n else th[rank[0]] + TWO_PI
        gaps[rank[m]] = nxt - th[rank[m]]


@njit(cache=True, inline="always")
def may_join(n_committed, area_m2, footprint_m2):
    """Rule 1: one more UAV keeps the cumulative footprint within the fire, (N+1) A_fp <= A_f;
    a fire nobody is committed to is always taken up."""
    return n_committed == 0 or (n_committed + 1) * footprint_m2 <= area_m2


@njit(cache=True, inline="always")
def effective_sprayers(n, area_m2, footprint_m2):
    """Rule 2: footprints' worth of water that meets burning fuel, min(N, max(1, A_f / A_fp)).
    One UAV always quenches at r_q (eq 13 with N = 1): overlap is between UAVs' footprints."""
    return min(float(n), max(1.0, area_m2 / footprint_m2))


@njit(cache=True, inline="always")
def buffer_fraction(n, area_m2, footprint_m2):
    """Rule 2: share of the formation's quench lost to re-quenching the overlap,
    1 - n_eff / N: (N A_fp - A_f) / (N A_fp) when A_fp <= A_f < N A_fp, 0 when A_f >= N A_fp."""
    if n == 0:
        return 0.0
    return 1.0 - effective_sprayers(n, area_m2, footprint_m2) / n


@njit(cache=True, inline="always")
def sprayers_on(remainder, n_eff):
    """How many sprayers meet burning fuel this tick, and the remainder carried to the next: the
    running sum of n_eff, so the count averages n_eff exactly (deterministic, no random draw)."""
    total = remainder + n_eff
    k = int(math.floor(total))
    return k, total - k


@njit(cache=True, inline="always")
def formation(j, quen, nq, theta, prof, remainder, buffer, tp, th, gaps, order, p_ref, v_ff,
              spray):
    """One DFC step of fire j's quenchers (Fires.quen, nq; their angles Vehicles.theta) along
    its front (``prof``: its ``common.profile``, eq 21's waypoints), with rule 2's sprayers
    when the rules are on (Fires.remainder, buffer); ``th``, ``gaps``, ``order``: work arrays
    of n floats, n floats and (2, n) ints."""
    n = nq[j]
    omega = nominal_angular_velocity(tp.quench_speed_mps, prof[2], prof[3])
    for m in range(n):
        th[m] = theta[quen[j, m]] % TWO_PI
    successor_gaps(th, n, gaps, order)
    k_on = n
    if tp.dfc_rules:                                    # rule 2: overlapped footprints
        area = fire_area(prof[2], prof[3])
        n_eff = effective_sprayers(n, area, tp.dfc_footprint_m2)
        k_on, remainder[j] = sprayers_on(remainder[j], n_eff)
        buffer[j] += buffer_fraction(n, area, tp.dfc_footprint_m2) * tp.dt
    for m in range(n):
        k = quen[j, m]
        th_dot = omega + tp.dfc_gain * (gaps[m] - TWO_PI / n)
        theta[k] = (theta[k] + th_dot * tp.dt) % TWO_PI
        command_front(k, prof, theta[k], th_dot, p_ref, v_ff, spray)
        spray[k] = m < k_on
