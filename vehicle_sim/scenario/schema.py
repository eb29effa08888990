"""Scenario files: one TOML file holds the area, the fires and every model parameter.

The scenario is the contract shared by the simulator, the mission layer and the ground station, so
it lives beside the wire protocol in ``vehicle_sim`` (which imports nothing else of the project).
Every field is validated before a simulation starts; an error names the file, the field and what
was expected (see ``ScenarioError``).  ``docs/parameters.md`` gives the source of every value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_sim.scenario.keys import KNOWN, unknown_key
from vehicle_sim.world.resources import (FAILSAFE_ACTIONS, BatteryBase, BatterySpec, WaterSource,
                                   WaterSpec)
from vehicle_sim.world.wind import Wind

__all__ = ["ScenarioError", "Section", "Scenario", "default_scenario_path", "parse_wind",
           "REPRODUCES"]

# [scenario] reproduces: what a scenario declares itself the reproduction of.  "paper": the MSCIDC
# paper's Sec. IV scenario (15 UAVs, Table I's fires), so the tables set the paper's own values
# beside ours; a scenario without it gets its own numbers only (docs/parameters.md).
REPRODUCES = ("paper",)


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names file, field and expectation."""


def default_scenario_path() -> Path:
    """The paper's scenario, shipped with the package."""
    return Path(str(resources.files("mission").joinpath("scenarios/paper.toml")))


class Section:
    """Typed, validated read access to one ``[table]`` of a scenario file."""

    def __init__(self, data: dict[str, Any], name: str, source: str):
        self._data = data
        self.name = name
        self.source = source

    def __contains__(self, key: str) -> bool:
        self._known(key)
        return key in self._data

    def _where(self, key: str) -> str:
        return f"{self.source}: [{self.name}] {key}"

    def _known(self, key: str) -> None:
        """A key the code reads must be in the schema's list (keys.KNOWN), or files that hold it
        would be refused as holding an unknown key: a programming error, caught by any test that
        reads the key."""
        known = KNOWN.get(self.name.split(" #")[0])
        if known is not None and key not in known:
            raise ScenarioError(f"{self._where(key)}: read by the code but missing from "
                                f"vehicle_sim/scenario/keys.py KNOWN")

    def _get(self, key: str) -> Any:
        self._known(key)
        if key not in self._data:
            raise ScenarioError(f"{self._where(key)}: missing (expected a value)")
        return self._data[key]

    def _bounded(self, key: str, value, what: str, lo, hi, lo_open: bool, hi_open: bool):
        """``value`` if within [lo, hi] (an open end excludes the bound), else a ScenarioError."""
        if lo is not None and (value < lo or (lo_open and value == lo)):
            rel = ">" if lo_open else ">="
            raise ScenarioError(f"{self._where(key)}: expected {what} {rel} {lo}, got {value!r}")
        if hi is not None and (value > hi or (hi_open and value == hi)):
            rel = "<" if hi_open else "<="
            raise ScenarioError(f"{self._where(key)}: expected {what} {rel} {hi}, got {value!r}")
        return value

    def float(self, key: str, *, lo: float | None = None, hi: float | None = None,
              lo_open: bool = False, hi_open: bool = False) -> float:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{self._where(key)}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{self._where(key)}: expected a finite number, got {value!r}")
        return self._bounded(key, float(value), "a number", lo, hi, lo_open, hi_open)

    def positive(self, key: str, **bounds) -> float:
        """``float`` with ``lo=0.0, lo_open=True``: a number > 0."""
        return self.float(key, lo=0.0, lo_open=True, **bounds)

    def int(self, key: str, *, lo: int | None = None, hi: int | None = None) -> int:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{self._where(key)}: expected an integer, got {value!r}")
        return self._bounded(key, value, "an integer", lo, hi, False, False)

    def str(self, key: str, default: str | None = None) -> str:
        self._known(key)
        if default is not None and key not in self._data:
            return default
        value = self._get(key)
        if not isinstance(value, str):
            raise ScenarioError(f"{self._where(key)}: expected a string, got {value!r}")
        return value

    def choice(self, key: str, choices: tuple[str, ...]) -> str:
        """A string that must be one of ``choices`` (a named reading or model variant)."""
        value = self._get(key)
        if not isinstance(value, str) or value not in choices:
            raise ScenarioError(f"{self._where(key)}: expected one of "
                                f"{', '.join(repr(c) for c in choices)}, got {value!r}")
        return value

    def int_list(self, key: str, *, lo: int = 1) -> list[int]:
        return _ints(self._get(key), lo, self._where(key))

    def int_lists(self, key: str, *, lo: int = 1) -> list[list[int]]:
        value = self._get(key)
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{self._where(key)}: expected a list of lists of integers, got {value!r}")
        return [_ints(row, lo, f"{self._where(key)}[{i}]") for i, row in enumerate(value)]


def _ints(value: Any, lo: int, where: str) -> list[int]:
    """A non-empty list of integers >= lo (booleans refused), or a ScenarioError at ``where``."""
    if not isinstance(value, list) or not value or not all(
        isinstance(v, int) and not isinstance(v, bool) and v >= lo for v in value
    ):
        raise ScenarioError(f"{where}: expected a non-empty list of integers >= {lo}, got {value!r}")
    return list(value)


def _optional_table(data: dict[str, Any], name: str, source: str) -> dict[str, Any] | None:
    """The ``[name]`` table, None when absent; a ScenarioError when it is not a table."""
    table = data.get(name)
    if table is not None and not isinstance(table, dict):
        raise ScenarioError(f"{source}: [{name}]: expected a TOML table")
    return table


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: the raw tables plus the geometry every part needs."""

    path: str
    data: dict[str, Any] = field(repr=False)
    name: str
    width_m: float
    height_m: float
    fire_centres: np.ndarray     # (n_f, 2) m, scenario frame (x east, y north)
    fire_a0: np.ndarray          # (n_f,) m, semi-axis along x (along the wind: docs/wind.md)
    fire_b0: np.ndarray          # (n_f,) m, semi-axis along y (across the wind: docs/wind.md)
    wind: Wind | None = None     # [wind] (vehicle_sim.world.wind), None when absent
    water: WaterSpec | None = None       # [water] (issue 14): None = unlimited water
    battery: BatterySpec | None = None   # [battery] (issue 14): None = no battery model
    reproduces: str | None = None        # [scenario] reproduces: "paper" = the paper's Sec. IV

    def section(self, name: str) -> Section:
        table = self.data.get(name)
        if not isinstance(table, dict):
            raise ScenarioError(f"{self.path}: [{name}]: missing table (expected a TOML table)")
        return Section(table, name, self.path)

    @property
    def n_fires(self) -> int:
        return int(self.fire_centres.shape[0])

    @property
    def initial_fire_area_m2(self) -> float:
        return float(np.sum(np.pi * self.fire_a0 * self.fire_b0))

    def with_overrides(self, overrides: dict[str, dict[str, Any]]) -> "Scenario":
        """A copy with some ``{table: {key: value}}`` replaced (sensitivity sweeps, tests)."""
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.data.items()}
        for table, values in overrides.items():
            data.setdefault(table, {}).update(values)
        return parse_scenario(data, self.path + " (with overrides)")


def parse_scenario(data: dict[str, Any], source: str) -> Scenario:
    """Validate the geometry part of a scenario; model sections are validated by their users.
    Every table and key must be one the schema knows (``keys.KNOWN``)."""
    problem = unknown_key(data, source)
    if problem:
        raise ScenarioError(problem)
    scenario = Section(data.get("scenario", {}), "scenario", source)
    area_tbl = data.get("area")
    if not isinstance(area_tbl, dict):
        raise ScenarioError(f"{source}: [area]: missing table (expected width_m, height_m, ...)")
    area = Section(area_tbl, "area", source)
    width = area.positive("width_m")
    height = area.positive("height_m")
    fires = data.get("fires")
    if not isinstance(fires, list) or not fires:
        raise ScenarioError(f"{source}: [[fires]]: expected at least one [[fires]] entry")
    centres, a0, b0 = [], [], []
    for i, f in enumerate(fires):
        if not isinstance(f, dict):
            raise ScenarioError(f"{source}: [[fires]] #{i + 1}: expected a table")
        sec = Section(f, f"fires #{i + 1}", source)
        centres.append(_xy(sec, width, height))
        a0.append(sec.positive("a_m"))
        b0.append(sec.positive("b_m"))
    return Scenario(
        path=source, data=data, name=scenario.str("name", default=Path(source).stem),
        width_m=width, height_m=height,
        fire_centres=np.asarray(centres, dtype=float),
        fire_a0=np.asarray(a0, dtype=float),
        fire_b0=np.asarray(b0, dtype=float),
        wind=parse_wind(data, source),
        water=parse_water(data, source, width, height),
        battery=parse_battery(data, source, width, height),
        reproduces=(scenario.choice("reproduces", REPRODUCES) if "reproduces" in scenario
                    else None),
    )


def parse_wind(data: dict[str, Any], source: str) -> "Wind | None":
    """The ``[wind]`` table of a scenario, or None when absent."""
    tbl = _optional_table(data, "wind", source)
    if tbl is None:
        return None
    sec = Section(tbl, "wind", source)
    if "schedule" not in tbl:
        return Wind(np.zeros(1), np.array([sec.float("speed_mps", lo=0.0)]),
                    np.array([sec.float("direction_deg", lo=0.0, hi=360.0)]))
    rows = tbl["schedule"]
    where = f"{source}: [wind] schedule"
    if not isinstance(rows, list) or not rows:
        raise ScenarioError(f"{where}: expected a non-empty list of [t_s, speed_mps, direction_deg]")
    for i, row in enumerate(rows):
        ok = (isinstance(row, list) and len(row) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in row))
        if not ok:
            raise ScenarioError(f"{where}[{i}]: expected [t_s, speed_mps, direction_deg] numbers, "
                                f"got {row!r}")
        if row[1] < 0 or not 0 <= row[2] <= 360:
            raise ScenarioError(f"{where}[{i}]: expected speed_mps >= 0 and 0 <= direction_deg "
                                f"<= 360, got {row!r}")
        if (i == 0 and row[0] != 0) or (i > 0 and row[0] <= rows[i - 1][0]):
            raise ScenarioError(f"{where}[{i}]: expected times strictly increasing from 0, "
                                f"got t_s = {row[0]!r}")
    for key in ("speed_mps", "direction_deg"):
        if key in tbl:
            raise ScenarioError(f"{source}: [wind] {key}: give either {key} or schedule, not both")
    return Wind(*np.array(rows, dtype=float).T.copy())      # (t_s, speed_mps, direction_deg)


# -- issue 14: [water] and [battery] (vehicle_sim.world.resources) ------------------------------------
def _entries(section, key: str, table: dict[str, Any], source: str) -> list:
    rows = table.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ScenarioError(f"{source}: [[{section}.{key}]]: expected an array of tables")
    return rows


def _xy(sec: Section, width: float, height: float) -> tuple[float, float]:
    """``x_m``, ``y_m``: a point of the area."""
    return sec.float("x_m", lo=0.0, hi=width), sec.float("y_m", lo=0.0, hi=height)


def parse_water(data: dict[str, Any], source: str, width: float, height: float) -> WaterSpec | None:
    """``[water]`` (None when absent: unlimited water, the paper's model)."""
    table = _optional_table(data, "water", source)
    if table is None:
        return None
    sec = Section(table, "water", source)
    cap = sec.positive("tank_capacity_kg")
    hold = sec.positive("hold_speed_mps")
    rows = _entries("water", "sources", table, source)
    if not rows:
        raise ScenarioError(f"{source}: [[water.sources]]: expected at least one water source "
                            "(x_m, y_m, radius_m, refill_rate_kg_per_s or refill_time_s)")
    sources = []
    for i, row in enumerate(rows):
        s = Section(row, f"water.sources #{i + 1}", source)
        x, y = _xy(s, width, height)
        has_rate, has_time = "refill_rate_kg_per_s" in row, "refill_time_s" in row
        if has_rate == has_time:
            raise ScenarioError(f"{source}: [water.sources #{i + 1}]: expected exactly one of "
                                f"refill_rate_kg_per_s, refill_time_s")
        sources.append(WaterSource(x, y, s.positive("radius_m"),
                                   s.positive("refill_rate_kg_per_s") if has_rate else None,
                                   s.positive("refill_time_s") if has_time else None))
    return WaterSpec(cap, hold, tuple(sources))


def parse_battery(data: dict[str, Any], source: str, width: float,
                  height: float) -> BatterySpec | None:
    """``[battery]`` (None when absent: no battery, the paper's model)."""
    table = _optional_table(data, "battery", source)
    if table is None:
        return None
    s = Section(table, "battery", source)
    low = s.positive("low_frac", hi=1.0, hi_open=True)
    crit = s.float("critical_frac", lo=0.0, hi=low, lo_open=True)
    if crit >= low:
        raise ScenarioError(f"{source}: [battery] critical_frac: expected a number < low_frac "
                            f"({low}), got {crit!r}")
    empty = s.positive("cell_empty_v")
    full = s.float("cell_full_v", lo=empty, lo_open=True)
    bases = []
    for i, row in enumerate(_entries("battery", "bases", table, source)):
        b = Section(row, f"battery.bases #{i + 1}", source)
        x, y = _xy(b, width, height)
        bases.append(BatteryBase(x, y, b.positive("radius_m"), b.float("swap_time_s", lo=0.0)))
    spec = BatterySpec(
        capacity_wh=s.positive("capacity_wh"),
        airframe_mass_kg=s.positive("airframe_mass_kg"),
        rotor_disc_area_m2=s.positive("rotor_disc_area_m2"),
        drag_area_m2=s.float("drag_area_m2", lo=0.0),
        power_efficiency=s.positive("power_efficiency", hi=1.0),
        avionics_power_w=s.float("avionics_power_w", lo=0.0),
        air_density_kg_per_m3=s.positive("air_density_kg_per_m3"),
        hold_speed_mps=s.positive("hold_speed_mps"),
        low_frac=low, low_action=s.choice("low_action", FAILSAFE_ACTIONS),
        critical_frac=crit, critical_action=s.choice("critical_action", FAILSAFE_ACTIONS),
        land_speed_mps=s.positive("land_speed_mps"),
        rtl_acceptance_radius_m=s.positive("rtl_acceptance_radius_m"),
        cells=s.int("cells", lo=1, hi=14),
        cell_empty_v=empty, cell_full_v=full,
        internal_resistance_ohm=s.float("internal_resistance_ohm", lo=0.0),
        bases=tuple(bases),
    )
    if not math.isfinite(spec.capacity_j):
        raise ScenarioError(f"{source}: [battery] capacity_wh: too large")
    return spec
