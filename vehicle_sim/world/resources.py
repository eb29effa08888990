"""Water tanks, water sources, batteries and battery bases: what the scenario's optional
``[water]`` and ``[battery]`` tables hold (issue 14; without them unlimited water and no battery,
the paper's model; docs/parameters.md gives every field's source), and the resource states.

Docked states (``World.docked``, ``Observation.docked``, int8)
    FREE 0       the planner's setpoints fly the vehicle
    REFILLING 1  holding inside a water source's radius, the tank filling
    SWAPPING 2   battery swap at a base: setpoints ignored, the vehicle does not move
    FAILSAFE 3   taken by the autopilot's low-battery failsafe (RTL to its home, or land)
    DOWN 4       landed out of the mission, or battery empty
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FREE", "REFILLING", "SWAPPING", "FAILSAFE", "DOWN", "FAILSAFE_ACTIONS",
           "ACTION_NONE", "ACTION_RTL", "ACTION_LAND", "WaterSource", "WaterSpec", "BatteryBase",
           "BatterySpec"]

FREE, REFILLING, SWAPPING, FAILSAFE, DOWN = 0, 1, 2, 3, 4

# A failsafe level's action, as both autopilots name them (PX4 COM_LOW_BAT_ACT, ArduPilot
# BATT_FS_LOW_ACT / BATT_FS_CRT_ACT): "none" (a warning only), "rtl" (return to the vehicle's
# home, then land), "land" (land where it is); the codes are the compiled rules' (``supply``).
FAILSAFE_ACTIONS = ("none", "rtl", "land")
ACTION_NONE, ACTION_RTL, ACTION_LAND = 0, 1, 2


@dataclass(frozen=True)
class WaterSource:
    x_m: float
    y_m: float
    radius_m: float
    refill_rate_kg_per_s: float | None   # the tank fills at this rate ...
    refill_time_s: float | None          # ... or from any level to full in this time


@dataclass(frozen=True)
class WaterSpec:
    """``[water]``: one tank per UAV (1 L = 1 kg), emptied at W_r while spraying, and the sources."""
    tank_capacity_kg: float
    hold_speed_mps: float                # below this speed inside a source's radius: refilling
    sources: tuple[WaterSource, ...]


@dataclass(frozen=True)
class BatteryBase:
    x_m: float
    y_m: float
    radius_m: float
    swap_time_s: float


@dataclass(frozen=True)
class BatterySpec:
    """``[battery]``: the flight battery, the multirotor power model that drains it
    (``vehicle_sim.world.power``), the low-battery failsafe and the bases where batteries are swapped."""
    capacity_wh: float
    # power model (vehicle_sim.world.power, Stolaroff et al. 2018)
    airframe_mass_kg: float              # empty take-off mass, battery included, tank empty
    rotor_disc_area_m2: float            # total disc area of all rotors
    drag_area_m2: float                  # C_D A of the body (parasitic drag)
    power_efficiency: float              # eta: shaft-to-induced power transfer efficiency
    avionics_power_w: float
    air_density_kg_per_m3: float
    # holding at a base
    hold_speed_mps: float
    # failsafe: two levels on the state of charge, each with an action
    low_frac: float
    low_action: str
    critical_frac: float
    critical_action: str
    land_speed_mps: float                # descent speed of a failsafe landing
    rtl_acceptance_radius_m: float       # RTL: the vehicle is home (lands) within this radius
    # cell model (the voltage and current the SITL reports in BATTERY_STATUS / SYS_STATUS)
    cells: int
    cell_empty_v: float
    cell_full_v: float
    internal_resistance_ohm: float
    bases: tuple[BatteryBase, ...]

    @property
    def capacity_j(self) -> float:
        return self.capacity_wh * 3600.0

    @property
    def capacity_mah(self) -> int:
        """The pack's charge at its nominal voltage (cells x the mean of the empty and full cell
        voltages; BAT1_CAPACITY, BATT_CAPACITY), whole mAh.  The charge is taken proportional to
        the energy: remaining mAh / capacity_mah is the state of charge (seam.wire_battery_frac)."""
        nominal_v = self.cells * 0.5 * (self.cell_empty_v + self.cell_full_v)
        return int(round(self.capacity_wh / nominal_v * 1000.0))

    @property
    def low_code(self) -> int:
        return FAILSAFE_ACTIONS.index(self.low_action)

    @property
    def critical_code(self) -> int:
        return FAILSAFE_ACTIONS.index(self.critical_action)
