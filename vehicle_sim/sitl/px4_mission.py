"""How PX4 flies a mission (src/modules/navigator/mission_base.cpp, mission_block.cpp,
navigator_main.cpp; commander's mode handling): the rules the shared executor
(``vehicle_sim.sitl.auto``) asks the PX4 flavour.  What they do (the inserted takeoff, the
acceptance radii of ``MissionBlock::is_mission_item_reached_or_completed``, MISSION_ITEM_REACHED
for every item, an RTL item handing over to RTL mode, the end in Hold): docs/sitl.md, "Flying
it" and "Starting a mission".
"""
from __future__ import annotations

import math

from vehicle_sim.protocol import SPRAY_ACTUATOR_INDEX
from vehicle_sim.sitl import auto, commands, flight, modes
from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl.vehicle import LANDED_ON_GROUND, MODE_HOLD, MODE_MISSION, MODE_RTL

__all__ = ["RULES"]


class Px4Rules:
    rtl_reference = staticmethod(flight.rtl_reference)

    def in_mission(self, v) -> bool:
        return v.mode == MODE_MISSION

    def may_fly(self, sim, v) -> bool:
        return True

    def changed(self, sim, v) -> None:
        if v.mode != MODE_MISSION:
            return
        if not v.mission.items:
            modes.enter(sim, v, MODE_HOLD)
        else:
            auto.start(sim, v)

    def reached_for(self, item) -> bool:
        return True

    def alt_tol(self, v) -> float:
        return v.params["NAV_MC_ALT_RAD"]

    def arrived(self, v, item, dist_xy: float, dz: float) -> bool:
        radius = item[2] if item.command == mi.NAV_WAYPOINT and item[2] > 0 else \
            v.params["NAV_ACC_RAD"]
        return dist_xy <= radius and abs(dz) <= v.params["NAV_MC_ALT_RAD"]

    def takeoff_first(self, sim, v) -> float | None:
        return v.params["MIS_TAKEOFF_ALT"]

    def began(self, sim, v, run) -> None:
        pass

    def sprayer_item(self, sim, v, item) -> None:
        if item.command != mi.DO_SET_ACTUATOR:
            return
        value = item[SPRAY_ACTUATOR_INDEX] if SPRAY_ACTUATOR_INDEX <= 4 else item.x
        if int(item.z) == 0 and math.isfinite(value):     # param7: the actuator set
            commands.set_sprayer(sim, v, value > 0.5)

    def rtl_item(self, sim, v, run) -> None:
        auto.reached(sim, v, run.seq)
        run.done = True
        modes.enter(sim, v, MODE_RTL)

    def rtl_done(self, sim, v) -> bool:
        return False

    def finished(self, sim, v) -> None:
        if v.landed_state == LANDED_ON_GROUND:
            v.statustext(6, "Mission finished, landed")
            return
        v.statustext(6, "Mission finished, loitering")
        modes.enter(sim, v, MODE_HOLD)


RULES = Px4Rules()
