"""``swarmfire sense`` stopping: every sprayer off, confirmed, then Hold, as the mission layer does
at the end of a mission (mission/link/mavlink/safe_stop.py; docs/hil.md, "Stopping").

The companion carries the mission layer's link to each autopilot, so once it stops a sprayer left
on (the world's, and on PX4 the actuator output 1) would keep running.  So before the companion
closes its ports, for every vehicle, while reading the autopilot's side only (the mission layer's
traffic is no longer passed on, so none of its commands can race these):

1. the world's sprayer off (``FireWorld.set_spray``);
2. COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR (187) param1 = 0, params 2-6 NaN, param7 = 0 (actuator 1
   of set 0) to the autopilot, sent ``TRIES`` times ``TRY_S`` wall s apart until its COMMAND_ACK;
   confirmed = ACCEPTED;
3. DO_SET_MODE into the autopilot's hold mode (HEARTBEAT autopilot 12: PX4 AUTO.LOITER; 3:
   ArduCopter LOITER), retried the same way; no HEARTBEAT from the autopilot: no mode command.

The commands go out as the mission layer's system (``MISSION_SYSID`` 251, component 191): our
simulated vehicles, like a router's loop protection, do not act on frames from their own sysid.
"""
from __future__ import annotations

import math
import time
from types import SimpleNamespace

from vehicle_sim.companion.links import COMPANION_COMPID
from vehicle_sim.protocol import MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4, MISSION_SYSID
from vehicle_sim.sitl.commands import MAV_CMD_DO_SET_ACTUATOR, MAV_CMD_DO_SET_MODE
from vehicle_sim.sitl.modes import MAV_RESULT_ACCEPTED

__all__ = ["safe_stop", "TRIES", "TRY_S"]

NAN = math.nan
SPRAYER_OFF = (0.0, NAN, NAN, NAN, NAN, NAN, 0.0)
HOLD = {MAV_AUTOPILOT_PX4: (1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0),          # AUTO.LOITER
        MAV_AUTOPILOT_ARDUPILOTMEGA: (1.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0)}  # LOITER
TRIES = 3
TRY_S = 0.5


def _command(comp, cvs, command: int, params_of) -> dict[int, int | None]:
    """``command`` to each vehicle's autopilot until its ACK (TRIES x TRY_S); result per vehicle."""
    for cv in cvs:
        cv.stop_acks.pop(command, None)
    for _ in range(TRIES):
        todo = [cv for cv in cvs if command not in cv.stop_acks]
        if not todo:
            break
        for cv in todo:
            cv.cmd_mav.command_long_send(cv.sysid, 1, command, 0, *params_of(cv))
        deadline = time.monotonic() + TRY_S
        while time.monotonic() < deadline and any(command not in cv.stop_acks for cv in todo):
            comp.poll(0.01, mission_side=False)
    return {cv.instance: cv.stop_acks.get(command) for cv in cvs}


def safe_stop(comp) -> dict:
    """Steps 1-3 for every vehicle of ``comp`` (a ``Companion``); the report."""
    wall0 = time.monotonic()
    for cv in comp.vehicles:
        comp.fw.set_spray(cv.instance, False)
        cv.cmd_mav = comp.dialect.MAVLink(SimpleNamespace(write=cv.ap.send),   # autopilot side only
                                          srcSystem=MISSION_SYSID, srcComponent=COMPANION_COMPID)
        cv.stop_acks = {}
    cvs = list(comp.vehicles)
    off = _command(comp, cvs, MAV_CMD_DO_SET_ACTUATOR, lambda cv: SPRAYER_OFF)
    known = [cv for cv in cvs if cv.autopilot in HOLD]
    hold = _command(comp, known, MAV_CMD_DO_SET_MODE, lambda cv: HOLD[cv.autopilot])
    return {"sprayer_off_ack": {str(k): r for k, r in off.items()},
            "confirmed": sorted(k for k, r in off.items() if r == MAV_RESULT_ACCEPTED),
            "hold_ack": {str(k): r for k, r in hold.items()},
            "wall_s": round(time.monotonic() - wall0, 3)}
