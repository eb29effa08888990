"""MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246): a vehicle reboots as each autopilot does.

PX4 (src/modules/commander/Commander.cpp, VEHICLE_CMD_PREFLIGHT_REBOOT_SHUTDOWN): param1 0 does
nothing for the autopilot (ACCEPTED); 1, disarmed, is ``px4_reboot_request(REBOOT_REQUEST,
400 ms)``: ACCEPTED, then the reboot 400 ms later; anything else (armed, 2 shutdown or 3
bootloader, which a simulated board has not) DENIED.  No STATUSTEXT.

ArduPilot (libraries/GCS_MAVLink/GCS_Common.cpp, GCS_MAVLINK::handle_preflight_reboot): armed:
FAILED ("refuse reboot when armed"); param1 other than 1 (reboot) or 3 (reboot to the
bootloader): UNSUPPORTED; else the COMMAND_ACK ACCEPTED is sent first, parameters are flushed to
storage, 200 ms later ``hal.scheduler->reboot()``.  SITL has no bootloader to hold in: 3 reboots
as 1 here.

The reboot itself, both flavours: from ``REBOOT_DELAY_S`` after the ACK the vehicle is silent for
``Sim.reboot_boot_s`` of sim time (it sends nothing, reads nothing, forgets the ground stations
it knew: they are peers again once they send), then it is the vehicle at boot: disarmed, the
flavour's boot mode (PX4 Hold, ArduCopter STABILIZE) and stream rates, home where it stands,
``time_boot_ms`` from 0 (``Sim.time_boot_ms(v)``), no failsafe latched; its parameters and its
stored mission are kept (both autopilots keep them in non-volatile storage).  The vehicle does
not move meanwhile: it is on the ground (a reboot is refused armed).

In lockstep the simulator's clock still ticks through a reboot: a booting vehicle answers the
harness's LOCKSTEP_TICK with LOCKSTEP_READY alone (the clock's message, not the autopilot's), so
the barrier never waits on it.  The times are sim time: a simulator held at its reset state
(``--wait-mission-start``, before MISSION_START) does not advance it, so a reboot asked for
then completes once the world's clock runs.
"""
from __future__ import annotations

import math

from vehicle_sim.sitl import telemetry
from vehicle_sim.sitl.modes import (
    MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, MAV_RESULT_UNSUPPORTED,
)

__all__ = ["MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN", "REBOOT_DELAY_S", "px4_reboot", "ardupilot_reboot",
           "step", "booting"]

MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN = 246
# from the ACK to the reset: PX4 px4_reboot_request(..., 400_ms); ArduPilot hal.scheduler->delay(200)
REBOOT_DELAY_S = {"px4": 0.4, "ardupilot": 0.2}


def _param1(c) -> float:
    return c[1] if math.isfinite(c[1]) else -1.0


def px4_reboot(sim, v, c) -> int:
    p1 = _param1(c)
    if p1 == 0:
        return MAV_RESULT_ACCEPTED          # "0: Do nothing for autopilot"
    if p1 == 1 and not v.armed:
        schedule(sim, v)
        return MAV_RESULT_ACCEPTED
    return MAV_RESULT_DENIED


def ardupilot_reboot(sim, v, c) -> int:
    if v.armed:
        return MAV_RESULT_FAILED
    if _param1(c) not in (1.0, 3.0):
        return MAV_RESULT_UNSUPPORTED
    schedule(sim, v)
    return MAV_RESULT_ACCEPTED


def schedule(sim, v) -> None:
    """The reset ``REBOOT_DELAY_S`` of sim time after now (the ACK goes out first)."""
    v.reboot_at_s = sim.t + REBOOT_DELAY_S[v.autopilot]


def booting(v) -> bool:
    return v.booting_until_s is not None


def step(sim, v) -> None:
    """Before each step: a scheduled reset begins; a boot that has lasted its time ends."""
    if v.reboot_at_s is not None and sim.t + 1e-9 >= v.reboot_at_s:
        v.reboot_at_s = None
        v.booting_until_s = sim.t + sim.reboot_boot_s
        v.peers.clear()                 # a new boot knows no ground station yet
        v.setpoint = None
        v.spray_on = False
        v.deferred = []
    if v.booting_until_s is not None and sim.t + 1e-9 >= v.booting_until_s:
        _boot(sim, v)


def _boot(sim, v) -> None:
    """The vehicle as the flavour boots it, with its parameters and its mission kept."""
    params, mission = v.params, v.mission
    v.booting_until_s = None
    v.boot_t_s = sim.t                  # time_boot_ms from 0
    v.flavour.boot(sim, v, False)       # boot mode, streams (and fresh parameter defaults ...)
    v.params, v.mission = params, mission   # ... which the stored ones replace, as on a board
    v.armed = False
    v.alt_m = v.vz_mps = v.alt_target_m = 0.0
    v.home_xy = sim.position(v).copy()
    v.hold_xy = v.home_xy.copy()
    v.failsafe = v.auto_armed = v.fence_breached = False
    v.gcs_heartbeat_s = None
    telemetry.send_message(sim, v, "HEARTBEAT")     # (to --gcs-out: no peer is known yet)
