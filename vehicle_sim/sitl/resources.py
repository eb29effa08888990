"""Tanks, batteries and the low-battery failsafe of the SITL vehicles (issue 14), both flavours.

The shared ``World`` owns the resource state and its rules (``vehicle_sim.world.core``, the
in-process kernel, so a lockstep mission stays bit for bit); this module is the autopilot's side:
the scenario's ``[battery]`` as each firmware's read-only parameters (``px4_rows``,
``ardupilot_rows``), BATTERY_STATUS and SYS_STATUS as each fills them (pack as instance 0, the
tank as instance 1 in mL, as ArduPilot's fuel-level monitors), what the world did mirrored on
the vehicle (``after_step``: failsafe modes and texts, the landing, refills and swaps) and a
client's takeover from the failsafe (``before_step``).  The fields, rates and parameters per
firmware, with their sources: docs/sitl.md, "Tanks, batteries and the low-battery failsafe".
"""
from __future__ import annotations

import math

from vehicle_sim.world import resources as res
from vehicle_sim.world.power import power_w
from vehicle_sim.sitl.flight import touched_down
from vehicle_sim.sitl.params import INT8, INT16, INT32, REAL32
from vehicle_sim.sitl.vehicle import LANDED_LANDING, MODE_OFFBOARD

__all__ = ["px4_rows", "ardupilot_rows", "px4_failsafe", "flight_battery",
           "tank", "sys_status_battery", "before_step", "after_step", "pack", "TANK_ID",
           "BATTERY_ID"]

BATTERY_ID, TANK_ID = 0, 1
# MAV_BATTERY_FUNCTION, MAV_BATTERY_TYPE, MAV_BATTERY_CHARGE_STATE, MAV_BATTERY_MODE
FUNCTION_UNKNOWN, FUNCTION_ALL, FUNCTION_PAYLOAD = 0, 1, 4
TYPE_UNKNOWN, TYPE_LIPO = 0, 1
CHARGE_OK, CHARGE_LOW, CHARGE_CRITICAL, CHARGE_EMERGENCY, CHARGE_CHARGING = 1, 2, 3, 4, 7
BATTERY_MODE_UNKNOWN, BATTERY_MODE_HOT_SWAP = 0, 2
INT16_MAX, UINT16_MAX = 32767, 65535
# PX4 COM_LOW_BAT_ACT (commander_params.yaml; failsafe.cpp fromBatteryWarningActParam)
PX4_WARNING, PX4_RETURN, PX4_LAND, PX4_RETURN_OR_LAND = 0, 1, 2, 3
# ArduPilot BATT_FS_LOW_ACT / BATT_FS_CRT_ACT (ArduCopter: 0 None, 1 Land, 2 RTL, ...)
AP_ACTION = {"none": 0, "land": 1, "rtl": 2}


# -- parameters (BAT1_CAPACITY / BATT_CAPACITY: ``BatterySpec.capacity_mah``) -------------------
def px4_failsafe(bs: res.BatterySpec) -> dict:
    """(COM_LOW_BAT_ACT, BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR) doing what the world's two
    levels do.  PX4 only warns at LOW and acts at CRITICAL (Return or Land) and EMERGENCY (Land
    for 2 and 3, Return for 1): the world's first acting level is PX4's CRITICAL, the next its
    EMERGENCY.  ("rtl", "land") is exactly COM_LOW_BAT_ACT = 3."""
    a1, a2, f1, f2 = bs.low_action, bs.critical_action, bs.low_frac, bs.critical_frac
    if a1 == "none":
        act = {"none": PX4_WARNING, "rtl": PX4_RETURN, "land": PX4_LAND}[a2]
        return {"COM_LOW_BAT_ACT": act, "BAT_LOW_THR": f1, "BAT_CRIT_THR": f2,
                "BAT_EMERGEN_THR": f2 / 2.0}
    if a1 == "land":
        act = PX4_LAND                       # a landing is never overridden by a later RTL
    else:
        act = PX4_RETURN_OR_LAND if a2 == "land" else PX4_RETURN
    return {"COM_LOW_BAT_ACT": act, "BAT_LOW_THR": min(f1 + 0.05, 0.99), "BAT_CRIT_THR": f1,
            "BAT_EMERGEN_THR": f2}


def px4_rows(scn, physics) -> list:
    """PX4's battery parameters for a scenario with [battery] (read-only: the world's model)."""
    bs = scn.battery
    if bs is None:
        return []
    fs = px4_failsafe(bs)
    return [
        ("BAT1_CAPACITY", float(bs.capacity_mah), REAL32, False),
        ("BAT1_N_CELLS", bs.cells, INT32, False),
        ("BAT1_V_EMPTY", bs.cell_empty_v, REAL32, False),
        ("BAT1_V_CHARGED", bs.cell_full_v, REAL32, False),
        ("BAT1_R_INTERNAL", bs.internal_resistance_ohm, REAL32, False),
        ("BAT_LOW_THR", fs["BAT_LOW_THR"], REAL32, False),
        ("BAT_CRIT_THR", fs["BAT_CRIT_THR"], REAL32, False),
        ("BAT_EMERGEN_THR", fs["BAT_EMERGEN_THR"], REAL32, False),
        ("COM_LOW_BAT_ACT", fs["COM_LOW_BAT_ACT"], INT32, False),
        ("MPC_LAND_SPEED", bs.land_speed_mps, REAL32, False),
        ("NAV_ACC_RAD", bs.rtl_acceptance_radius_m, REAL32, False),
    ]


def ardupilot_rows(scn, physics) -> list:
    """ArduPilot's: BATT_LOW_MAH / BATT_CRT_MAH (remaining mAh below which the action runs) and
    the actions; the voltage triggers off (BATT_LOW_VOLT = BATT_CRT_VOLT = 0): the world's
    failsafe is on the state of charge only."""
    bs = scn.battery
    if bs is None:
        return []
    cap = bs.capacity_mah
    rows = [
        ("BATT_MONITOR", 4, INT8, False),            # 4 = analog voltage and current
        ("BATT_CAPACITY", cap, INT32, False),
        ("BATT_LOW_MAH", int(round(bs.low_frac * cap)), INT32, False),
        ("BATT_CRT_MAH", int(round(bs.critical_frac * cap)), INT32, False),
        ("BATT_LOW_VOLT", 0.0, REAL32, False),
        ("BATT_CRT_VOLT", 0.0, REAL32, False),
        ("BATT_FS_LOW_ACT", AP_ACTION[bs.low_action], INT8, False),
        ("BATT_FS_CRT_ACT", AP_ACTION[bs.critical_action], INT8, False),
        ("WPNAV_RADIUS", bs.rtl_acceptance_radius_m * 100.0, REAL32, False),
        ("LAND_SPEED", int(round(bs.land_speed_mps * 100.0)), INT16, False),   # cm/s
    ]
    if scn.water is not None:                    # the tank: a fuel-level monitor in mL
        rows += [("BATT2_MONITOR", 24, INT8, False),    # 24 = Fuel Level Analog
                 ("BATT2_CAPACITY", int(round(scn.water.tank_capacity_kg * 1000)), INT32, False)]
    return rows


def old_rows(scn) -> tuple[str, ...]:
    """The SITL-only parameters a table replaces: SPR_TANK_KG by [water], BAT_ENDUR_S by
    [battery] (kept, and working, where the table is absent)."""
    return (("SPR_TANK_KG",) if scn.water is not None else ()) + \
        (("BAT_ENDUR_S",) if scn.battery is not None else ())


def install(params, rows: list, drop: tuple = ()) -> None:
    """Add ``rows`` to a ``Params`` table (an existing name is overwritten: ArduPilot's
    LAND_SPEED ...), and remove the ``drop`` names."""
    for name in drop:
        if name in params.table:
            del params.table[name]
            params.names.remove(name)
    for name, value, ptype, writable in rows:
        if name not in params.table:
            params.names.append(name)
        params.table[name] = [float(value) if ptype == REAL32 else int(value), ptype, writable]


# -- the pack: voltage, current, consumption --------------------------------------------------
def power_now_w(sim, v) -> float:
    """Electrical power now (vehicle_sim.world.power at the vehicle's speed and mass; 0 while
    swapping or down)."""
    w, bs = sim.world, sim.world.battery_spec
    i = v.instance
    if bs is None or w.docked[i] in (res.SWAPPING, res.DOWN) or not v.armed:
        return 0.0
    vel = w.v[i]
    m = bs.airframe_mass_kg + (float(w.water_kg[i]) if w.water_spec is not None else 0.0)
    return float(power_w(math.hypot(vel[0], vel[1]), m, bs.rotor_disc_area_m2, bs.drag_area_m2,
                         bs.power_efficiency, bs.avionics_power_w, bs.air_density_kg_per_m3))


def pack(sim, v) -> dict:
    """The flight pack now: open-circuit voltage linear in the state of charge per cell (PX4's
    BAT1_V_EMPTY .. BAT1_V_CHARGED model), the terminal voltage V solving V = V_oc - (P / V) R,
    the current P / V, consumed charge and energy, the state of charge."""
    bs, w = sim.world.battery_spec, sim.world
    frac = float(w.battery_frac[v.instance])
    v_oc = bs.cells * (bs.cell_empty_v + frac * (bs.cell_full_v - bs.cell_empty_v))
    P = power_now_w(sim, v)
    disc = v_oc * v_oc - 4.0 * P * bs.internal_resistance_ohm
    volt = 0.5 * (v_oc + math.sqrt(disc)) if disc > 0.0 else 0.5 * v_oc
    current = P / volt if volt > 0.0 else 0.0
    cap = bs.capacity_mah
    return {"frac": frac, "voltage_v": volt, "current_a": current,
            "consumed_mah": int(cap * (1.0 - frac)),            # truncated, as both firmwares
            "consumed_hj": int(bs.capacity_wh * (1.0 - frac) * 36.0),
            # PX4: max((int)time_remaining_s, 1) while it estimates one, 0 when it does not
            "time_remaining_s": max(1, int(float(w.battery_j[v.instance]) / P)) if P > 0.0 else 0}


def _charge_state(sim, v) -> int:
    bs, lvl = sim.world.battery_spec, int(sim.world.fs_level[v.instance])
    if v.autopilot == "px4":
        fs, frac = px4_failsafe(bs), float(sim.world.battery_frac[v.instance])
        if frac < fs["BAT_EMERGEN_THR"]:
            return CHARGE_EMERGENCY
        if frac < fs["BAT_CRIT_THR"]:
            return CHARGE_CRITICAL
        return CHARGE_LOW if frac < fs["BAT_LOW_THR"] else CHARGE_OK
    return (CHARGE_OK, CHARGE_LOW, CHARGE_CRITICAL)[lvl]


def _voltages(volt_v: float) -> list:
    """The pack voltage in cell 0 (both firmwares, without per-cell monitoring), split into
    65534 mV chunks past it; the other cells UINT16_MAX."""
    cells = [UINT16_MAX] * 10
    mv = volt_v * 1000.0
    for i in range(10):
        if mv <= 0.001:
            break
        cells[i] = int(min(mv, UINT16_MAX - 1))
        mv -= UINT16_MAX - 1
    return cells


def flight_battery(sim, v):
    pk = pack(sim, v)
    px4 = v.autopilot == "px4"
    remaining = int(round(pk["frac"] * 100)) if px4 else int(pk["frac"] * 100)   # roundf / trunc
    mode = BATTERY_MODE_HOT_SWAP if sim.world.docked[v.instance] == res.SWAPPING else BATTERY_MODE_UNKNOWN
    return v.mav.battery_status_encode(
        BATTERY_ID, FUNCTION_ALL if px4 else FUNCTION_UNKNOWN, TYPE_LIPO if px4 else TYPE_UNKNOWN,
        INT16_MAX, _voltages(pk["voltage_v"]), min(INT16_MAX, int(pk["current_a"] * 100)),
        pk["consumed_mah"], -1 if px4 else pk["consumed_hj"], remaining, pk["time_remaining_s"],
        _charge_state(sim, v), [0, 0, 0, 0], mode, 0)


def tank(sim, v):
    """The tank as ArduPilot's fuel-level monitors report it: mL in the mAh field (capacity in
    BATT2_CAPACITY), a fixed 1 V, no current, remaining %; CHARGING while refilling."""
    ws, w = sim.world.water_spec, sim.world
    px4 = v.autopilot == "px4"
    # consumed in whole mL (1 mL = 1 g): capacity - the level rounded to the mL, the rounding of
    # seam.wire_water_kg
    used = int(round(ws.tank_capacity_kg * 1000)) - int(round(float(w.water_kg[v.instance]) * 1000))
    frac = max(0.0, float(w.water_kg[v.instance]) / ws.tank_capacity_kg)
    remaining = int(round(frac * 100)) if px4 else int(frac * 100)
    state = CHARGE_CHARGING if w.docked[v.instance] == res.REFILLING else CHARGE_OK
    cells = [1000] + [UINT16_MAX] * 9
    return v.mav.battery_status_encode(
        TANK_ID, FUNCTION_PAYLOAD if px4 else FUNCTION_UNKNOWN, TYPE_UNKNOWN, INT16_MAX, cells, 0,
        used, -1 if px4 else used * 36, remaining, 0, state, [0, 0, 0, 0], BATTERY_MODE_UNKNOWN, 0)


def sys_status_battery(sim, v) -> tuple[int, int, int]:
    """SYS_STATUS (voltage_battery mV, current_battery cA, battery_remaining %) of the flight
    battery: PX4 ceilf()s the remaining %, ArduPilot truncates it."""
    pk = pack(sim, v)
    pct = math.ceil(pk["frac"] * 100) if v.autopilot == "px4" else int(pk["frac"] * 100)
    return (min(UINT16_MAX - 1, int(pk["voltage_v"] * 1000)), min(INT16_MAX, int(pk["current_a"] * 100)),
            int(pct))


# -- the world's events on the vehicle --------------------------------------------------------
def before_step(sim) -> None:
    """A vehicle a client took back from the failsafe (into OFFBOARD / GUIDED: PX4's user
    takeover, ArduPilot's mode change; neither re-triggers the same level) is free again."""
    w = sim.world
    for v in sim.vehicles:
        i = v.instance
        w.motors_on[i] = v.armed and not v.failed     # on the ground armed: motors idling
        if w.docked[i] == res.FAILSAFE and v.mode == MODE_OFFBOARD and w._dock_steps[i] <= 0:
            w.release(i)
            v.statustext(5, "Failsafe: control taken back")


def snapshot(sim) -> tuple:
    w = sim.world
    return (w.docked.copy(), w.refills.copy(), w.swaps.copy(), w.fs_level.copy(),
            w.fs_action.copy(), w.battery_frac.copy())


def after_step(sim, before: tuple) -> None:
    """Mirror what the world did in this step on each vehicle (modes, vertical axis, texts)."""
    w = sim.world
    docked0, refills0, swaps0, level0, action0, frac0 = before
    for v in sim.vehicles:
        if v.failed:
            continue
        i = v.instance
        d0, d = int(docked0[i]), int(w.docked[i])
        if w.battery_spec is not None:
            _level_text(sim, v, float(frac0[i]), int(level0[i]))
        if d0 == res.REFILLING and d != res.REFILLING:
            v.statustext(6, "Refill complete" if w.refills[i] > refills0[i] else "Refill stopped")
        if d == res.REFILLING and d0 != res.REFILLING:
            v.statustext(6, "Refill started")
        if d == res.SWAPPING and d0 != res.SWAPPING:
            v.statustext(6, "Battery swap started")
        if w.swaps[i] > swaps0[i]:
            v.statustext(6, "Battery swap complete")
        if d == res.FAILSAFE and (d0 != res.FAILSAFE or w.fs_action[i] != action0[i]):
            _failsafe_mode(sim, v, int(w.fs_action[i]))
        if d == res.FAILSAFE:
            _descent(sim, v)
        if d == res.DOWN and d0 != res.DOWN:
            _down(sim, v, empty=float(w.battery_j[i]) <= 0.0)


PX4_WARNINGS = (("BAT_LOW_THR", 4, "Low battery level! Return advised"),
                ("BAT_CRIT_THR", 2, "Critical battery level!"),
                ("BAT_EMERGEN_THR", 1, "Emergency battery level! Land now"))


def _level_text(sim, v, frac0: float, level0: int) -> None:
    """The firmware's words for a battery level crossed in this step: PX4's three warning
    levels (BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR; commander), ArduPilot's low / critical
    failsafe (AP_BattMonitor::check_failsafes: "Battery 1 is low 44.12V used 6061 mAh")."""
    w, i = sim.world, v.instance
    if v.autopilot == "px4":
        fs, frac = px4_failsafe(w.battery_spec), float(w.battery_frac[i])
        for name, severity, text in PX4_WARNINGS:
            if frac < fs[name] <= frac0:
                v.statustext(severity, text)
        return
    level = int(w.fs_level[i])
    if level > level0:
        pk = pack(sim, v)
        kind = ("low", "critical")[level - 1]
        v.statustext(4 if level == 1 else 2,
                     f"Battery 1 is {kind} {pk['voltage_v']:.2f}V used {pk['consumed_mah']} mAh")


def _failsafe_mode(sim, v, action: int) -> None:
    v.flavour.battery_failsafe(sim, v, action == res.ACTION_RTL)
    v.failsafe = True
    v.spray_on = False


def _descent(sim, v) -> None:
    """A failsafe vehicle holds its altitude until the world's landing starts, then descends
    linearly at ``land_speed_mps`` to touch down exactly when the world says it is down."""
    w = sim.world
    i = v.instance
    steps = int(w._dock_steps[i])
    if steps > 0:
        alt = sim.physics.altitude_m * steps / max(1, w.land_steps)
        v.alt_m = v.alt_target_m = min(v.alt_m, alt)
        v.vz_mps = -w.battery_spec.land_speed_mps
        v.landed_state = LANDED_LANDING
    else:
        v.alt_target_m = v.alt_m


def _down(sim, v, empty: bool) -> None:
    """Landed out of the mission (or fallen with an empty battery): on the ground at once."""
    if empty:
        v.statustext(0 if v.autopilot == "ardupilot" else 2, "Battery empty: motors stopped")
    v.alt_m = v.alt_target_m = 0.0
    v.vz_mps = 0.0
    v.spray_on = False
    touched_down(sim, v)
    if empty and v.armed:
        sim.disarm(v, "battery empty")
