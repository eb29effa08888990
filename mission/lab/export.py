"""Exports of one mission for GIS tools and notebooks: fire detections and vehicle tracks as
GeoJSON (RFC 7946, WGS-84 longitude/latitude), metrics as CSV (the files: docs/figures.md,
"Exports").

Geodesy: the scenario frame (metres, x east, y north, origin at the south-west corner) is put on
the WGS-84 ellipsoid through ``[area] home_lat_deg/home_lon_deg`` with pyproj's azimuthal
equidistant projection centred on home (``+proj=aeqd``): distances and bearings from home are
exact on the ellipsoid, the scale error over 10 km below 1e-6.  (The SITL's spherical tangent
plane, ``vehicle_sim.protocol.ned_to_geodetic``, departs from it by up to 0.7 % of the distance.)
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mission.lab.experiment import dash, write_csv
from mission.link.runner import MissionResult, run_mission
from vehicle_sim.world.ellipse import front_point
from vehicle_sim.scenario import Scenario

__all__ = ["LocalFrame", "export_mission", "write_exports"]

COORD_DECIMALS = 8          # 1e-8 degree is about 1 mm


class LocalFrame:
    """The scenario frame on WGS-84 through the home position (pyproj)."""

    def __init__(self, home_lat_deg: float, home_lon_deg: float, home_alt_m: float = 0.0,
                 flight_altitude_m: float = 0.0):
        from pyproj import CRS, Transformer
        self.home = (float(home_lat_deg), float(home_lon_deg), float(home_alt_m))
        self.flight_altitude_m = float(flight_altitude_m)
        self.proj = (f"+proj=aeqd +lat_0={float(home_lat_deg)!r} +lon_0={float(home_lon_deg)!r} "
                     "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs")
        self.crs = CRS.from_proj4(self.proj)
        self._fwd = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        self._inv = Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)

    @classmethod
    def from_scenario(cls, scn: Scenario) -> "LocalFrame":
        area = scn.section("area")
        return cls(area.float("home_lat_deg", lo=-90.0, hi=90.0),
                   area.float("home_lon_deg", lo=-180.0, hi=180.0),
                   area.float("home_alt_m"), area.float("flight_altitude_m", lo=0.0))

    def to_lonlat(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """Scenario metres (x east, y north) -> (longitude, latitude) in degrees."""
        lon, lat = self._fwd.transform(np.asarray(x_m, float), np.asarray(y_m, float))
        return np.asarray(lon), np.asarray(lat)

    def to_xy(self, lon_deg, lat_deg) -> tuple[np.ndarray, np.ndarray]:
        """(longitude, latitude) in degrees -> scenario metres (x east, y north)."""
        x, y = self._inv.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return np.asarray(x), np.asarray(y)

    def positions(self, xy) -> list[list[float]]:
        xy = np.asarray(xy, float).reshape(-1, 2)
        lon, lat = self.to_lonlat(xy[:, 0], xy[:, 1])
        return [[round(float(a), COORD_DECIMALS), round(float(b), COORD_DECIMALS)]
                for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]


def _ellipse_ring(c, a: float, b: float, n: int = 64, theta: float = 0.0) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    if theta == 0.0:
        ring = np.stack([c[0] + a * np.cos(t), c[1] + b * np.sin(t)], axis=1)
    else:                                       # a wind-driven fire (docs/wind.md)
        ring = np.stack(front_point(c[0], c[1], a, b, t, theta), axis=1)
    return np.vstack([ring, ring[:1]])          # closed; counter-clockwise (RFC 7946 exterior)


def detections_geojson(scn: Scenario, res: MissionResult, frame: LocalFrame) -> dict:
    tl = res.timeline
    t = np.asarray(tl["t"])
    feats = []
    for f in res.fires:
        props = {"fire": f.index, "detected": f.detection_time_s is not None,
                 "detection_time_s": f.detection_time_s, "extinction_time_s": f.extinction_time_s,
                 "initial_area_m2": f.initial_area_m2, "burnt_area_m2": f.burnt_area_m2,
                 "x_m": f.centre_m[0], "y_m": f.centre_m[1]}
        feats.append({"type": "Feature", "id": f"fire-{f.index}",
                      "geometry": {"type": "Point", "coordinates": frame.positions(f.centre_m)[0]},
                      "properties": {"feature_type": "fire_detection", **props}})
        if f.detection_time_s is not None:
            k = int(min(np.searchsorted(t, f.detection_time_s - 1e-9), len(t) - 1))
            a, b = tl["fire_a_m"][k][f.index], tl["fire_b_m"][k][f.index]
            c, th = f.centre_m, 0.0
            if "fire_centre_m" in tl:           # a moving, rotated fire: where it was then
                c, th = tl["fire_centre_m"][k][f.index], tl["fire_theta_rad"][k][f.index]
            if a > 0 and b > 0:
                feats.append({"type": "Feature", "id": f"fire-{f.index}-front",
                              "geometry": {"type": "Polygon", "coordinates": [
                                  frame.positions(_ellipse_ring(c, a, b, theta=th))]},
                              "properties": {"feature_type": "fire_front_at_detection",
                                             "fire": f.index, "time_s": float(t[k]),
                                             "a_m": a, "b_m": b}})
    return _collection(feats, scn, res, frame)


def tracks_geojson(scn: Scenario, res: MissionResult, frame: LocalFrame) -> dict:
    tl = res.timeline
    pos = np.asarray(tl["positions"], float)             # (k, n, 2)
    roles = np.asarray(tl["roles"], int)
    times = [round(float(x), 3) for x in tl["t"]]
    swarm_of = np.repeat(np.arange(len(res.swarm_sizes)), res.swarm_sizes)
    feats = [{"type": "Feature", "id": f"vehicle-{i}",
              "geometry": {"type": "LineString", "coordinates": frame.positions(pos[:, i])},
              "properties": {"feature_type": "vehicle_track", "vehicle": i, "sysid": i + 1,
                             "swarm": int(swarm_of[i]),
                             "altitude_amsl_m": frame.home[2] + frame.flight_altitude_m,
                             "times_s": times, "roles": roles[:, i].tolist()}}
             for i in range(pos.shape[1])]
    return _collection(feats, scn, res, frame)


def _collection(features: list[dict], scn: Scenario, res: MissionResult, frame: LocalFrame) -> dict:
    # RFC 7946 allows foreign members; "swarmfire" names where the numbers came from.
    return {"type": "FeatureCollection", "features": features,
            "swarmfire": {"scenario": scn.name, "method": res.method, "seed": res.seed,
                          "swarm_sizes": res.swarm_sizes,
                          "home": {"lat_deg": frame.home[0], "lon_deg": frame.home[1],
                                   "alt_m": frame.home[2]},
                          "projection": frame.proj}}


def write_exports(scn: Scenario, res: MissionResult, out_dir: str | Path) -> list[Path]:
    """Write the GeoJSON and CSV files of a recorded mission (``res.timeline`` set)."""
    if res.timeline is None:
        raise ValueError("write_exports needs a mission flown with record=True")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frame = LocalFrame.from_scenario(scn)
    paths = []
    for name, doc in (("detections.geojson", detections_geojson(scn, res, frame)),
                      ("tracks.geojson", tracks_geojson(scn, res, frame))):
        p = out / name
        p.write_text(json.dumps(doc, separators=(",", ":")), encoding="utf-8")
        paths.append(p)
    tl = res.timeline
    n_f = len(res.fires)
    fields = ["t_s", "searching", "mitigating", "fires_detected", "fires_under_mitigation",
              "fires_remaining", "total_fire_area_m2"] + [f"fire_{j}_area_m2" for j in range(n_f)]
    rows = []
    for k, (t, areas) in enumerate(zip(tl["t"], tl["fire_area_m2"])):
        rows.append({"t_s": t, "total_fire_area_m2": float(sum(areas)),
                     **{key: tl[key][k] for key in fields[1:6]},
                     **{f"fire_{j}_area_m2": areas[j] for j in range(n_f)}})
    write_csv(out / "metrics.csv", rows, fields)
    d = res.to_dict()
    write_csv(out / "mission.csv", [dict(d, swarm_sizes=dash(d["swarm_sizes"]),
                                         completed=int(d["completed"]))],
              ["method", "swarm_sizes", "seed", "completed", "detection_time_s", "mission_time_s",
               "fer", "burnt_area_m2", "initial_area_m2", "sim_time_s"])
    write_csv(out / "fires.csv", [dict(vars(f), x_m=f.centre_m[0], y_m=f.centre_m[1])
                                  for f in res.fires],
              ["index", "x_m", "y_m", "initial_area_m2", "detection_time_s", "extinction_time_s",
               "burnt_area_m2"])
    paths += [out / "metrics.csv", out / "mission.csv", out / "fires.csv"]
    return paths


def export_mission(scn: Scenario, method: str, seed: int, out_dir: str | Path,
                   swarm_sizes: list[int] | None = None, every_s: float = 5.0,
                   time_cap_s: float | None = None) -> list[Path]:
    """Fly one mission (recorded every ``every_s`` sim seconds) and write its exports."""
    res = run_mission(scn, method, swarm_sizes, seed, record=True, record_every_s=every_s,
                      time_cap_s=time_cap_s)
    return write_exports(scn, res, out_dir)
