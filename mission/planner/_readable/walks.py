"""Leg-length distributions of the random walks (eq 17's l and the baselines' legs).

* Levy: a truncated power law p(l) ~ l^-mu on [1, l_max] (Viswanathan et al., Nature 1999: mu = 2
  is the optimal foraging exponent), drawn by inverting its CDF.  Its tail exponent is mu.
* Brownian: l ~ N(0, 1) (Sec. III-A-2).  A step length is a length, so the second reading draws
  |N(0, 1)| (a half-normal, ``absolute=True``); the first reading kept the sign, and a negative l
  walked backwards along the heading (``[search] brownian_leg``).
"""
from __future__ import annotations

import numpy as np

__all__ = ["levy_legs", "brownian_legs", "levy_mean"]


def levy_legs(rng: np.random.Generator, mu: float, l_max: float, size) -> np.ndarray:
    """Truncated Pareto legs, pdf proportional to l^-mu on [1, l_max]."""
    u = rng.random(size)
    if abs(mu - 1.0) < 1e-12:
        return l_max ** u
    k = 1.0 - mu
    return (1.0 - u * (1.0 - l_max ** k)) ** (1.0 / k)


def levy_mean(mu: float, l_max: float) -> float:
    """Mean of the truncated power law (for scaling the other walks to the same mean leg)."""
    if abs(mu - 1.0) < 1e-12:
        return (l_max - 1.0) / np.log(l_max)
    if abs(mu - 2.0) < 1e-12:
        return np.log(l_max) / (1.0 - 1.0 / l_max)
    k = 1.0 - mu
    norm = (l_max ** k - 1.0) / k
    return (l_max ** (k + 1.0) - 1.0) / (k + 1.0) / norm


def brownian_legs(rng: np.random.Generator, size, absolute: bool = False) -> np.ndarray:
    """Eq 17's l ~ N(0, 1); |N(0, 1)| (half-normal) when ``absolute``.  One draw per leg either way."""
    legs = rng.standard_normal(size)
    return np.abs(legs) if absolute else legs
