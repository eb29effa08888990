"""How PX4 flies a mission (src/modules/navigator/mission_base.cpp, mission_block.cpp,
navigator_main.cpp; commander's mode handling): the rules the shared executor
(``vehicle_sim.sitl.auto``) asks the PX4 flavour.

* Mission mode (AUTO.MISSION) needs an uploaded mission ("Mission denied: no mission"); arming is
  allowed in it, and an armed vehicle on the ground takes off by itself: a takeoff item climbs to
  its altitude, any other first item gets a takeoff to MIS_TAKEOFF_ALT first (PX4 inserts one).
  MAV_CMD_MISSION_START switches to Mission mode (param1: the first item).
* A waypoint is reached inside its param2 acceptance radius (NAV_ACC_RAD when 0) and
  NAV_MC_ALT_RAD of its altitude (``MissionBlock::is_mission_item_reached_or_completed``); every
  item, DO items included, is reported with MISSION_ITEM_REACHED (``seq_reached``).
* DO items run in order, each when it becomes current.  DO_SET_ACTUATOR is the sprayer as the
  command is (actuator 1 of set 0).
* NAV_RETURN_TO_LAUNCH: the item is reached and the vehicle goes to RTL mode.  After the last
  item: "Mission finished, loitering" and Hold (a landed vehicle: "Mission finished, landed").
* A new upload, a clear or MISSION_SET_CURRENT while flying the mission: it goes on from the
  current item of the new list; a clear (no mission) leaves Mission mode for Hold.
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import SPRAY_ACTUATOR_INDEX
from vehicle_sim.sitl import auto, commands, flight, modes
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl.missions import MissionStore
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND, MODE_HOLD, MODE_MISSION, MODE_RTL

__all__ = ["RULES", "new_store"]


def new_store() -> MissionStore:
    return MissionStore()


class Px4Rules:
    rtl_reference = staticmethod(flight.rtl_reference)

    @staticmethod
    def in_mission(v) -> bool:
        return v.mode == MODE_MISSION

    @staticmethod
    def may_fly(sim, v) -> bool:
        return True

    @staticmethod
    def changed(sim, v) -> None:
        if v.mode != MODE_MISSION:
            return
        if not v.mission.items:
            modes.enter(sim, v, MODE_HOLD)
        else:
            auto.start(sim, v)

    @staticmethod
    def reached_for(item) -> bool:
        return True

    @staticmethod
    def alt_tol(v) -> float:
        return v.params["NAV_MC_ALT_RAD"]

    @staticmethod
    def arrived(v, item, dist_xy: float, dz: float) -> bool:
        radius = item[2] if item.command == mi.NAV_WAYPOINT and item[2] > 0 else \
            v.params["NAV_ACC_RAD"]
        return dist_xy <= radius and abs(dz) <= v.params["NAV_MC_ALT_RAD"]

    @staticmethod
    def takeoff_first(sim, v) -> float | None:
        return v.params["MIS_TAKEOFF_ALT"]

    @staticmethod
    def began(sim, v, run) -> None:
        pass

    @staticmethod
    def sprayer_item(sim, v, item) -> None:
        if item.command != mi.DO_SET_ACTUATOR:
            return
        value = item[SPRAY_ACTUATOR_INDEX] if SPRAY_ACTUATOR_INDEX <= 4 else item.x
        if int(item.z) == 0 and math.isfinite(value):     # param7: the actuator set
            commands.set_sprayer(sim, v, value > 0.5)

    @staticmethod
    def rtl_item(sim, v, run) -> None:
        auto.reached(sim, v, run.seq)
        run.done = True
        modes.enter(sim, v, MODE_RTL)

    @staticmethod
    def rtl_done(sim, v) -> bool:
        return False

    @staticmethod
    def finished(sim, v) -> None:
        if v.landed_state == LANDED_ON_GROUND:
            v.statustext(6, "Mission finished, landed")
            return
        v.statustext(6, "Mission finished, loitering")
        modes.enter(sim, v, MODE_HOLD)


RULES = Px4Rules()
