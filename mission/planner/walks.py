"""Leg-length distributions of the random walks (eq 17's l and the baselines' legs), one draw
each from the planner's generator (numba's Generator is NumPy's, bit for bit).

* Levy: a truncated power law p(l) ~ l^-mu on [1, l_max] (Viswanathan et al., Nature 1999: mu = 2
  is the optimal foraging exponent), drawn by inverting its CDF.  Its tail exponent is mu.
* Brownian: l ~ N(0, 1) (Sec. III-A-2).  A step length is a length, so the second reading draws
  |N(0, 1)| (a half-normal, ``absolute``); the first reading kept the sign, and a negative l
  walked backwards along the heading (``[search] brownian_leg``).
* the baselines' Uniform and Normal walks: l ~ U(0, 1) and |N(0, 1)|.
"""
from __future__ import annotations

import math

from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

__all__ = ["levy_leg", "brownian_leg", "uniform_leg", "normal_leg", "levy_mean"]


@njit(cache=True, inline="always")
def levy_leg(rng, mu, l_max):
    """A truncated Pareto leg, pdf proportional to l^-mu on [1, l_max]."""
    u = rng.random()
    if abs(mu - 1.0) < 1e-12:
        return l_max ** u
    k = 1.0 - mu
    return (1.0 - u * (1.0 - l_max ** k)) ** (1.0 / k)


@njit(cache=True, inline="always")
def brownian_leg(rng, absolute):
    """Eq 17's l ~ N(0, 1); |N(0, 1)| (half-normal) when ``absolute``.  One draw either way."""
    leg = rng.standard_normal()
    return abs(leg) if absolute else leg


@njit(cache=True, inline="always")
def uniform_leg(rng):
    return rng.random()


@njit(cache=True, inline="always")
def normal_leg(rng):
    return abs(rng.standard_normal())


def levy_mean(mu: float, l_max: float) -> float:
    """Mean of the truncated power law (for scaling the other walks to the same mean leg)."""
    if abs(mu - 1.0) < 1e-12:
        return (l_max - 1.0) / math.log(l_max)
    if abs(mu - 2.0) < 1e-12:
        return math.log(l_max) / (1.0 - 1.0 / l_max)
    k = 1.0 - mu
    norm = (l_max ** k - 1.0) / k
    return (l_max ** (k + 1.0) - 1.0) / (k + 1.0) / norm
