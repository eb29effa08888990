"""Fire spread (eqs 1-2) and quench (eqs 9-13) models.

Each fire j is an ellipse with centre C_fj and semi-axes a_j(t), b_j(t).  While it burns, its front
advances at the constant spread rate R of eq 2 (both semi-axes grow at R).  Every UAV spraying on its
front removes burning area at the quench area rate r_q = W_r / CF (eqs 10-12); the ellipse keeps its
shape (both semi-axes scale by the same factor) as its area shrinks.  A fire is out when its area
reaches zero.  Burnt area = the largest area the fire ever had (FER's "increase in fire area").

Two quench models (``[quench] model``):
* "paper": a fire that at least one UAV sprays does not spread; its area falls at the summed quench
  rate (eq 13, Q_t = A_f / (N r_q), and Sec. IV: "The fire area increases until the swarms detect and
  start quenching the fire").  Growth resumes if every sprayer leaves a fire that still burns.
* "coupled" (the first reading): the front keeps spreading at R under the spray.

Two fire models behind one interface (``[fire_model] model``, ``make_fire_field``):
* "paper" (default): ``FireField``, eqs 1-2, axis-aligned ellipses whose semi-axes both grow at R,
  centres fixed (``theta`` all 0);
* "wind_ellipse": ``WindFireField``, the wind-driven ellipse of docs/wind.md: semi-axis a along the
  wind grows at da/dt, b across at db/dt, the centre moves downwind at dc/dt (``spread``), so the
  ignition point stays the rear focus; the orientation theta follows the wind.
The quench models keep their meaning in both: "paper", a sprayed fire neither grows nor moves.
"""
from __future__ import annotations

import math

import numpy as np

from vehicle_sim.world.ellipse import perimeter
from vehicle_sim.world.spread import WindSpread

__all__ = [
    "fireline_intensity", "spread_rate", "critical_flow_rate", "quench_area_rate",
    "quench_time", "FireField", "WindFireField", "make_fire_field", "FIRE_MODELS",
    "grow_rotated",
]

FIRE_MODELS = ("paper", "wind_ellipse")


def fireline_intensity(alpha: float, beta: float, flame_length_m: float) -> float:
    """Eq 1: I_l = alpha * L_f^beta  [kW/m]."""
    return alpha * flame_length_m ** beta


def spread_rate(intensity_kw_per_m: float, heat_of_combustion_kj_per_kg: float,
                fuel_load_kg_per_m2: float) -> float:
    """Eq 2: R = I_l / (H_c F_m)  [m/s]."""
    return intensity_kw_per_m / (heat_of_combustion_kj_per_kg * fuel_load_kg_per_m2)


def critical_flow_rate(c: float, nu: float, flame_length_m: float) -> float:
    """Eq 10: CF = c * L_f^nu  [kg m^-2 s^-1]."""
    return c * flame_length_m ** nu


def quench_area_rate(water_rate_kg_per_s: float, critical_flow: float) -> float:
    """Eq 12: r_q = W_r / CF  [m^2/s]."""
    return water_rate_kg_per_s / critical_flow


def quench_time(area_m2, n_uavs, r_q):
    """Eq 13: Q_t = A_f / (N_qu r_q), all UAVs joining at once, growth ignored."""
    return np.asarray(area_m2, dtype=float) / (np.asarray(n_uavs, dtype=float) * r_q)


class FireField:
    """State of all fires, as arrays (one entry per fire)."""

    def __init__(self, centres: np.ndarray, a0: np.ndarray, b0: np.ndarray, spread_rate_mps: float,
                 spread_under_spray: bool = False):
        self.spread_under_spray = bool(spread_under_spray)     # "coupled" model when True
        self.centres = np.array(centres, dtype=float)
        self.a0 = np.array(a0, dtype=float)
        self.b0 = np.array(b0, dtype=float)
        self.R = float(spread_rate_mps)
        self.a = self.a0.copy()
        self.b = self.b0.copy()
        self.burning = np.ones(self.a.shape, dtype=bool)
        self.peak_area = self.area.copy()
        self.out_time = np.full(self.a.shape, np.nan)

    moving = False        # centres fixed and theta 0: the paper's axis-aligned fast paths hold

    @property
    def n(self) -> int:
        return int(self.a.shape[0])

    @property
    def theta(self) -> np.ndarray:
        """Orientation of semi-axis a, counter-clockwise from +x: 0 (Table I's ellipses)."""
        return np.zeros(self.a.shape)

    @property
    def area(self) -> np.ndarray:
        return np.pi * self.a * self.b

    @property
    def perimeter(self) -> np.ndarray:
        return perimeter(self.a, self.b)

    @property
    def initial_area(self) -> np.ndarray:
        return np.pi * self.a0 * self.b0

    def step(self, dt: float, quench_m2ps: np.ndarray, t_end: float) -> None:
        """Advance by ``dt``: spread (eq 2) then remove ``quench_m2ps * dt`` of area per fire.

        Spread and quench are applied together on the area: dA = pi R (a + b) dt - q dt (the exact
        area growth of two semi-axes growing at R, to first order), and the new semi-axes keep the
        ratio a:b of the grown ellipse.  In the "paper" model a fire with q > 0 (sprayed) does not
        grow: dA = -q dt.
        """
        b = self.burning
        if not b.any():
            return
        quench_m2ps = np.broadcast_to(np.asarray(quench_m2ps, dtype=float), self.a.shape)
        grow = np.ones(self.a.shape) if self.spread_under_spray else (quench_m2ps <= 0.0)
        a_g = self.a + grow * (self.R * dt)
        b_g = self.b + grow * (self.R * dt)
        area_g = np.pi * a_g * b_g
        new_area = area_g - quench_m2ps * dt
        # Peak area: the largest of the grown-then-quenched area (growth is applied first, so a
        # fire whose quench already wins never registers the transient growth of the step).
        out = b & (new_area <= 0.0)
        scale = np.sqrt(np.clip(new_area, 0.0, None) / area_g)
        self.a = np.where(b, a_g * scale, self.a)
        self.b = np.where(b, b_g * scale, self.b)
        self.peak_area = np.where(b, np.maximum(self.peak_area, np.pi * self.a * self.b), self.peak_area)
        if out.any():
            self.a = np.where(out, 0.0, self.a)
            self.b = np.where(out, 0.0, self.b)
            self.out_time = np.where(out, t_end, self.out_time)
            self.burning = b & ~out


def _wrap_pi(x: float) -> float:
    """x in [-pi, pi)."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def grow_rotated(a: float, b: float, theta: float, da: float, db: float, phi: float
                 ) -> tuple[float, float, float]:
    """The fire ellipse (a, b, theta) after a growth increment (da, db) oriented along phi.

    An ellipse is {C + S u : |u| <= 1} with S = R(theta) diag(a, b) R(theta)^T; the growth of one
    step is the small ellipse S_w = R(phi) diag(da, db) R(phi)^T (Huygens' wavelet of the whole
    front).  The new fire is {C + (S + S_w) u}: it lies inside the Minkowski sum of the two (the
    exact Huygens envelope), equals it when phi = theta (the constant-wind case: a += da,
    b += db exactly) and never shrinks (det(S + S_w) >= det S).  After a wind shift its axis
    turns towards the new wind as the new growth accumulates, while the burnt area stays burnt.
    The returned theta is the eigen-axis nearest the old one (theta is continuous: a planner's
    parametric angles do not jump); a is the semi-axis along it (not always the larger one).
    """
    if phi == theta:
        return a + da, b + db, theta
    c, s = math.cos(theta), math.sin(theta)       # libm, as the compiled twin (_kernels)
    cw, sw = math.cos(phi), math.sin(phi)
    p = a * c * c + b * s * s + da * cw * cw + db * sw * sw
    r = a * s * s + b * c * c + da * sw * sw + db * cw * cw
    q = (a - b) * c * s + (da - db) * cw * sw
    psi = 0.5 * math.atan2(2.0 * q, p - r)
    mid = 0.5 * (p + r)
    rad = math.sqrt(0.25 * (p - r) ** 2 + q * q)
    best = None
    for k in range(4):                     # the four axis directions psi + k pi/2
        off = _wrap_pi(psi + 0.5 * np.pi * k - theta)
        if best is None or abs(off) < abs(best[0]):
            best = (off, k)
    off, k = best
    along, across = (mid + rad, mid - rad) if k % 2 == 0 else (mid - rad, mid + rad)
    return along, across, (theta + off) % (2.0 * math.pi)


class WindFireField(FireField):
    """The wind-driven ellipse (docs/wind.md).  Scenario fires: ``a_m`` along the initial downwind
    direction, ``b_m`` across, centre ``(x_m, y_m)``; a fire with a_m = LB b_m has its rear focus
    at the ignition point and keeps it there while the wind holds."""

    moving = True

    def __init__(self, centres, a0, b0, spread: WindSpread, wind,
                 spread_under_spray: bool = False):
        # wind: the scenario's vehicle_sim.wind.Wind (None: calm); not imported here, so the
        # fire model stays below the scenario loader in the import graph (tests/test_layout.py)
        super().__init__(centres, a0, b0, spread.no_wind_rate_mps, spread_under_spray)
        self.spread = spread
        self.wind = wind
        _, phi0 = self.wind_at(0.0)
        self._theta = np.full(self.a.shape, phi0)

    @property
    def theta(self) -> np.ndarray:
        return self._theta

    def wind_at(self, t: float) -> tuple[float, float]:
        """(20-ft wind speed, downwind angle) at t; calm (0, 0) without a [wind] table."""
        return (0.0, 0.0) if self.wind is None else self.wind.at(t)

    def rates_at(self, t: float) -> tuple[float, float, float, float]:
        """(da/dt, db/dt, dc/dt, phi) of the wind in force at t."""
        speed, phi = self.wind_at(t)
        return (*self.spread.rates(speed), phi)

    def step(self, dt: float, quench_m2ps: np.ndarray, t_end: float,
             rates: tuple[float, float, float, float] | None = None) -> None:
        """Advance by ``dt`` under ``rates`` (``rates_at`` of the planner period's start; the
        World reads the wind once per planner period, as the compiled kernel does): grow (and
        move) every fire not held by the quench model, then remove ``quench_m2ps * dt`` of area,
        scaling both semi-axes about the centre."""
        burning = self.burning
        if not burning.any():
            return
        a_r, b_r, c_r, phi = self.rates_at(t_end - dt) if rates is None else rates
        quench_m2ps = np.broadcast_to(np.asarray(quench_m2ps, dtype=float), self.a.shape)
        for j in np.flatnonzero(burning):
            q = float(quench_m2ps[j])
            if self.spread_under_spray or not q > 0.0:
                a_g, b_g, th = grow_rotated(float(self.a[j]), float(self.b[j]),
                                            float(self._theta[j]), a_r * dt, b_r * dt, phi)
                self.centres[j, 0] += c_r * dt * math.cos(phi)
                self.centres[j, 1] += c_r * dt * math.sin(phi)
                self._theta[j] = th
            else:
                a_g, b_g = float(self.a[j]), float(self.b[j])
            area_g = np.pi * a_g * b_g
            new_area = area_g - q * dt
            if new_area <= 0.0:
                self.a[j] = self.b[j] = 0.0
                self.burning[j] = False
                self.out_time[j] = t_end
                continue
            scale = np.sqrt(new_area / area_g)
            self.a[j] = a_g * scale
            self.b[j] = b_g * scale
            self.peak_area[j] = max(self.peak_area[j], np.pi * self.a[j] * self.b[j])


def make_fire_field(scenario, params) -> FireField:
    """The fire model the scenario's ``[fire_model]`` names (``params``: its PhysicsParams)."""
    if params.fire_model == "wind_ellipse":
        return WindFireField(scenario.fire_centres, scenario.fire_a0, scenario.fire_b0,
                             params.wind_spread, scenario.wind, params.spread_under_spray)
    return FireField(scenario.fire_centres, scenario.fire_a0, scenario.fire_b0,
                     params.spread_rate_mps, params.spread_under_spray)
