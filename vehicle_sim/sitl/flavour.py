"""What an autopilot flavour plugs into the shared vehicle layer.

The world (eqs 5-7), the vertical axis (``flight``), sensing, the lockstep clock and the sockets
are shared; what PX4 and ArduCopter do differently is a ``Flavour``: the message handlers
(modes, commands, setpoints, parameters, streams), the HEARTBEAT, what a vehicle is at boot, the
checks run every step (failsafes, geofence) and what happens when a takeoff completes.  The PX4
flavour is assembled in ``vehicle_sim.sitl.px4``, the ArduCopter one in
``vehicle_sim.sitl.ardupilot`` (one module per capability there, as MAVSDK splits plugins);
``vehicle_sim.sitl.server.flavour(name)`` looks one up.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from vehicle_sim.protocol import AUTOPILOTS

__all__ = ["Flavour", "autopilots_for"]


@dataclass(frozen=True)
class Flavour:
    name: str                       # "px4" | "ardupilot"
    handlers: dict                  # message name -> handler(sim, v, msg)
    heartbeat: Callable             # (v) -> HEARTBEAT message
    boot: Callable                  # (sim, v, airborne) -> None: params, streams, mode at boot
    step_checks: Callable           # (sim, v) -> None, before each step's commands (failsafes)
    takeoff_complete: Callable      # (sim, v) -> None: the climb reached its target
    armed_text: str                 # STATUSTEXT on arming
    disarmed_text: str              # STATUSTEXT on disarming ("{why}" filled in)
    autopilot_version: Callable     # (sim, v) -> [AUTOPILOT_VERSION]
    ekf_status_report: Callable     # (sim, v) -> [EKF_STATUS_REPORT] (PX4: none)
    sensor_bits: Callable           # (sim, v) -> SYS_STATUS (present, enabled, health)
    battery_failsafe: Callable | None = None    # (sim, v, rtl) -> None: the mode and text of the
    #                                             low-battery failsafe (RTL when rtl, else LAND)
    mission: object = None      # how the flavour flies a mission (sitl.auto's rules)
    # a MAVLink 1 peer answered in MAVLink 1 until it sends MAVLink 2 (PX4, MAV_PROTO_VER 0);
    # False: MAVLink 2 to every peer, MAVLink 1 accepted (ArduPilot, SERIALn_PROTOCOL 2)
    answers_mavlink1: bool = False


def autopilots_for(autopilot, n: int) -> list[str]:
    """One flavour name per vehicle from ``"px4"``, ``"px4,ardupilot,..."`` or a sequence of
    names (a list shorter than the fleet is an error, not silently repeated)."""
    one_string = isinstance(autopilot, str)
    names = [str(a).strip().lower() for a in (autopilot.split(",") if one_string else autopilot)]
    if one_string and len(names) == 1:
        names = names * n
    if len(names) != n:
        raise ValueError(f"--autopilot: {len(names)} names for {n} vehicles "
                         "(give one name for all, or one per vehicle)")
    for a in names:
        if a not in AUTOPILOTS:
            raise ValueError(f"--autopilot must be one of {', '.join(AUTOPILOTS)}, got {a!r}")
    return names
