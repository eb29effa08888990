"""The fuel-bed constants of a wind-driven scenario's [fire_model], and the reference values of
tests/data/pyretechnics_gr2.json, computed by pyretechnics (Rothermel 1972 surface spread with the
Scott & Burgan 2005 fuel models).

pyretechnics is NOT a dependency of swarmfire (docs/wind.md: its community licence excludes
commercial use, and it pins numpy~=1.26 / scipy~=1.12 against the numpy 2 that numba and the rest
of the project use).  Run this script in a venv of its own:

    python3.11 -m venv /tmp/pyrt && /tmp/pyrt/bin/pip install pyretechnics==2026.10.20
    /tmp/pyrt/bin/python docs/data/pyretechnics_fuel.py 102 > tests/data/pyretechnics_gr2.json
    /tmp/pyrt/bin/python docs/data/pyretechnics_fuel.py --all > tests/data/pyretechnics_fuels.json

Argument: the fuel model number (102 = GR2).  Moistures: Scott & Burgan's D2L2 scenario.
``--all``: the no-wind rate, wind factor and wind limit of all 40 Scott & Burgan models at two
moisture scenarios (D2L2 and D1L1: dead 3/4/5 %, live 30/60 %), the reference of
vehicle_sim/world/rothermel.py.
"""
import json
import sys

import pyretechnics.fuel_models as fm
import pyretechnics.surface_fire as sf

NAMES = {101: "GR", 121: "GS", 141: "SH", 161: "TU", 181: "TL", 201: "SB"}


def constants(number, moisture):
    base = sf.calc_surface_fire_behavior_no_wind_no_slope(
        fm.moisturize(fm.get_fuel_model(number), moisture), 1.0)
    B = float(base["_phiW_expnt"])
    return {"no_wind_rate_mps": base["base_spread_rate"] / 60.0,
            "wind_factor_coefficient": base["_phiW_scalr"] * 60.0 ** B,
            "wind_factor_exponent": B,
            "max_midflame_wind_mps": base["max_effective_wind_speed"] / 60.0}


if sys.argv[1:] == ["--all"]:
    rows = []
    for num in fm.list_fuel_model_numbers():
        if num < 101 or not fm.get_fuel_model(num)["burnable"]:
            continue
        first = max(k for k in NAMES if k <= num)
        name = f"{NAMES[first]}{num - first + 1}"
        for moist in ([0.06, 0.07, 0.08, 0.0, 0.60, 0.90], [0.03, 0.04, 0.05, 0.0, 0.30, 0.60]):
            rows.append({"fuel_model": name, "number": num, "moisture": moist,
                         **constants(num, moist)})
    print(json.dumps({"pyretechnics": "2026.10.20", "rows": rows}, indent=1))
    sys.exit(0)

number = int(sys.argv[1]) if len(sys.argv) > 1 else 102
moisture = [0.06, 0.07, 0.08, 0.0, 0.60, 0.90]   # 1-h, 10-h, 100-h, dead herb, live herb, woody
model = fm.moisturize(fm.get_fuel_model(number), moisture)
base = sf.calc_surface_fire_behavior_no_wind_no_slope(model, 1.0)
depth_ft = float(model["delta"])
waf = sf.calc_midflame_wind_speed(1.0, depth_ft, 0.0, 0.0)       # unsheltered: Andrews 2012 eq 6
B = float(base["_phiW_expnt"])
out = {
    "pyretechnics": "2026.10.20", "fuel_model_number": number, "moisture": moisture,
    "fuel_bed_depth_ft": depth_ft,
    # the [fire_model] values (SI: m/s; phi_W = C_W U_mf^B_W with U_mf in m/s)
    "no_wind_rate_mps": base["base_spread_rate"] / 60.0,
    "wind_factor_coefficient": base["_phiW_scalr"] * 60.0 ** B,
    "wind_factor_exponent": B,
    "max_midflame_wind_mps": base["max_effective_wind_speed"] / 60.0,
    "wind_adjustment_factor": waf,
    "rows": [],
}
for u20 in (0.0, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0):
    mid = u20 * waf
    mx = sf.calc_surface_fire_behavior_max(base, mid * 60.0, 0.0, 0.0, 0.0, True, "behave")
    out["rows"].append({"wind_20ft_mps": u20, "midflame_mps": mid,
                        "head_rate_mps": mx["max_spread_rate"] / 60.0,
                        "lb": mx["length_to_width_ratio"]})
print(json.dumps(out, indent=1))
