"""HEARTBEAT and flight modes, ArduCopter flavour (docs/sitl.md, rows "HEARTBEAT" to "modes
flown").

HEARTBEAT: type 2 (quadrotor), autopilot 3 (ARDUPILOTMEGA), custom_mode = the ArduCopter mode
number (ArduCopter/mode.h, ``Mode::Number``), base_mode as GCS_MAVLINK_Copter::base_mode() sets
it.  Mode changes: DO_SET_MODE (pymavlink's ``set_mode('GUIDED')``) and SET_MODE, both ACKed
(GCS_MAVLINK::handle_set_mode, _set_mode_common), with ArduCopter's "Mode change to X failed:
..." or "No such mode N" STATUSTEXT.  Each mode is flown by one of the shared behaviours
(``v.mode``, PX4 numbers): GUIDED -> offboard-style target following, LOITER / BRAKE -> hold,
RTL, LAND, AUTO -> the mission (``vehicle_sim.sitl.auto``, rules in ``ardupilot.auto``).
"""
from __future__ import annotations

from vehicle_sim.protocol import MAV_AUTOPILOT_ARDUPILOTMEGA, CopterMode, copter_mode_name
from vehicle_sim.sitl.modes import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED,
    MAV_TYPE_ONBOARD_CONTROLLER, MAV_TYPE_QUADROTOR, system_status,
)
from vehicle_sim.sitl import auto, gps
from vehicle_sim.sitl.ardupilot import mission
from vehicle_sim.sitl.ardupilot.auto import starts_with_takeoff
from vehicle_sim.sitl.vehicle import (
    LANDED_ON_GROUND, MODE_HOLD, MODE_LAND, MODE_MISSION, MODE_OFFBOARD, MODE_RTL,
)

__all__ = ["heartbeat", "enter", "request_mode", "HANDLERS", "GUIDED_LIKE", "ARMABLE"]

M = CopterMode
# base_mode gets GUIDED_ENABLED in these (GCS_MAVLINK_Copter::base_mode)
GUIDED_LIKE = frozenset({M.AUTO, M.AUTO_RTL, M.RTL, M.LOITER, M.AVOID_ADSB, M.FOLLOW, M.GUIDED,
                         M.CIRCLE, M.POSHOLD, M.BRAKE, M.SMART_RTL})
# Mode::allows_arming (mode.h): LAND, RTL, BRAKE, AUTO (without AUTO_OPTIONS), CIRCLE ... do not
ARMABLE = frozenset({M.STABILIZE, M.ACRO, M.ALT_HOLD, M.LOITER, M.GUIDED, M.POSHOLD, M.SPORT,
                     M.DRIFT, M.FLOWHOLD})
# modes that need a pilot's sticks: taken on the ground (simulated RC at rest, as ArduPilot's
# SITL has), refused in the air (there is no pilot to fly them)
PILOTED = frozenset({M.STABILIZE, M.ACRO, M.ALT_HOLD, M.POSHOLD, M.SPORT, M.DRIFT, M.FLOWHOLD})
FLOWN = PILOTED | {M.GUIDED, M.LOITER, M.BRAKE, M.RTL, M.LAND, M.AUTO}
KNOWN = frozenset(v for k, v in vars(M).items() if k.isupper())

MAV_MODE_FLAG_STABILIZE, MAV_MODE_FLAG_GUIDED, MAV_MODE_FLAG_MANUAL_INPUT = 16, 8, 64
MAV_MODE_FLAG_SAFETY_ARMED = 128


def base_mode(v) -> int:
    bm = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_STABILIZE | MAV_MODE_FLAG_MANUAL_INPUT
    if v.ap_mode in GUIDED_LIKE:
        bm |= MAV_MODE_FLAG_GUIDED
    if v.armed:
        bm |= MAV_MODE_FLAG_SAFETY_ARMED
    return bm


def heartbeat(v):
    return v.mav.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode(v),
                                  v.ap_mode, system_status(v))


def enter(sim, v, ap_mode: int) -> None:
    """Switch to ``ap_mode`` and set up the behaviour that flies it (hold point, targets)."""
    v.vel_ref_xy = None
    v.hold_xy = sim.position(v).copy()
    if ap_mode == M.GUIDED:                 # ModeGuided::init: hold here until given a target
        v.setpoint = None
        v.alt_target_m = v.alt_m
        v.mode = MODE_OFFBOARD
    elif ap_mode == M.RTL and v.in_air:
        v.rtl_phase = 0
        v.mode = MODE_RTL
    elif ap_mode == M.LAND:
        v.rtl_phase = 0
        v.mode = MODE_LAND
    elif ap_mode == M.AUTO:                 # the mission executor (sitl.auto) flies it
        v.mode = MODE_MISSION
    else:                                   # LOITER, BRAKE, piloted modes on the ground, RTL landed
        v.alt_target_m = v.alt_m
        v.mode = MODE_HOLD
    if ap_mode != v.ap_mode:
        v.ap_mode = ap_mode
        sim.send_heartbeat(v)


def _failed(v, ap_mode: int, why: str) -> int:
    v.statustext(4, f"Mode change to {copter_mode_name(ap_mode)} failed: {why}")
    return MAV_RESULT_FAILED


def request_mode(sim, v, ap_mode: int) -> int:
    """Copter::set_mode: ACCEPTED (also when already in the mode: nothing re-initialised) or
    FAILED."""
    if ap_mode not in KNOWN:
        v.statustext(4, f"No such mode {ap_mode}")
        return MAV_RESULT_FAILED
    if ap_mode == v.ap_mode:
        return MAV_RESULT_ACCEPTED
    if ap_mode == M.AUTO:
        return _request_auto(sim, v)
    if ap_mode not in FLOWN:
        return _failed(v, ap_mode, "not simulated")
    if ap_mode in PILOTED and v.armed and v.landed_state != LANDED_ON_GROUND:
        return _failed(v, ap_mode, "no pilot input")
    if gps.copter_mode_refused(sim, v, ap_mode):
        return _failed(v, ap_mode, "requires position")
    enter(sim, v, ap_mode)
    return MAV_RESULT_ACCEPTED


def _request_auto(sim, v) -> int:
    """ModeAuto::init: a mission beyond home, and a takeoff next when armed on the ground; then
    start_or_resume (MIS_RESTART 0: resume at the current item)."""
    s = v.mission
    if mission.count(v) <= 1:
        return _failed(v, M.AUTO, "init failed")
    if v.armed and v.landed_state == LANDED_ON_GROUND and not starts_with_takeoff(v):
        v.statustext(2, "Auto: Missing Takeoff Cmd")
        return _failed(v, M.AUTO, "init failed")
    enter(sim, v, M.AUTO)
    if s.run is None or s.run.done:
        auto.start(sim, v, max(1, s.current))
    return MAV_RESULT_ACCEPTED


def set_mode_common(sim, v, base: int, custom: int) -> int:
    """GCS_MAVLINK::_set_mode_common: only custom modes are meaningful."""
    if not (int(base) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
        return MAV_RESULT_DENIED
    return request_mode(sim, v, int(custom))


def handle_set_mode(sim, v, msg) -> None:
    result = set_mode_common(sim, v, msg.base_mode, msg.custom_mode)
    v.send(v.mav.command_ack_encode(11, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))


def handle_heartbeat(sim, v, msg) -> None:
    """A peer's HEARTBEAT: a companion computer gets the onboard-link treatment (as in PX4's
    flavour); the one from SYSID_MYGCS keeps the GCS failsafe away (GCS_MAVLINK::handle_heartbeat)."""
    p = v.peers.get(v.reply_to)
    if p is not None:
        p.onboard = msg.type == MAV_TYPE_ONBOARD_CONTROLLER
    if msg.get_srcSystem() == int(v.params["SYSID_MYGCS"]):
        v.gcs_heartbeat_s = sim.t


HANDLERS = {"SET_MODE": handle_set_mode, "HEARTBEAT": handle_heartbeat}
