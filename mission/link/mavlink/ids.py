"""The MAVLink numbers the mission layer uses (standard common.xml; our dialect's come from
``vehicle_sim.protocol``), the setpoint's type_mask and the PX4 modes it asks for and reads."""
from __future__ import annotations

import re

from vehicle_sim.protocol import Px4Mode, px4_custom_mode

# MAVLink ids used (standard common.xml)
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_ACTUATOR = 187
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_DATA_STREAM_EXTENDED_STATUS, MAV_DATA_STREAM_POSITION, MAV_DATA_STREAM_EXTRA3 = 2, 6, 12
MAV_PARAM_TYPE_INT16 = 4
# the standard fallback of a companion computer's temperature detector (docs/mission_layer.md)
NAMED_TEMP, NAMED_DTDT = "SF_TEMP", "SF_DTDT"
MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE = 1, 32, 245
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
ANY_RESULT = tuple(range(256))     # _commands(ok=...): every ACK result accepted (checked after)
MAV_FRAME_LOCAL_NED = 1
# type_mask bits mean ignore: acceleration (0x1C0), yaw (0x400), yaw rate (0x800) ignored;
# position x, y, z and velocity vx, vy, vz used (vz = 0).  0x0DC0, ArduPilot's "position +
# velocity"; PX4 takes it too.
TYPE_MASK_POS_VEL = 0x0DC0
HEALTH_BITS = 0x1 | 0x2 | 0x4 | 0x20          # gyro, accel, mag, GPS (what MAVSDK's health_all_ok needs)
PREARM_BIT = 0x10000000
MODE_OFFBOARD = px4_custom_mode(Px4Mode.MAIN_OFFBOARD)
LANDED_ON_GROUND = 1                  # MAV_LANDED_STATE_ON_GROUND
BATTERY_MODE_HOT_SWAP = 2             # MAV_BATTERY_MODE_HOT_SWAP: the battery swap at a base
CHARGE_STATE_CHARGING = 7             # MAV_BATTERY_CHARGE_STATE_CHARGING: the tank refilling
MODE_HOLD = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER)
FIRE_OUT_PATTERN = re.compile(r"^FIRE (\d+) OUT ([0-9.]+)s peak ([0-9.eE+-]+)m2$")
