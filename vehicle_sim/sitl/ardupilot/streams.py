"""Telemetry streams and AUTOPILOT_VERSION, ArduCopter flavour (docs/sitl.md, rows "streams",
"EKF_STATUS_REPORT", "AUTOPILOT_VERSION" and "SYS_STATUS bits").

ArduCopter streams nothing but its HEARTBEAT until a ground station asks (the SRn_* stream rates
default to 0; REQUEST_DATA_STREAM per group or SET_MESSAGE_INTERVAL, GCS_Common.cpp): the
handlers are the shared ``telemetry`` ones, only the defaults differ.  AUTOPILOT_VERSION: the
capabilities of ``GCS_MAVLINK_Copter::capabilities()`` that this vehicle has, firmware as
ArduCopter encodes it: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL.
"""
from __future__ import annotations

from vehicle_sim.protocol import ardupilotmega_message
from vehicle_sim.sitl import gps

__all__ = ["DEFAULT_INTERVALS_S", "CAPABILITIES", "FLIGHT_SW_VERSION", "autopilot_version",
           "ekf_status_report", "MSG_EKF_STATUS_REPORT", "sensor_bits"]

MSG_EKF_STATUS_REPORT = 193
# EKF_STATUS_FLAGS of a healthy GPS-aided EKF: attitude, horizontal and vertical velocity,
# relative and absolute horizontal position, absolute vertical position, predicted horizontal
# position (relative, absolute).  DroneKit's ``is_armable`` waits for PRED_POS_HORIZ_ABS (512).
EKF_FLAGS_HEALTHY = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512

DEFAULT_INTERVALS_S = {0: 1.0}      # HEARTBEAT only
CAPABILITIES = 0x2 | 0x4 | 0x8 | 0x20 | 0x80 | 0x100 | 0x2000 | 0x4000 | 0x8000   # + FENCE, RALLY
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 255       # "4.5.7 official"


def autopilot_version(sim, v):
    return [v.mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, v.sysid)]


def ekf_status_report(sim, v):
    """EKF_STATUS_REPORT (ardupilotmega.xml, id 193; in ArduCopter's EXTRA3 stream group): the
    message class from pymavlink's ardupilotmega dialect, packed by this vehicle's encoder (it is
    not in the swarmfire dialect, which extends common.xml only).  Variances 0.01: all healthy."""
    flags = gps.ESTIMATOR_NO_POSITION if gps.position_lost(sim, v) else EKF_FLAGS_HEALTHY
    return [ardupilotmega_message("EKF_STATUS_REPORT", flags, 0.01, 0.01, 0.01, 0.01, 0.0, 0.0)]


# SYS_STATUS as GCS::update_sensor_status_flags and GCS_Copter::update_vehicle_sensor_status_flags
# fill it: a flying copter's sensors and controllers present, enabled and healthy; the fence as
# AC_Fence::sys_status_present / _enabled / _failed say (healthy also when absent, so a GCS sees
# no breach); the pre-arm bit present always, enabled and healthy when ARMING_CHECK is not 0.
_COPTER_SENSORS = (0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x400 | 0x800 | 0x1000 | 0x2000 | 0x4000
                   | 0x8000 | 0x200000 | 0x2000000)
_GEOFENCE, _PREARM, _GPS = 0x100000, 0x10000000, 0x20


def sensor_bits(sim, v) -> tuple[int, int, int]:
    prm = v.params
    present = bool(int(prm["FENCE_TYPE"]) & 7)
    enabled = present and int(prm["FENCE_ENABLE"]) != 0 and int(prm["FENCE_ACTION"]) != 0
    failed = present and v.fence_breached
    fence_p, fence_e = (_GEOFENCE if present else 0), (_GEOFENCE if enabled else 0)
    prearm = _PREARM if int(prm["ARMING_CHECK"]) != 0 else 0
    gps_bad = _GPS if gps.fix_lost(v) else 0            # no fix: the GPS unhealthy (sitl.gps)
    return (_COPTER_SENSORS | fence_p | _PREARM, _COPTER_SENSORS | fence_e | prearm,
            (_COPTER_SENSORS & ~gps_bad) | (0 if failed else _GEOFENCE) | prearm)
