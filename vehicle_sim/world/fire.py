"""Fire spread (eqs 1-2) and quench (eqs 9-13) models.

Each fire j is an ellipse with centre C_fj and semi-axes a_j(t), b_j(t).  Every UAV spraying on its
front removes burning area at the quench area rate r_q = W_r / CF (eqs 10-12); the ellipse keeps its
shape (both semi-axes scale by the same factor) as its area shrinks, and is out at zero area.
Burnt area = the largest area the fire ever had (FER's "increase in fire area").  ``[quench]
model`` "paper": a sprayed fire neither spreads nor moves; "coupled": it keeps spreading
(docs/parameters.md, ``quench.model``).  ``[fire_model] model`` "paper": ``FireField``, eqs 1-2,
both semi-axes growing at R about fixed centres; "wind_ellipse": ``WindFireField``, the
wind-driven ellipse of docs/wind.md (``make_fire_field`` picks one).  The world's step advances the
fields' arrays in place, one fire by ``grow_and_quench``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)
from vehicle_sim.world.ellipse import perimeter
from vehicle_sim.world.spread import WindSpread

__all__ = ["fireline_intensity", "spread_rate", "critical_flow_rate", "quench_area_rate",
           "quench_time", "FireField", "WindFireField", "make_fire_field", "FIRE_MODELS",
           "grow_rotated", "spray_coverage", "quench_rate", "grow_and_quench", "fire_expansion_ratio"]


def fire_expansion_ratio(peak_area, initial_area) -> float:
    """The paper's FER (Table II/III): (total burnt area - total initial area) / total initial
    area, each fire's burnt area its peak (``FireField.peak_area``)."""
    init = initial_area.sum()
    return float((peak_area.sum() - init) / init)

FIRE_MODELS = ("paper", "wind_ellipse")
TWO_PI = 2.0 * math.pi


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


# -- one physics step of a fire (compiled; step.advance calls these) ---------------------------
@njit(cache=True, _nrt=False)
def spray_coverage(angles, count, perimeter_m, swath_m):
    """Length of fire front covered by the union of the swaths of the ``count`` sprayers whose
    nearest front points have the parametric angles ``angles[:count]`` (reduced to [0, 2 pi) and
    sorted in place: the step's scratch array, so one physics step allocates nothing).

    Each sprayer covers an arc of ``swath_m`` centred on its nearest front point (parametric angle
    mapped linearly to arc length).  Overlapping swaths waste water: the quench rate of a fire is
    ``r_q * coverage / swath`` rather than ``N r_q``.
    """
    if count == 0:
        return 0.0
    if count == 1:
        return min(swath_m, perimeter_m)
    # angles mod 2 pi in ascending order by insertion sort (a handful of sprayers per front;
    # np.sort's values, so the same coverage bit for bit)
    for i in range(count):
        x = angles[i] % TWO_PI
        k = i
        while k > 0 and angles[k - 1] > x:
            angles[k] = angles[k - 1]
            k -= 1
        angles[k] = x
    scale = perimeter_m / TWO_PI
    total = 0.0
    for i in range(count):
        nxt = angles[i + 1] * scale if i + 1 < count else angles[0] * scale + perimeter_m
        total += min(nxt - angles[i] * scale, swath_m)
    return total


@njit(cache=True, _nrt=False)
def quench_rate(j, nearest_j, nearest_t, angles, a, b, r_q, swath):
    """Eqs 11-12 with the spray's coverage: the area per second the sprayers whose nearest front
    is fire j's (``nearest_j``, at parametric angles ``nearest_t``) remove from it (``angles``:
    (n,) scratch)."""
    c = np.int64(0)     # not the literal 0: numba would first compile spray_coverage for it
    for i in range(nearest_j.shape[0]):
        if nearest_j[i] == j:
            angles[c] = nearest_t[i]
            c += 1
    if c == 0:
        return 0.0
    return r_q * spray_coverage(angles, c, perimeter(a, b), swath) / swath


@njit(cache=True)
def grow_rotated(a, b, theta, da, db, phi):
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
    c = math.cos(theta)
    s = math.sin(theta)
    cw = math.cos(phi)
    sw = math.sin(phi)
    p = a * c * c + b * s * s + da * cw * cw + db * sw * sw
    r = a * s * s + b * c * c + da * sw * sw + db * cw * cw
    q = (a - b) * c * s + (da - db) * cw * sw
    psi = 0.5 * math.atan2(2.0 * q, p - r)
    mid = 0.5 * (p + r)
    rad = math.sqrt(0.25 * (p - r) ** 2 + q * q)
    best_off = 0.0
    best_k = -1
    for k in range(4):                     # the four axis directions psi + k pi/2
        off = (psi + 0.5 * math.pi * k - theta + math.pi) % TWO_PI - math.pi    # in [-pi, pi)
        if best_k < 0 or abs(off) < abs(best_off):
            best_off = off
            best_k = k
    if best_k % 2 == 0:
        return mid + rad, mid - rad, (theta + best_off) % TWO_PI
    return mid - rad, mid + rad, (theta + best_off) % TWO_PI


@njit(cache=True, _nrt=False)
def grow_and_quench(j, q, t_end, dt, growth, spread_under_spray, moving, centres, a, b, theta,
                    burning, peak, out_time):
    """Fire j over one step ``dt``: spread, then remove ``q dt`` of area (eqs 12-13), scaling
    both semi-axes about the centre; out (a = b = 0, ``out_time`` = t_end) when nothing is left.

    ``growth`` = (da/dt, db/dt, dc/dt, phi): the paper's fire (not ``moving``) grows both
    semi-axes at R = da/dt = db/dt; the wind-driven one along phi (``grow_rotated``), its centre
    moving downwind at dc/dt (cos phi, sin phi precomputed in growth[4:6]).  The "paper" quench
    model (not ``spread_under_spray``) holds a sprayed fire (q > 0): it neither grows nor moves.
    Burnt area: the largest area after the step (the paper's fire books the computed area, the
    wind's the area of the scaled axes; each as its archived runs were flown)."""
    a_g = a[j]
    b_g = b[j]
    if spread_under_spray or not q > 0.0:
        if moving:
            a_g, b_g, theta[j] = grow_rotated(a_g, b_g, theta[j], growth[0] * dt,
                                              growth[1] * dt, growth[3])
            centres[j, 0] += growth[2] * dt * growth[4]
            centres[j, 1] += growth[2] * dt * growth[5]
        else:
            a_g = a_g + growth[0] * dt
            b_g = b_g + growth[1] * dt
    area_g = math.pi * a_g * b_g
    new_area = area_g - q * dt
    if new_area <= 0.0:
        a[j] = 0.0
        b[j] = 0.0
        burning[j] = False
        out_time[j] = t_end
        return
    scale = math.sqrt(new_area / area_g)
    a[j] = a_g * scale
    b[j] = b_g * scale
    area = new_area if not moving else math.pi * a[j] * b[j]
    if area > peak[j]:
        peak[j] = area


# -- the fires' state --------------------------------------------------------------------------
class FireField:
    """State of all fires, as arrays (one entry per fire), advanced in place by the world's step."""

    moving = False        # centres fixed and theta 0: the paper's axis-aligned ellipses

    def __init__(self, centres: np.ndarray, a0: np.ndarray, b0: np.ndarray, spread_rate_mps: float,
                 spread_under_spray: bool = False):
        self.spread_under_spray = bool(spread_under_spray)     # "coupled" model when True
        self.centres = np.array(centres, dtype=float)
        self.a0 = np.array(a0, dtype=float)
        self.b0 = np.array(b0, dtype=float)
        self.R = float(spread_rate_mps)
        self.n = int(self.a0.shape[0])
        self.initial_area = np.pi * self.a0 * self.b0
        self.a = self.a0.copy()
        self.b = self.b0.copy()
        self.burning = np.ones(self.a.shape, dtype=bool)
        self.peak_area = self.area.copy()
        self.out_time = np.full(self.a.shape, np.nan)
        self.theta = np.zeros(self.a.shape)   # orientation of semi-axis a, anticlockwise from +x

    @property
    def area(self) -> np.ndarray:
        return np.pi * self.a * self.b

    @property
    def perimeter(self) -> np.ndarray:
        return np.array([perimeter(float(a), float(b)) for a, b in zip(self.a, self.b)])

    def step(self, dt: float, quench_m2ps, t_end: float) -> None:
        """Every burning fire over ``dt`` ending at ``t_end``, fire j losing ``quench_m2ps[j] dt``
        of area (scalar: the same for all): ``grow_and_quench`` with the growth in force at the
        step's start, as the world's step calls it (for tests and readers)."""
        q = np.broadcast_to(np.asarray(quench_m2ps, dtype=float), self.a.shape)
        t_s, *rates = self.growth_table()
        i = max(int(np.searchsorted(t_s, t_end - dt + 1e-9, side="right")) - 1, 0)
        a_r, b_r, c_r, phi = (float(r[i]) for r in rates)
        growth = (a_r, b_r, c_r, phi, math.cos(phi), math.sin(phi))
        for j in np.flatnonzero(self.burning):
            grow_and_quench(int(j), float(q[j]), float(t_end), float(dt), growth,
                            self.spread_under_spray, self.moving, self.centres, self.a, self.b,
                            self.theta, self.burning, self.peak_area, self.out_time)

    def growth_table(self) -> tuple:
        """(t_s, da/dt, db/dt, dc/dt, phi) per entry of the wind schedule: one entry of the
        paper's constant R here."""
        one = np.ones(1)
        return (np.zeros(1), self.R * one, self.R * one, np.zeros(1), np.zeros(1))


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
        self.theta = np.full(self.a.shape, self.rates_at(0.0)[3])

    def rates_at(self, t: float) -> tuple[float, float, float, float]:
        """(da/dt, db/dt, dc/dt, phi) of the wind in force at t (calm without a [wind] table)."""
        speed, phi = (0.0, 0.0) if self.wind is None else self.wind.at(t)
        return (*self.spread.rates(speed), phi)

    def growth_table(self) -> tuple:
        """(t_s, da/dt, db/dt, dc/dt, phi) per entry of the wind schedule (calm: one entry)."""
        t_s = np.zeros(1) if self.wind is None else np.asarray(self.wind.t_s, dtype=float)
        rates = np.array([self.rates_at(float(t)) for t in t_s], dtype=float).reshape(-1, 4)
        return (t_s, *rates.T.copy())


def make_fire_field(scenario, params) -> FireField:
    """The fire model the scenario's ``[fire_model]`` names (``params``: its PhysicsParams)."""
    if params.fire_model == "wind_ellipse":
        return WindFireField(scenario.fire_centres, scenario.fire_a0, scenario.fire_b0,
                             params.wind_spread, scenario.wind, params.spread_under_spray)
    return FireField(scenario.fire_centres, scenario.fire_a0, scenario.fire_b0,
                     params.spread_rate_mps, params.spread_under_spray)
