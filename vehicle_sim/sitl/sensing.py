"""Fire sensing on the wire: THERMAL_READING, FIRE_REPORT and their STATUSTEXT announcements.

Values come from the world's latest observation (eq 8 detection probability, noisy temperature
and dT/dt).  FIRE_REPORT goes out for every fire within the sensing radius (P > 0); its profile
(centre, semi-axes, and the orientation axis_angle of a wind-driven fire: a MAVLink 2 extension
field, 0 for the paper's fires) is filled only when P > gamma (flags bit 0), NaN otherwise, so a vehicle
never reports a profile it cannot see (the seam's information structure).  When a vehicle first
detects a fire (and again every ``ANNOUNCE_EVERY_S`` sim seconds while it sees it) it also says so
in a STATUSTEXT that stock ground stations show, e.g. ``FIRE 2 12.054123,77.018345 300x250m P0.93
h045``.
"""
from __future__ import annotations

import math

import numpy as np

from vehicle_sim.protocol import FIRE_FLAG_DETECTED, ned_to_geodetic, scenario_to_ned

__all__ = ["thermal_reading", "fire_reports", "fire_out", "announce"]

ANNOUNCE_EVERY_S = 60.0
MAV_SEVERITY_NOTICE = 5


def _bearing(p: np.ndarray, c: np.ndarray) -> float:
    d = c - p          # scenario frame: x east, y north; bearing clockwise from north
    return math.atan2(d[0], d[1]) % (2 * math.pi)


def thermal_reading(sim, v):
    obs, i = sim.obs, v.instance
    P = obs.P[i]
    j = int(np.argmax(P)) if P.size and P.max() > 0 else 255
    T = float(obs.T[i])
    return [v.mav.thermal_reading_encode(
        sim.time_boot_ms(), sim.tick_number(), sim.physics.ambient_temperature_k + T, T,
        float(obs.dTdt[i]), float(P[j]) if j != 255 else 0.0, j)]


def fire_reports(sim, v):
    obs, i = sim.obs, v.instance
    fires, p, h = sim.world.fires, obs.p[i], sim.home
    out = []
    for j in np.flatnonzero(obs.P[i] > 0.0):
        j = int(j)
        P = float(obs.P[i, j])
        c = fires.centres[j]
        if P > sim.physics.gamma:
            flags = FIRE_FLAG_DETECTED
            n, e, _ = scenario_to_ned(float(c[0]), float(c[1]))
            lat, lon, _ = ned_to_geodetic(n, e, 0.0, h[0], h[1], h[2])
            a, b = float(fires.a[j]), float(fires.b[j])
            theta = float(fires.theta[j]) if fires.moving else 0.0
            ilat, ilon = int(round(lat * 1e7)), int(round(lon * 1e7))
        else:
            flags, ilat, ilon = 0, 0, 0
            n = e = a = b = theta = math.nan
        dist = sim.physics.sigma_m * math.sqrt(max(0.0, -2.0 * math.log(P)))   # eq 8 inverted
        out.append(v.mav.fire_report_encode(
            sim.time_boot_ms(), sim.tick_number(), j, flags, P, n, e, ilat, ilon, a, b,
            _bearing(p, c), dist, theta))
    return out


def fire_out(sim, v, fires=None):
    """FIRE_OUT for every fire the world has put out (or those of ``fires``): simulator truth for
    metrics, never for planning: the out time and the exact peak area.  Empty while all burn."""
    f = sim.world.fires
    return [v.mav.fire_out_encode(sim.time_boot_ms(), j, int(round(float(f.out_time[j]) * 1000.0)),
                                  float(f.peak_area[j]))
            for j in sorted(sim.fires_out() if fires is None else fires)]


def announce(sim, v) -> None:
    """STATUSTEXT for fires this vehicle detects (P > gamma), rate-limited in sim time."""
    obs, i = sim.obs, v.instance
    fires, h = sim.world.fires, sim.home
    for j in np.flatnonzero(obs.P[i] > sim.physics.gamma):
        j = int(j)
        if sim.t - v.announced.get(j, -math.inf) < ANNOUNCE_EVERY_S:
            continue
        v.announced[j] = sim.t
        c = fires.centres[j]
        lat, lon, _ = ned_to_geodetic(float(c[1]), float(c[0]), 0.0, h[0], h[1], h[2])
        hdg = math.degrees(_bearing(obs.p[i], c))
        v.statustext(MAV_SEVERITY_NOTICE,
                     f"FIRE {j} {lat:.6f},{lon:.6f} {fires.a[j]:.0f}x{fires.b[j]:.0f}m "
                     f"P{obs.P[i, j]:.2f} h{hdg:03.0f}")
