"""Telemetry streams and AUTOPILOT_VERSION, ArduCopter flavour.

ArduCopter streams nothing but its HEARTBEAT (1 Hz, on every link) until a ground station asks:
the SRn_* stream-rate parameters of a link default to 0, and a client sets them with
REQUEST_DATA_STREAM (per stream group: RAW_SENSORS, EXTENDED_STATUS, POSITION, EXTRA1..3, as
GCS_MAVLINK_Copter's STREAM_* lists group messages) or per message with SET_MESSAGE_INTERVAL
(libraries/GCS_MAVLink/GCS_Common.cpp).  MAVProxy asks for 4 Hz, ArduPilot's autotest for 10.
SET_MESSAGE_INTERVAL 0 restores this default (off).  The handlers are the shared ``telemetry``
ones; only the defaults differ.

AUTOPILOT_VERSION: the capabilities ArduCopter reports that this vehicle has (MISSION_INT for the
guided "fly to" items, COMMAND_INT, FTP (the parameter file, sitl.ftp), SET_POSITION_TARGET_LOCAL_NED
/ _GLOBAL_INT, PARAM_FLOAT (parameters as floats, C-cast), MAVLINK2; not fence or rally upload,
compass calibration, terrain, flight termination, attitude targets), firmware as ArduCopter encodes it:
major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL (255).
"""
from __future__ import annotations

__all__ = ["DEFAULT_INTERVALS_S", "CAPABILITIES", "FLIGHT_SW_VERSION", "autopilot_version",
           "ekf_status_report", "MSG_EKF_STATUS_REPORT", "sensor_bits"]

MSG_EKF_STATUS_REPORT = 193
# EKF_STATUS_FLAGS of a healthy GPS-aided EKF: attitude, horizontal and vertical velocity,
# relative and absolute horizontal position, absolute vertical position, predicted horizontal
# position (relative, absolute).  DroneKit's ``is_armable`` waits for PRED_POS_HORIZ_ABS (512).
EKF_FLAGS_HEALTHY = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512

DEFAULT_INTERVALS_S = {0: 1.0}      # HEARTBEAT only
CAPABILITIES = 0x2 | 0x4 | 0x8 | 0x20 | 0x80 | 0x100 | 0x2000
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 255       # "4.5.7 official"


def autopilot_version(sim, v):
    return [v.mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, v.sysid)]


def ekf_status_report(sim, v):
    """EKF_STATUS_REPORT (ardupilotmega.xml, id 193; in ArduCopter's EXTRA3 stream group): the
    message class from pymavlink's ardupilotmega dialect, packed by this vehicle's encoder (it is
    not in the swarmfire dialect, which extends common.xml only).  Variances 0.01: all healthy."""
    from vehicle_sim.protocol import ardupilotmega_message
    from vehicle_sim.sitl import gps
    flags = gps.ESTIMATOR_NO_POSITION if gps.position_lost(sim, v) else EKF_FLAGS_HEALTHY
    return [ardupilotmega_message("EKF_STATUS_REPORT", flags, 0.01, 0.01, 0.01, 0.01, 0.0, 0.0)]


# SYS_STATUS as GCS::update_sensor_status_flags and GCS_Copter::update_vehicle_sensor_status_flags
# fill it: the sensors and controllers of a flying copter present, enabled and healthy (gyro,
# accel, mag, baro, GPS, rate / attitude / yaw / altitude / position control, motors, AHRS,
# battery, pre-arm), and the fence as AC_Fence::sys_status_present / _enabled / _failed say:
# present when FENCE_TYPE has a kind (the area stands in for an uploaded polygon), enabled when
# also FENCE_ENABLE and FENCE_ACTION is not report-only, and healthy unless present and
# breached -- healthy also when absent, so a GCS (MAVProxy's fence module) sees no breach.
# The pre-arm bit as GCS::update_sensor_status_flags sets it: present always, enabled when
# ARMING_CHECK is not 0, healthy (this vehicle's checks pass) when enabled.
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
    from vehicle_sim.sitl import gps
    gps_bad = _GPS if gps.fix_lost(v) else 0            # no fix: the GPS unhealthy (sitl.gps)
    return (_COPTER_SENSORS | fence_p | _PREARM, _COPTER_SENSORS | fence_e | prearm,
            (_COPTER_SENSORS & ~gps_bad) | (0 if failed else _GEOFENCE) | prearm)
