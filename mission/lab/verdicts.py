"""Verdict rules: how a claim's measured parts decide whether it holds (docs/claims.md).

The rules (``above``, ``below``, ``within``, ``every``, ``majority``, ``supported``), one per part
of a claim, are stated in ``RULES`` (printed on docs/claims.md).  A claim **holds** when every part
holds, **fails** when every part fails, and holds **partly** otherwise (``verdict``).  Intervals:
percentile bootstrap (``bootstrap``: 2000 resamples, 95 %; resampling the run index, so paired
comparisons keep the experiment's common random numbers) or Wilson's (``wilson``) for shares.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["Part", "above", "below", "within", "every", "majority", "supported", "verdict",
           "bootstrap", "wilson", "z_score", "RULES", "HOLDS", "FAILS", "PARTLY", "UNDECIDED",
           "N_BOOT", "LEVEL", "ABOUT_POINTS"]

HOLDS, FAILS, PARTLY, UNDECIDED = "holds", "fails", "partly", "undecided"
N_BOOT = 2000
LEVEL = 0.95
ABOUT_POINTS = 10.0          # "about X %": X +- 10 points (issue 12's tolerance on the reductions)


# -- the rules of a part -------------------------------------------------------------------------
@dataclass
class Part:
    """One measured part of a claim: its estimate, 95 % interval and outcome."""
    label: str
    estimate: float
    lo: float
    hi: float
    outcome: str
    unit: str = ""
    note: str = ""


def _side(label, ci: tuple, ok: bool, bad: bool, unit: str, note: str) -> Part:
    est, lo, hi = ci
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return Part(label, est, lo, hi, UNDECIDED, unit, note or "no data")
    return Part(label, est, lo, hi, HOLDS if ok else FAILS if bad else UNDECIDED, unit, note)


def above(label: str, ci: tuple, bound: float = 0.0, unit: str = "", note: str = "") -> Part:
    """The claim "estimate > bound"."""
    return _side(label, ci, ci[1] > bound, ci[2] < bound, unit, note)


def below(label: str, ci: tuple, bound: float = 0.0, unit: str = "", note: str = "") -> Part:
    """The claim "estimate < bound"."""
    return _side(label, ci, ci[2] < bound, ci[1] > bound, unit, note)


def within(label: str, ci: tuple, a: float, b: float, unit: str = "", note: str = "") -> Part:
    """The claim "estimate is about (a + b) / 2": the interval inside [a, b]."""
    _, lo, hi = ci
    return _side(label, ci, a <= lo and hi <= b, hi < a or lo > b, unit, note)


def wilson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n."""
    if n == 0:
        return math.nan, math.nan
    z = z_score(level)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def z_score(level: float) -> float:
    from statistics import NormalDist
    return NormalDist().inv_cdf(0.5 + level / 2)


def every(label: str, k: int, n: int, note: str = "") -> Part:
    """The claim "every mission has it": holds if all n do, fails if fewer than half."""
    lo, hi = wilson(k, n)
    if n == 0:
        return Part(label, math.nan, lo, hi, UNDECIDED, "share", note or "no data")
    out = HOLDS if k == n else FAILS if 2 * k < n else UNDECIDED
    return Part(label, k / n, lo, hi, out, "share", note or f"{k} of {n} missions")


def majority(label: str, k: int, n: int, note: str = "") -> Part:
    """The claim "a single run shows it": the share of missions that do is above one half."""
    lo, hi = wilson(k, n)
    return _side(label, (k / n if n else math.nan, lo, hi), lo > 0.5, hi < 0.5, "share",
                 note or f"{k} of {n} missions")


def supported(label: str, true_in_data: bool, support: float, note: str = "") -> Part:
    """A yes/no property of the sample itself (the paper's plots), with the share of bootstrap
    resamples where it is true: the sample's answer, undecided when most resamples disagree."""
    if not math.isfinite(support):
        return Part(label, float(true_in_data), support, support, UNDECIDED, "yes/no", note)
    out = HOLDS if true_in_data and support >= 0.5 else \
        FAILS if not true_in_data and support <= 0.5 else UNDECIDED
    return Part(label, float(true_in_data), support, support, out, "yes/no", note)


def verdict(parts: list[Part]) -> str:
    """holds if every part holds, fails if every part fails, partly otherwise."""
    if not parts:
        return UNDECIDED
    outs = {p.outcome for p in parts}
    return HOLDS if outs == {HOLDS} else FAILS if outs == {FAILS} else PARTLY


def bootstrap(stat: Callable, samples: list[np.ndarray], rng: np.random.Generator,
              paired: bool = True, n_boot: int = N_BOOT) -> tuple[float, float, float]:
    """(statistic, lo, hi): percentile bootstrap interval of ``stat(*samples)``.  ``paired``: the
    samples are aligned (one entry per run) and resampled with the same indices.  ``stat``
    reduces over the last axis: it gets the samples themselves (1-D) for the estimate, then all
    ``n_boot`` resamples at once as the rows of 2-D arrays."""
    samples = [np.asarray(s, dtype=float) for s in samples]
    if any(s.size == 0 for s in samples):
        return math.nan, math.nan, math.nan
    est = float(stat(*samples))
    if paired:
        idx = rng.integers(0, samples[0].size, (n_boot, samples[0].size))
        reps = np.asarray(stat(*(s[idx] for s in samples)), dtype=float)
    else:
        reps = np.asarray(stat(*(s[rng.integers(0, s.size, (n_boot, s.size))] for s in samples)),
                          dtype=float)
    lo, hi = np.percentile(reps, [100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2])
    return est, float(lo), float(hi)


# The rules as docs/claims.md states them.
RULES = [
    "* a bound (\"less than 35 %\", \"falls\", \"more than 55 %\"): the part *holds* when its "
    "whole interval lies on the claimed side, *fails* when wholly on the other side, and is "
    "*undecided* when the interval straddles the bound;",
    f"* \"about X %\": holds when the interval lies within X +- {ABOUT_POINTS:.0f} points, fails when "
    "it lies wholly outside, undecided otherwise;",
    "* a property of every mission: holds when every mission has it, fails when fewer than half "
    "do (the Wilson interval of the share is its spread);",
    "* what a single run shows: holds when the Wilson interval of the share of missions that show "
    "it lies above one half, fails when below;",
    "* a yes/no property of the sample itself (Fig 13's outliers): the sample's answer, unless "
    "most bootstrap resamples give the other (undecided); the share of resamples where it is "
    "true is its spread.",
]
