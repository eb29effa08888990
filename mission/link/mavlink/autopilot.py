"""How the mission layer flies each autopilot: PX4's OFFBOARD or ArduCopter's GUIDED.

The mission layer reads the autopilot from each vehicle's HEARTBEAT (component 1, field
``autopilot``: 12 PX4, 3 ArduPilot; MAVLINK-NOTES, docs/mission_layer.md) and flies that vehicle
with its own conventions.  What differs is small and is all here, one frozen record per flavour:

=====================  ===========================================  ===========================================
step                   PX4 (``PX4``)                                ArduCopter (``ARDUPILOT``)
=====================  ===========================================  ===========================================
mode before arming     none (arms in Hold)                          GUIDED: DO_SET_MODE p1 = 1, p2 = 4
arm                    COMPONENT_ARM_DISARM (400) p1 = 1            the same (pymavlink's ``arducopter_arm``)
take off               NAV_TAKEOFF p7 = AMSL (home_alt + alt)       NAV_TAKEOFF p7 = alt above home, in GUIDED
take-off done          back in Hold (AUTO.LOITER) at altitude       altitude reached (stays in GUIDED)
mission mode           OFFBOARD after setpoints stream (p2 = 6)     GUIDED (already in it)
setpoints              SET_POSITION_TARGET_LOCAL_NED 0x0DC0         the same type_mask (ArduPilot's pos + vel)
streams                on its own                                   nothing until asked: REQUEST_DATA_STREAM
                                                                    and SET_MESSAGE_INTERVAL (real time)
GCS failsafe           COM_OF_LOSS_T on setpoints                   FS_GCS_ENABLE counts HEARTBEATs from
                                                                    SYSID_MYGCS only: set to ours if enabled
left the mission mode  re-entered (setpoint-loss failsafe: Hold)    not re-entered (a failsafe or a pilot did
                                                                    it; GUIDED position targets never time out)
end of mission         Hold: DO_SET_MODE 1|128, 4, 3                LOITER: DO_SET_MODE 1|128, 5
=====================  ===========================================  ===========================================

Sources: ArduCopter/mode.h (``Mode::Number``: GUIDED 4, LOITER 5, RTL 6, LAND 9), GCS_Mavlink.cpp
(``MAV_CMD_NAV_TAKEOFF``: ``takeoff_alt = packet.param7 * 100``, relative to home; DO_SET_MODE
takes ``param2`` as custom mode when ``param1`` has MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
mode_guided.cpp (position targets held; velocity/acceleration zeroed after GUID_TIMEOUT), PX4's
commander (OFFBOARD needs a setpoint stream first; NAV_TAKEOFF param7 is AMSL).
"""
from __future__ import annotations

from dataclasses import dataclass

from vehicle_sim.protocol import Px4Mode, px4_custom_mode

__all__ = ["Conventions", "PX4", "ARDUPILOT", "conventions_of"]

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
# ArduCopter/mode.h, enum class Mode::Number
COPTER_GUIDED, COPTER_LOITER, COPTER_RTL, COPTER_LAND = 4, 5, 6, 9
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


@dataclass(frozen=True)
class Conventions:
    """One autopilot's way of being flown by a companion computer (see the module's table)."""
    name: str                          # "px4" | "ardupilot"
    mission_mode: int                  # custom_mode the mission flies in (OFFBOARD / GUIDED)
    mission_mode_set: tuple            # DO_SET_MODE params 1..3 into the mission mode
    mode_before_arm: tuple | None      # DO_SET_MODE params before arming (ArduCopter: GUIDED)
    takeoff_amsl: bool                 # NAV_TAKEOFF param7 AMSL (PX4) or above home (ArduCopter)
    takeoff_done_mode: int             # custom_mode once the climb is done (Hold / GUIDED)
    hold_set: tuple                    # DO_SET_MODE params at the end (Hold / LOITER)
    resume_mission_mode: bool          # bring a vehicle that left the mission mode back
    # the modes a low-battery failsafe puts the vehicle in (RTL, LAND): never resumed from
    # (issue 14: the vehicle is docked = 3 until the mission layer is told otherwise)
    battery_failsafe_modes: tuple = ()


_ARMED = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED

PX4 = Conventions(
    name="px4", mission_mode=px4_custom_mode(Px4Mode.MAIN_OFFBOARD),
    mission_mode_set=(_ARMED, Px4Mode.MAIN_OFFBOARD, 0), mode_before_arm=None, takeoff_amsl=True,
    takeoff_done_mode=px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER),
    hold_set=(_ARMED, Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER), resume_mission_mode=True,
    battery_failsafe_modes=(px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_RTL),
                            px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LAND)))

ARDUPILOT = Conventions(
    name="ardupilot", mission_mode=COPTER_GUIDED, mission_mode_set=(_ARMED, COPTER_GUIDED, 0),
    mode_before_arm=(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_GUIDED, 0), takeoff_amsl=False,
    takeoff_done_mode=COPTER_GUIDED, hold_set=(_ARMED, COPTER_LOITER, 0),
    resume_mission_mode=False, battery_failsafe_modes=(COPTER_RTL, COPTER_LAND))


def conventions_of(autopilot: int) -> Conventions:
    """The conventions for a HEARTBEAT ``autopilot`` value: ArduPilot's for 3, PX4's otherwise
    (PX4's are the MAVLink common ones: OFFBOARD-style setpoints, standard commands)."""
    return ARDUPILOT if int(autopilot) == MAV_AUTOPILOT_ARDUPILOTMEGA else PX4
