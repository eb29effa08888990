"""One fused estimate per fire from every vehicle's FIRE_REPORTs: a Kalman filter per fire.

Association: FIRE_REPORT carries the fire's index (``fire_id``), so reports are associated by
it; only reports with flags bit 0 (detected, P > gamma: the profile is valid) update the filter.
Reports with P in (0, gamma] (a fire in sensing range, profile NaN) only prove the fire still
burns (they feed the "out" rule).

Filter (filterpy ``KalmanFilter``, symbols as in the book), state and measurement
``x = z = [centre_north_m, centre_east_m, a_m, b_m]`` (a along east = scenario x, b along north):

    predict  x = F x + B u,   P = F P F' + Q dt     F = I, B u = [0, 0, g dt, g dt]
    update   y = z - H x,     K = P H' (H P H' + R)^-1,   H = I

* Growth model: fires do not move; the semi-axes drift at ``growth_mps`` (g; the scenario's
  eq 2 spread rate R when a scenario is given, 0 otherwise) and random-walk with spectral
  density ``q_axis`` = (0.5 m)^2/s, the centre with ``q_centre`` = (0.05 m)^2/s.  Quenching
  shrinks the axes faster than the drift; the measurements pull the estimate down.
* A wind-driven fire (docs/wind.md) also moves downwind and turns with the wind: from such a
  scenario the drift g is the mean of its two semi-axis rates at the initial wind and the centre
  random-walks with q_centre = (sigma_c dc/dt / 1 m)^2, dc/dt the fastest drift of the wind
  schedule: a random-walk filter lags a ramp of slope v by about v sigma_c / sqrt(q), here 1 m
  (measured on tests/data/wind_small.toml: 0.72 m at 250 s, 0.96 m at 600 s); the orientation (FIRE_REPORT.axis_angle, 0 for the paper's fires)
  is not filtered: ``FireTrack.theta`` is the latest detected report's.
* Measurement noise R = diag(sigma_c^2, sigma_c^2, sigma_ax^2, sigma_ax^2) with sigma_c =
  sigma_ax = 5 m by default: what a GCS should assume for a thermal imager's fire profile.
  The simulator's reports are exact (float32), so the estimate lags truth by a fraction of
  one report's change; real imagers would set larger values.
* Time: the report's own ``time_boot_ms`` (sim time in swarmfire), so speed-ups are harmless.
  Reports older than the filter's time are applied without a predict (dt = 0).

A fire is **out** (``out_rule``) when either
  (a) its fused area falls below ``OUT_AREA_M2`` (1 m^2) or a detected report gives a semi-axis
      below 0.5 m, or
  (b) some vehicle has been within ``near_fraction * R_sen`` (0.9 x the sensing radius, 600 m
      in the paper) of the fused centre for more than ``miss_s`` (3 s, three FIRE_REPORT
      periods) of its own sim time without reporting that fire at all.  A burning fire always
      has its front nearer than its centre, so any vehicle that close would report it with
      P > 0: silence there means the fire is gone.
The out time is the time of the fire's last report from anyone (the fire went out within one
report period after it).  A later report revives the fire (out is cleared).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter

from vehicle_sim.protocol import FIRE_FLAG_DETECTED

__all__ = ["FusionParams", "FireTrack", "FireFusion", "OUT_AREA_M2"]

OUT_AREA_M2 = 1.0
OUT_AXIS_M = 0.5


@dataclass(frozen=True)
class FusionParams:
    sigma_centre_m: float = 5.0      # measurement noise, centre (1 sigma)
    sigma_axis_m: float = 5.0        # measurement noise, semi-axes (1 sigma)
    q_centre: float = 0.05 ** 2      # process noise spectral density, centre, m^2/s
    q_axis: float = 0.5 ** 2         # process noise spectral density, axes, m^2/s
    growth_mps: float = 0.0          # drift of each semi-axis (eq 2 spread rate R)
    sensing_radius_m: float = 600.0  # R_sen (scenario [sensors] sensing_radius_m)
    near_fraction: float = 0.9
    miss_s: float = 3.0              # sim seconds of silence near a fire that put it out
    active_s: float = 10.0           # a reporter counts as current for this many sim seconds

    @classmethod
    def from_scenario(cls, scenario, **over) -> "FusionParams":
        from vehicle_sim.scenario.models import PhysicsParams
        p = PhysicsParams.from_scenario(scenario)
        kw = dict(growth_mps=float(p.spread_rate_mps), sensing_radius_m=float(p.sensing_radius_m))
        if p.wind_spread is not None:                 # the wind-driven ellipse
            speeds = [0.0] if scenario.wind is None else [float(u) for u in scenario.wind.speed_mps]
            a_r, b_r, _ = p.wind_spread.rates(speeds[0])
            c_max = max(p.wind_spread.rates(u)[2] for u in speeds)
            sigma_c = over.get("sigma_centre_m", cls.sigma_centre_m)
            kw.update(growth_mps=0.5 * (a_r + b_r),
                      q_centre=max(cls.q_centre, (sigma_c * c_max / 1.0) ** 2))
        kw.update(over)
        return cls(**kw)


@dataclass
class FireTrack:
    fire_id: int
    params: FusionParams = field(repr=False)
    kf: KalmanFilter | None = field(default=None, repr=False)
    t_filter: float = 0.0                     # sim time of the filter state
    detected: bool = False
    first_detection_s: float | None = None
    first_area_m2: float | None = None
    last_seen_s: float | None = None          # latest report of any kind
    last_detected_s: float | None = None
    peak_area_m2: float = 0.0
    n_reports: int = 0
    n_detected_reports: int = 0
    reporters: set[int] = field(default_factory=set)          # every sysid that detected it
    last_report_by: dict[int, float] = field(default_factory=dict, repr=False)  # any report
    last_detect_by: dict[int, float] = field(default_factory=dict, repr=False)
    near_since: dict[int, float] = field(default_factory=dict, repr=False)
    out: bool = False
    out_time_s: float | None = None
    out_reason: str | None = None
    theta: float = 0.0                        # orientation of a (axis_angle), latest report

    # -- the filter ------------------------------------------------------------------------
    def _init_filter(self, z: np.ndarray, t: float) -> None:
        p = self.params
        kf = KalmanFilter(dim_x=4, dim_z=4, dim_u=1)
        kf.x = z.reshape(4, 1).astype(float)
        kf.F = np.eye(4)
        kf.H = np.eye(4)
        kf.B = np.array([[0.0], [0.0], [1.0], [1.0]])
        kf.R = np.diag([p.sigma_centre_m ** 2] * 2 + [p.sigma_axis_m ** 2] * 2)
        kf.P = kf.R.copy()
        self.kf, self.t_filter = kf, t

    def _predict(self, t: float) -> None:
        dt = t - self.t_filter
        if dt <= 0:
            return
        p, kf = self.params, self.kf
        kf.Q = np.diag([p.q_centre * dt] * 2 + [p.q_axis * dt] * 2)
        kf.predict(u=np.array([[p.growth_mps * dt]]))
        kf.x[2:] = np.maximum(kf.x[2:], 0.0)
        self.t_filter = t

    def update(self, z: np.ndarray, t: float) -> None:
        """One detected report's profile ``z = [north, east, a, b]`` at sim time ``t``."""
        if self.kf is None:
            self._init_filter(z, t)
        else:
            self._predict(t)
            self.kf.update(z.reshape(4, 1))
            self.kf.x[2:] = np.maximum(self.kf.x[2:], 0.0)
        self.peak_area_m2 = max(self.peak_area_m2, self.area_m2)

    # -- estimate ----------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray | None:
        return None if self.kf is None else self.kf.x[:, 0]

    @property
    def centre_ne(self) -> tuple[float, float] | None:
        x = self.x
        return None if x is None else (float(x[0]), float(x[1]))

    @property
    def axes(self) -> tuple[float, float] | None:
        x = self.x
        return None if x is None else (float(x[2]), float(x[3]))

    @property
    def area_m2(self) -> float:
        x = self.x
        return 0.0 if x is None or self.out else float(math.pi * x[2] * x[3])

    @property
    def std(self) -> list[float] | None:
        return None if self.kf is None else [float(math.sqrt(max(v, 0.0))) for v in np.diag(self.kf.P)]

    def current_reporters(self, t: float | None) -> int:
        if t is None:
            return 0
        return sum(1 for s in self.last_detect_by.values() if t - s <= self.params.active_s)

    def mark_out(self, reason: str) -> None:
        self.out = True
        self.out_reason = reason
        self.out_time_s = self.last_seen_s


class FireFusion:
    """Every fire's track, keyed by fire id."""

    def __init__(self, params: FusionParams | None = None):
        self.params = params or FusionParams()
        self.tracks: dict[int, FireTrack] = {}
        self.rejected = 0                       # detected reports with non-finite profiles

    def __iter__(self):
        return iter(sorted(self.tracks.values(), key=lambda f: f.fire_id))

    def __len__(self) -> int:
        return len(self.tracks)

    def detected(self) -> list[FireTrack]:
        return [f for f in self if f.detected]

    def report(self, sysid: int, msg, t: float | None = None) -> FireTrack | None:
        """Account one FIRE_REPORT from vehicle ``sysid`` (sim time from the report itself)."""
        if t is None:
            t = msg.time_boot_ms / 1000.0
        fid = int(msg.fire_id)
        tr = self.tracks.get(fid)
        if tr is None:
            tr = self.tracks[fid] = FireTrack(fid, self.params)
        tr.n_reports += 1
        tr.last_report_by[sysid] = max(t, tr.last_report_by.get(sysid, t))
        tr.last_seen_s = t if tr.last_seen_s is None else max(tr.last_seen_s, t)
        if tr.out:                              # a report of an "out" fire: it still burns
            tr.out, tr.out_time_s, tr.out_reason = False, None, None
        if not msg.flags & FIRE_FLAG_DETECTED:
            return tr
        z = np.array([msg.centre_north, msg.centre_east, msg.semi_axis_east, msg.semi_axis_north],
                     dtype=float)
        if not np.all(np.isfinite(z)) or z[2] < 0 or z[3] < 0:
            self.rejected += 1
            return tr
        tr.n_detected_reports += 1
        tr.reporters.add(sysid)
        tr.last_detect_by[sysid] = max(t, tr.last_detect_by.get(sysid, t))
        tr.last_detected_s = t if tr.last_detected_s is None else max(tr.last_detected_s, t)
        if not tr.detected:
            tr.detected = True
            tr.first_detection_s = t
            tr.first_area_m2 = float(math.pi * z[2] * z[3])
        elif tr.first_detection_s is not None and t < tr.first_detection_s:
            tr.first_detection_s = t
        tr.update(z, t)
        theta = float(getattr(msg, "axis_angle", 0.0))    # MAVLink 2 extension field
        if math.isfinite(theta):
            tr.theta = theta
        if z[2] < OUT_AXIS_M or z[3] < OUT_AXIS_M or tr.area_m2 < OUT_AREA_M2:
            tr.mark_out("axes shrank to 0")
        return tr

    def check_out(self, vehicles) -> list[FireTrack]:
        """Apply rule (b) with the vehicles' latest positions; returns fires newly put out.

        ``vehicles``: iterable of objects with ``sysid``, ``north_m``, ``east_m``,
        ``sim_time_s`` (the fleet table's rows; rows whose link is lost should be left out).
        """
        p = self.params
        near_m = p.near_fraction * p.sensing_radius_m
        newly = []
        for tr in self.tracks.values():
            if tr.out or not tr.detected or tr.centre_ne is None:
                continue
            cn, ce = tr.centre_ne
            for v in vehicles:
                if v.north_m is None or v.sim_time_s is None:
                    continue
                t = v.sim_time_s
                if math.hypot(v.north_m - cn, v.east_m - ce) > near_m:
                    tr.near_since.pop(v.sysid, None)
                    continue
                since = tr.near_since.setdefault(v.sysid, t)
                if t < since:                   # vehicle clock went back (restart): start over
                    tr.near_since[v.sysid] = since = t
                evidence = max(since, tr.last_report_by.get(v.sysid, -math.inf))
                if t - evidence > p.miss_s:
                    tr.mark_out(f"sysid {v.sysid} near and silent")
                    newly.append(tr)
                    break
        return newly
