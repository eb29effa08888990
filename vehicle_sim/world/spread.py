"""Wind-driven surface spread (docs/wind.md): head rate (Rothermel 1972), length-to-breadth ratio
(Anderson 1983) and the growth rates of the fire ellipse that follow from them.

    R_h = R_0 (1 + phi_W),   phi_W = C_W U_mf^B_W      (no slope: phi_S = 0; U_mf in m/s)

R_0, C_W and B_W are the fuel model's values at the scenario's moistures (``rothermel``, checked
against pyretechnics).  U_mf, the midflame wind, is the 20-ft open wind times the wind adjustment
factor, capped at the fuel bed's maximum effective wind speed (0.9 I_R, as BehavePlus applies it).
Shape (Anderson 1983 as BehavePlus and FARSITE use it, U_mf in m/s), capped at ``LB_MAX``:

    LB = 0.936 exp(0.2566 U_mf) + 0.461 exp(-0.1548 U_mf) - 0.397          (LB(0) = 1)

The ignition point is the rear focus (Alexander 1985), HB = (LB + sqrt(LB^2 - 1)) / (LB -
sqrt(LB^2 - 1)), R_b = R_h / HB, and a fire grown from a point under this wind has

    da/dt = (R_h + R_b) / 2,   db/dt = (da/dt) / LB,   dc/dt = (R_h - R_b) / 2   (centre, downwind)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["WindSpread", "length_to_breadth", "head_to_back", "ellipse_rates", "LB_MAX"]

LB_MAX = 8.0          # BehavePlus' cap on the length-to-breadth ratio


def length_to_breadth(midflame_wind_mps: float) -> float:
    """Anderson (1983), U_mf in m/s, capped at ``LB_MAX``; exactly 1 without wind."""
    u = max(float(midflame_wind_mps), 0.0)
    if u == 0.0:
        return 1.0
    return min(LB_MAX, 0.936 * math.exp(0.2566 * u) + 0.461 * math.exp(-0.1548 * u) - 0.397)


def head_to_back(lb: float) -> float:
    """HB = (LB + sqrt(LB^2 - 1)) / (LB - sqrt(LB^2 - 1)): head rate over back rate."""
    s = math.sqrt(max(lb * lb - 1.0, 0.0))
    return (lb + s) / (lb - s)


def ellipse_rates(head_rate_mps: float, lb: float) -> tuple[float, float, float]:
    """(da/dt, db/dt, dc/dt) of the fire ellipse from the head rate and LB (module docstring)."""
    back = head_rate_mps / head_to_back(lb)
    a_rate = 0.5 * (head_rate_mps + back)
    return a_rate, a_rate / lb, 0.5 * (head_rate_mps - back)


@dataclass(frozen=True)
class WindSpread:
    """The ``[fire_model]`` of a ``model = "wind_ellipse"`` scenario: the fuel bed's constants."""

    fuel_model: str                 # label of the standard fuel model (e.g. "GR2"), for the record
    no_wind_rate_mps: float         # R_0
    wind_factor_coefficient: float  # C_W  (phi_W = C_W U_mf^B_W, U_mf in m/s)
    wind_factor_exponent: float     # B_W
    wind_adjustment_factor: float   # U_mf / U_20ft
    max_midflame_wind_mps: float    # 0.9 I_R: phi_W stops growing above it

    def midflame_wind(self, wind_20ft_mps: float) -> float:
        return min(self.wind_adjustment_factor * wind_20ft_mps, self.max_midflame_wind_mps)

    def head_rate(self, wind_20ft_mps: float) -> float:
        """R_h = R_0 (1 + C_W U_mf^B_W)."""
        u = self.midflame_wind(wind_20ft_mps)
        phi_w = self.wind_factor_coefficient * u ** self.wind_factor_exponent if u > 0.0 else 0.0
        return self.no_wind_rate_mps * (1.0 + phi_w)

    def rates(self, wind_20ft_mps: float) -> tuple[float, float, float]:
        """(da/dt, db/dt, dc/dt) at this 20-ft wind."""
        return ellipse_rates(self.head_rate(wind_20ft_mps),
                             length_to_breadth(self.midflame_wind(wind_20ft_mps)))
