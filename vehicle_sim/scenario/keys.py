"""Every table and key a scenario file may hold (the current schema), and the check that a file
holds no other: a misspelt key is an error naming it and the nearest known one, never a value
silently ignored (an optional key such as ``fleet.baseline_start`` misspelt would otherwise fly
its default).  docs/parameters.md gives each key's meaning and source.

A key added to the scenario contract is added here too (tests/test_scenario_upgrade.py checks
that every shipped scenario and every key the code reads is known).
"""
from __future__ import annotations

import difflib
from typing import Any

__all__ = ["KNOWN", "ARRAYS", "MOISTURES", "FUEL_CONSTANTS", "unknown_key"]

# [fire_model]'s fuel bed: a standard fuel model's moistures, or its constants (models._wind_spread)
MOISTURES = ("moisture_1h", "moisture_10h", "moisture_100h", "moisture_live_herbaceous",
             "moisture_live_woody")
FUEL_CONSTANTS = ("no_wind_rate_mps", "wind_factor_coefficient", "wind_factor_exponent",
                  "max_midflame_wind_mps", "wind_adjustment_factor")

KNOWN: dict[str, frozenset[str]] = {name: frozenset(keys) for name, keys in {
    "scenario": ("name", "description", "schema", "reproduces"),
    "area": ("width_m", "height_m", "flight_altitude_m", "home_lat_deg", "home_lon_deg",
             "home_alt_m"),
    "fires": ("x_m", "y_m", "a_m", "b_m"),
    "fire_spread": ("alpha", "beta", "flame_length_m", "heat_of_combustion_kj_per_kg",
                    "fuel_load_kg_per_m2"),
    "quench": ("c", "nu", "water_rate_kg_per_s", "spray_swath_m", "spray_range_m", "model"),
    "uav": ("lambda_per_s", "tau_m", "cruise_speed_mps", "max_speed_mps", "quench_speed_mps"),
    "sensors": ("ambient_temperature_k", "front_excess_temperature_k",
                "temperature_decay_length_m", "temperature_noise_k", "dtdt_noise_k_per_s",
                "sigma_m", "gamma", "sensing_radius_m"),
    "search": ("xi_k", "k_phi_rad", "k_e_per_k", "levy_mu", "levy_max_leg", "levy_step_m",
               "brownian_step_m", "waypoint_tolerance_m", "brownian_leg"),
    "swarm": ("radius_m", "member_waypoints"),
    "mitigation": ("k_m", "delta_theta_rad"),
    "merging": ("gamma0", "delta_a_m2", "delta_f", "delta_s", "repulsion"),
    "baselines": ("dfc_gain", "oms_cone_rad", "oms_variant", "dfc_rules", "dfc_footprint_m2"),
    "fleet": ("n_uavs", "table2_swarms", "table3_swarms", "start_margin_m", "baseline_start"),
    "simulation": ("physics_dt_s", "planner_dt_s", "time_cap_s"),
    "objective": ("w1", "w2", "w3_m2_per_s"),
    "fire_model": ("model", "fuel_model", *MOISTURES, *FUEL_CONSTANTS),
    "wind": ("speed_mps", "direction_deg", "schedule"),
    "water": ("tank_capacity_kg", "hold_speed_mps", "sources"),
    "water.sources": ("x_m", "y_m", "radius_m", "refill_rate_kg_per_s", "refill_time_s"),
    "battery": ("capacity_wh", "airframe_mass_kg", "rotor_disc_area_m2", "drag_area_m2",
                "power_efficiency", "avionics_power_w", "air_density_kg_per_m3",
                "hold_speed_mps", "low_frac", "low_action", "critical_frac", "critical_action",
                "land_speed_mps", "rtl_acceptance_radius_m", "cells", "cell_empty_v",
                "cell_full_v", "internal_resistance_ohm", "bases"),
    "battery.bases": ("x_m", "y_m", "radius_m", "swap_time_s"),
    "resource_policy": ("battery_reserve_frac", "call_in_below_frac"),
}.items()}

# arrays of tables: [[fires]] at the top, [[water.sources]] and [[battery.bases]] inside a table
ARRAYS = frozenset({"fires", "water.sources", "battery.bases"})
_TOP = frozenset(name for name in KNOWN if "." not in name)


def _nearest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, sorted(choices), n=1, cutoff=0.6)
    return f"did you mean {close[0]!r}?" if close else f"known: {', '.join(sorted(choices))}"


def _table_problem(table: dict[str, Any], name: str, source: str, where: str) -> str | None:
    known = KNOWN[name]
    for key, value in table.items():
        if key not in known:
            return f"{source}: [{where}] {key}: unknown key ({_nearest(key, known)})"
        sub = f"{name}.{key}"
        if sub in ARRAYS and isinstance(value, list):
            for i, row in enumerate(value):
                problem = (_table_problem(row, sub, source, f"{sub} #{i + 1}")
                           if isinstance(row, dict) else None)
                if problem:
                    return problem
    return None


def unknown_key(data: dict[str, Any], source: str) -> str | None:
    """The first table or key of ``data`` the schema does not know, as an error message naming it
    and the nearest known one; None when every key is known (``parse_scenario`` raises it)."""
    for name, value in data.items():
        if name not in _TOP:
            return f"{source}: [{name}]: unknown table ({_nearest(name, _TOP)})"
        rows = value if name in ARRAYS and isinstance(value, list) else [value]
        for i, row in enumerate(rows):
            where = f"{name} #{i + 1}" if name in ARRAYS else name
            problem = _table_problem(row, name, source, where) if isinstance(row, dict) else None
            if problem:
                return problem
    return None
