"""Rothermel's (1972) surface fire spread for the 40 standard fuel models (Scott & Burgan 2005).

The no-wind, no-slope head rate R_0, the wind factor phi_W = C_W U^B_W and Rothermel's wind limit,
as BehavePlus computes them (Andrews 2018, RMRS-GTR-371): Rothermel (1972) with Albini's (1976)
revisions (the optimum reaction velocity's exponent A = 133 sigma^-0.7913, size-class weighting of
the net loading by FIREMOD classes), the live fuel moisture of extinction (Rothermel eq 88 with
Albini 1976 App. III), and Scott & Burgan's dynamic fuel models (herbaceous load cured into the
dead class, fraction green = M_herb / 0.9 - 1/3, clipped to [0, 1]).  Six size classes: dead 1-h,
10-h, 100-h, dead herbaceous, live herbaceous, live woody.  The arithmetic is in the original
English units (lb, ft, min, Btu); ``fire_behaviour`` returns SI.

``tests/test_wind.py`` checks the results against pyretechnics' own (its numbers, computed in a
separate venv by docs/data/pyretechnics_fuel.py: docs/wind.md says why it is not a dependency).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FUEL_MODELS", "FuelBed", "fire_behaviour", "unsheltered_waf"]

FT = 0.3048                     # m per ft

# Scott & Burgan (2005), Table 7 (loads converted from t/ac to lb/ft^2): depth (ft), dead moisture
# of extinction (%), heat content (kBtu/lb), loads 1-h, 10-h, 100-h, live herbaceous, live woody
# (lb/ft^2), surface-to-volume ratios 1-h, 10-h, 100-h, live herbaceous, live woody (1/ft).
# GR, GS and the herbaceous-bearing SH, TU models are dynamic (live herbaceous load > 0).
FUEL_MODELS: dict[str, tuple[float, ...]] = {
    "GR1": (0.4, 15, 8, 0.0046, 0.0, 0.0, 0.0138, 0.0, 2200, 109, 30, 2000, 0),
    "GR2": (1.0, 15, 8, 0.0046, 0.0, 0.0, 0.0459, 0.0, 2000, 109, 30, 1800, 0),
    "GR3": (2.0, 30, 8, 0.0046, 0.0184, 0.0, 0.0689, 0.0, 1500, 109, 30, 1300, 0),
    "GR4": (2.0, 15, 8, 0.0115, 0.0, 0.0, 0.0872, 0.0, 2000, 109, 30, 1800, 0),
    "GR5": (1.5, 40, 8, 0.0184, 0.0, 0.0, 0.1148, 0.0, 1800, 109, 30, 1600, 0),
    "GR6": (1.5, 40, 9, 0.0046, 0.0, 0.0, 0.1561, 0.0, 2200, 109, 30, 2000, 0),
    "GR7": (3.0, 15, 8, 0.0459, 0.0, 0.0, 0.2479, 0.0, 2000, 109, 30, 1800, 0),
    "GR8": (4.0, 30, 8, 0.0230, 0.0459, 0.0, 0.3352, 0.0, 1500, 109, 30, 1300, 0),
    "GR9": (5.0, 40, 8, 0.0459, 0.0459, 0.0, 0.4132, 0.0, 1800, 109, 30, 1600, 0),
    "GS1": (0.9, 15, 8, 0.0092, 0.0, 0.0, 0.0230, 0.0298, 2000, 109, 30, 1800, 1800),
    "GS2": (1.5, 15, 8, 0.0230, 0.0230, 0.0, 0.0275, 0.0459, 2000, 109, 30, 1800, 1800),
    "GS3": (1.8, 40, 8, 0.0138, 0.0115, 0.0, 0.0666, 0.0574, 1800, 109, 30, 1600, 1600),
    "GS4": (2.1, 40, 8, 0.0872, 0.0138, 0.0046, 0.1561, 0.3260, 1800, 109, 30, 1600, 1600),
    "SH1": (1.0, 15, 8, 0.0115, 0.0115, 0.0, 0.0069, 0.0597, 2000, 109, 30, 1800, 1600),
    "SH2": (1.0, 15, 8, 0.0620, 0.1102, 0.0344, 0.0, 0.1768, 2000, 109, 30, 0, 1600),
    "SH3": (2.4, 40, 8, 0.0207, 0.1377, 0.0, 0.0, 0.2847, 1600, 109, 30, 0, 1400),
    "SH4": (3.0, 30, 8, 0.0390, 0.0528, 0.0092, 0.0, 0.1171, 2000, 109, 30, 1800, 1600),
    "SH5": (6.0, 15, 8, 0.1653, 0.0964, 0.0, 0.0, 0.1331, 750, 109, 30, 0, 1600),
    "SH6": (2.0, 30, 8, 0.1331, 0.0666, 0.0, 0.0, 0.0643, 750, 109, 30, 0, 1600),
    "SH7": (6.0, 15, 8, 0.1607, 0.2433, 0.1010, 0.0, 0.1561, 750, 109, 30, 0, 1600),
    "SH8": (3.0, 40, 8, 0.0941, 0.1561, 0.0390, 0.0, 0.1997, 750, 109, 30, 0, 1600),
    "SH9": (4.4, 40, 8, 0.2066, 0.1125, 0.0, 0.0712, 0.3214, 750, 109, 30, 1800, 1500),
    "TU1": (0.6, 20, 8, 0.0092, 0.0413, 0.0689, 0.0092, 0.0413, 2000, 109, 30, 1800, 1600),
    "TU2": (1.0, 30, 8, 0.0436, 0.0826, 0.0574, 0.0, 0.0092, 2000, 109, 30, 0, 1600),
    "TU3": (1.3, 30, 8, 0.0505, 0.0069, 0.0115, 0.0298, 0.0505, 1800, 109, 30, 1600, 1400),
    "TU4": (0.5, 12, 8, 0.2066, 0.0, 0.0, 0.0, 0.0918, 2300, 109, 30, 0, 2000),
    "TU5": (1.0, 25, 8, 0.1837, 0.1837, 0.1377, 0.0, 0.1377, 1500, 109, 30, 0, 750),
    "TL1": (0.2, 30, 8, 0.0459, 0.1010, 0.1653, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL2": (0.2, 25, 8, 0.0643, 0.1056, 0.1010, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL3": (0.3, 20, 8, 0.0230, 0.1010, 0.1286, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL4": (0.4, 25, 8, 0.0230, 0.0689, 0.1928, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL5": (0.6, 25, 8, 0.0528, 0.1148, 0.2020, 0.0, 0.0, 2000, 109, 30, 0, 1600),
    "TL6": (0.3, 25, 8, 0.1102, 0.0551, 0.0551, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL7": (0.4, 25, 8, 0.0138, 0.0643, 0.3719, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "TL8": (0.3, 35, 8, 0.2663, 0.0643, 0.0505, 0.0, 0.0, 1800, 109, 30, 0, 0),
    "TL9": (0.6, 35, 8, 0.3053, 0.1515, 0.1905, 0.0, 0.0, 1800, 109, 30, 0, 1600),
    "SB1": (1.0, 25, 8, 0.0689, 0.1377, 0.5051, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "SB2": (1.0, 25, 8, 0.2066, 0.1951, 0.1837, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "SB3": (1.2, 25, 8, 0.2525, 0.1263, 0.1377, 0.0, 0.0, 2000, 109, 30, 0, 0),
    "SB4": (2.7, 25, 8, 0.2410, 0.1607, 0.2410, 0.0, 0.0, 2000, 109, 30, 0, 0),
}
RHO_P = 32.0          # particle density, lb/ft^3 (every standard model)
S_T = 0.0555          # total mineral content
S_E = 0.010           # effective (silica-free) mineral content
DEAD = slice(0, 4)    # size classes 0-3 are dead, 4-5 live
LIVE = slice(4, 6)


@dataclass(frozen=True)
class FuelBed:
    """One fuel model at one set of moistures (fractions of oven-dry weight)."""

    name: str
    moisture_1h: float
    moisture_10h: float
    moisture_100h: float
    moisture_live_herbaceous: float
    moisture_live_woody: float

    @property
    def depth_ft(self) -> float:
        return FUEL_MODELS[self.name][0]


def unsheltered_waf(depth_ft: float) -> float:
    """Wind adjustment factor of an unsheltered fuel bed, Andrews (2012) eq 6:
    1.83 / ln((20 + 0.36 H) / (0.13 H)), H the fuel bed depth in ft."""
    return 1.83 / math.log((20.0 + 0.36 * depth_ft) / (0.13 * depth_ft))


def _classes(bed: FuelBed):
    """Loads, surface-to-volume ratios, moistures and dead moisture of extinction of the six size
    classes, with the dynamic herbaceous transfer of Scott & Burgan (2005)."""
    (delta, mx, h, w1, w10, w100, wh, ww, s1, s10, s100, sh, sw) = FUEL_MODELS[bed.name]
    w = np.array([w1, w10, w100, 0.0, wh, ww], dtype=float)
    sigma = np.array([s1, s10, s100, 0.0, sh, sw], dtype=float)
    m = np.array([bed.moisture_1h, bed.moisture_10h, bed.moisture_100h, bed.moisture_1h,
                  bed.moisture_live_herbaceous, bed.moisture_live_woody], dtype=float)
    if wh > 0.0:                                    # dynamic: cured herbaceous load is dead
        green = min(1.0, max(0.0, bed.moisture_live_herbaceous / 0.9 - 1.0 / 3.0))
        w[3], w[4] = wh * (1.0 - green), wh * green
        sigma[3] = sh
    return float(delta), float(mx) / 100.0, float(h) * 1000.0, w, sigma, m


def _shares(x: np.ndarray) -> np.ndarray:
    tot = x.sum()
    return x / tot if tot > 1e-6 else np.zeros_like(x)


def _size_class(s: float) -> int:
    """Albini's (1976) FIREMOD size class of a surface-to-volume ratio (1/ft)."""
    return next((k for k, lo in enumerate((1200.0, 192.0, 96.0, 48.0, 16.0)) if s >= lo), 5)


def _damping(r: float) -> float:
    """Moisture damping eta_M of M_f / M_x = r (Rothermel eq 29); 0 at and above extinction
    (the cubic is 0 at r = 1 only up to rounding)."""
    if r >= 1.0:
        return 0.0
    return 1.0 - 2.59 * r + 5.11 * r * r - 3.52 * r ** 3


def fire_behaviour(bed: FuelBed) -> dict[str, float]:
    """R_0 (m/s), the wind factor phi_W = C_W U_mf^B_W (U_mf in m/s) and the midflame wind limit
    (m/s) of the fuel bed: the [fire_model] constants of spread.WindSpread."""
    delta, mx_dead, h, w, sigma, m = _classes(bed)
    a = sigma * w / RHO_P                                     # surface area per class
    f = np.concatenate([_shares(a[DEAD]), _shares(a[LIVE])])  # f_ij
    fi = _shares(np.array([a[DEAD].sum(), a[LIVE].sum()]))    # f_i
    # net loading weighted by FIREMOD size classes within each category (Albini 1976)
    cls = [_size_class(s) if s > 0 else -1 for s in sigma]
    g = np.array([sum(f[k] for k in (range(0, 4) if i < 4 else range(4, 6)) if cls[k] == cls[i])
                  for i in range(6)])
    # live moisture of extinction (Rothermel eq 88, Albini 1976 App. III)
    ea = np.where(sigma > 0, np.exp(np.where(np.arange(6) < 4, -138.0, -500.0)
                                    / np.where(sigma > 0, sigma, 1.0)), 0.0)
    lf = w * ea
    dead_lf, live_lf = lf[DEAD].sum(), lf[LIVE].sum()
    mx_live = mx_dead
    if dead_lf > 1e-6 and live_lf > 1e-6:
        m_dead = float((m[DEAD] * lf[DEAD]).sum() / dead_lf)
        mx_live = max(mx_dead, 2.9 * dead_lf / live_lf * (1.0 - m_dead / mx_dead) - 0.226)
    mx = np.array([mx_dead] * 3 + [mx_dead if w[3] > 0 or sigma[3] > 0 else 0.0] + [mx_live] * 2)
    # Rothermel (1972)
    s_prime = float((fi * np.array([(f[DEAD] * sigma[DEAD]).sum(),
                                    (f[LIVE] * sigma[LIVE]).sum()])).sum())
    beta = float((w / RHO_P).sum() / delta)
    beta_op = 3.348 * s_prime ** -0.8189
    A = 133.0 * s_prime ** -0.7913                            # Albini (1976)
    gmax = s_prime ** 1.5 / (495.0 + 0.0594 * s_prime ** 1.5)
    ratio = beta / beta_op
    gamma = gmax * ratio ** A * math.exp(A * (1.0 - ratio))
    eta_s = 0.174 * S_E ** -0.19
    heat = 0.0
    for cat in (DEAD, LIVE):
        mfx = float((f[cat] * mx[cat]).sum())
        eta_m = _damping(float((f[cat] * m[cat]).sum()) / mfx) if mfx > 0 else 0.0
        w_n = float((g[cat] * w[cat] * (1.0 - S_T)).sum())
        heat += w_n * h * eta_m * eta_s
    i_r = heat * gamma                                         # Btu/ft^2/min
    xi = math.exp((0.792 + 0.681 * math.sqrt(s_prime)) * (beta + 0.1)) / (192.0 + 0.2595 * s_prime)
    rho_b = w.sum() / delta
    eps = np.where(sigma > 0, np.exp(-138.0 / np.where(sigma > 0, sigma, 1.0)), 0.0)
    q_ig = np.where(m > 0, 250.0 + 1116.0 * m, 0.0)
    sink = rho_b * float((fi * np.array([(f[DEAD] * eps[DEAD] * q_ig[DEAD]).sum(),
                                         (f[LIVE] * eps[LIVE] * q_ig[LIVE]).sum()])).sum())
    r0 = i_r * xi / sink if sink > 0 else 0.0                 # ft/min
    B = 0.02526 * s_prime ** 0.54
    C = 7.47 * math.exp(-0.133 * s_prime ** 0.55)
    E = 0.715 * math.exp(-3.59e-4 * s_prime)
    per_mps = 60.0 / FT                                       # (ft/min) per (m/s)
    return {"no_wind_rate_mps": float(r0 * FT / 60.0),
            "wind_factor_coefficient": float(C * ratio ** -E * per_mps ** B),
            "wind_factor_exponent": float(B),
            "max_midflame_wind_mps": float(0.9 * i_r / per_mps)}
