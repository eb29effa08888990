"""What the testing API's modules share: its errors, a connection's strings, a vehicle's state."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from vehicle_sim.protocol import copter_mode_name, px4_mode_name

__all__ = ["WaitTimeout", "LeakError", "Connection", "VehicleState", "mode_name", "DEFAULT_WORLD"]

DEFAULT_WORLD = Path(__file__).with_name("world.toml")     # docs/parameters.md


class WaitTimeout(AssertionError):
    """A wait ran out of simulated time: names what it awaited, the last value, the sim time."""


class LeakError(AssertionError):
    """``Fleet.close`` found a thread, socket or process of the fleet still alive."""


@dataclass(frozen=True)
class Connection:
    """Where a client reaches vehicle ``instance`` (through the fault proxy when there is one)."""
    instance: int
    sysid: int
    port: int
    autopilot: str
    pymavlink: str          # mavutil.mavlink_connection(...)
    mavsdk: str             # System().connect(system_address=...) / add_any_connection
    dronekit: str           # dronekit.connect(...)
    mavproxy: str           # mavproxy.py --master=...


@dataclass(frozen=True)
class VehicleState:
    """A vehicle's true state at ``sim_time_s``; in a subprocess fleet its telemetry, rounded to
    the messages' fields (docs/testing.md; ``water_frac`` from BATTERY_STATUS id 1)."""
    instance: int
    autopilot: str
    sim_time_s: float
    north_m: float
    east_m: float
    altitude_m: float           # above home (up)
    vn_mps: float
    ve_mps: float
    vz_up_mps: float
    mode: str                   # PX4 "AUTO.LOITER", "OFFBOARD" ...; ArduCopter "GUIDED", "RTL" ...
    custom_mode: int
    armed: bool
    battery_frac: float
    water_frac: float | None
    spraying: bool | None
    alive: bool


def mode_name(autopilot: str, custom_mode: int) -> str:
    return copter_mode_name(custom_mode) if autopilot == "ardupilot" else px4_mode_name(custom_mode)
