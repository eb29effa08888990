"""How ArduCopter flies AUTO (ArduCopter/mode_auto.cpp, libraries/AP_Mission/AP_Mission.cpp):
the rules the shared executor (``vehicle_sim.sitl.auto``) asks the ArduCopter flavour; docs/sitl.md,
"Flying it", tells the whole of it.

* On the ground the takeoff waits for ``auto_armed``, which the pilot's throttle sets on a real
  vehicle; with no RC here it is set by a GUIDED takeoff and by MAV_CMD_MISSION_START
  (``GCS_MAVLINK_Copter::handle_MAV_CMD_MISSION_START``), or skipped with AUTO_OPTIONS bit 1.
* Waypoints are reached inside WPNAV_RADIUS (3-D; the item's param2 radius is not stored by
  Copter).  MISSION_ITEM_REACHED for every item Copter's ``verify_command`` completes, not the
  DO_SET_SERVO / relay family that AP_Mission verifies itself.  DO_SET_SERVO on
  SPRAY_SERVO_CHANNEL is the sprayer.
* NAV_RETURN_TO_LAUNCH is flown inside AUTO, reached once landed.  After the last item the
  vehicle loiters where it is, still in AUTO, or disarms if landed (``exit_mission``).
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import SPRAY_SERVO_CHANNEL, SPRAY_SERVO_PWM_ON, CopterMode
from vehicle_sim.sitl import auto, commands, flight
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND

__all__ = ["RULES", "starts_with_takeoff"]

# verified inside AP_Mission::verify_command: no MISSION_ITEM_REACHED from Copter
AP_VERIFIED = frozenset({211, 183, 181, 184, 182, 202, 203, 206, 208, 215})


def starts_with_takeoff(v) -> bool:
    """``AP_Mission::starts_with_takeoff_cmd``: the next navigation item (NAV_DELAY skipped)."""
    for item in v.mission.items[max(1, v.mission.current):][:16]:
        if not mi.is_nav(item.command) or item.command == 93:
            continue
        return item.command == mi.NAV_TAKEOFF
    return False


class ArduCopterRules:
    rtl_reference = staticmethod(flight.rtl_reference)

    def in_mission(self, v) -> bool:
        return v.ap_mode == CopterMode.AUTO

    def may_fly(self, sim, v) -> bool:
        """On the ground AUTO waits for auto_armed, or AUTO_OPTIONS bit 1 (AllowTakeOffWithout-
        RaisingThrottle, ``ModeAuto::takeoff_run``)."""
        return v.auto_armed or v.landed_state != LANDED_ON_GROUND or \
            bool(int(v.params["AUTO_OPTIONS"]) & 2)

    def changed(self, sim, v) -> None:
        if v.ap_mode == CopterMode.AUTO:
            auto.start(sim, v)

    def reached_for(self, item) -> bool:
        return item.seq != 0 and item.command not in AP_VERIFIED

    def alt_tol(self, v) -> float:
        return v.params["WPNAV_RADIUS"] / 100.0

    def arrived(self, v, item, dist_xy: float, dz: float) -> bool:
        return math.hypot(dist_xy, dz) <= v.params["WPNAV_RADIUS"] / 100.0

    def takeoff_first(self, sim, v) -> float | None:
        return None

    def began(self, sim, v, run) -> None:
        pass

    def sprayer_item(self, sim, v, item) -> None:
        if item.command == mi.DO_SET_SERVO and int(item[1]) == SPRAY_SERVO_CHANNEL:
            commands.set_sprayer(sim, v, item[2] >= SPRAY_SERVO_PWM_ON)

    def rtl_item(self, sim, v, run) -> None:
        v.rtl_phase = 0
        v.hold_xy = sim.position(v).copy()

    def rtl_done(self, sim, v) -> bool:
        return v.rtl_phase == 2 and v.landed_state == LANDED_ON_GROUND

    def finished(self, sim, v) -> None:
        if v.landed_state == LANDED_ON_GROUND:
            if v.armed:
                sim.disarm(v, "mission complete")
            return
        v.hold_xy = sim.position(v).copy()
        v.alt_target_m = v.alt_m


RULES = ArduCopterRules()
