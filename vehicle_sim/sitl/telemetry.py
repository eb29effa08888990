"""Telemetry streams: what goes out, how often, and how clients change it.

PX4 flavour: a vehicle streams on its own as soon as it has somewhere to send (a ground station
that sent it a packet, or ``--gcs-out``), at the default rates of ``DEFAULT_INTERVALS_S``, timed
in sim time and evaluated once per physics step (so rates above 1 / physics_dt_s, 10 Hz for the
paper's scenario, are capped there).  SET_MESSAGE_INTERVAL (and the older REQUEST_DATA_STREAM,
mapped onto ArduPilot's stream groups) change them; REQUEST_MESSAGE sends one message after its
COMMAND_ACK.  TIMESYNC requests are answered with the sim clock in ns.
"""
from __future__ import annotations

import math

import numpy as np

from vehicle_sim.protocol import MSG_FIRE_OUT, MSG_FIRE_REPORT, MSG_THERMAL_READING, ned_to_geodetic
from vehicle_sim.sitl import gps, missions, resources, sensing
from vehicle_sim.sitl.modes import (
    MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, MAV_RESULT_UNSUPPORTED,
)

__all__ = ["STREAMS", "DEFAULT_INTERVALS_S", "DATA_STREAM_GROUPS", "HANDLERS", "on_step",
           "set_interval", "request_message", "report_interval", "flush_deferred", "send_message"]

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR)
GYRO, ACCEL, MAG, ABS_PRESSURE, GPS = 0x1, 0x2, 0x4, 0x8, 0x20
MOTOR_OUTPUTS, GEOFENCE, AHRS, BATTERY, PREARM_CHECK = 0x8000, 0x100000, 0x200000, 0x2000000, 0x10000000
# PX4 (src/modules/mavlink/streams/SYS_STATUS.hpp, fillOutComponent): the health report's
# components that are present, enabled when present, healthy without errors; PREARM_CHECK only
# in health, when the vehicle can arm in its mode.  PX4 reports no GEOFENCE bit at all.
PX4_SENSORS = GYRO | ACCEL | MAG | ABS_PRESSURE | GPS | MOTOR_OUTPUTS | AHRS | BATTERY


def px4_sensor_bits(sim, v) -> tuple[int, int, int]:
    """(present, enabled, health) of SYS_STATUS, PX4 flavour; without a GPS fix the GPS is
    unhealthy and the vehicle cannot arm (sitl.gps)."""
    if gps.fix_lost(v):
        return PX4_SENSORS, PX4_SENSORS, PX4_SENSORS & ~GPS
    return PX4_SENSORS, PX4_SENSORS, PX4_SENSORS | PREARM_CHECK
# MISSION_INT, COMMAND_INT, PARAM_ENCODE_BYTEWISE, FTP, SET_POSITION_TARGET_LOCAL_NED, MAVLINK2,
# MISSION_FENCE, MISSION_RALLY (QGroundControl plans a fence and rally points only with these)
CAPABILITIES = 0x4 | 0x8 | 0x10 | 0x20 | 0x80 | 0x2000 | 0x4000 | 0x8000
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255    # "1.15.0 release", PX4 encoding


def _wire_geo(sim, xy, alt_m: float) -> tuple[int, int, int]:
    """(lat degE7, lon degE7, alt mm AMSL) of a scenario-frame point ``alt_m`` above home."""
    h = sim.home
    lat, lon, alt = ned_to_geodetic(float(xy[1]), float(xy[0]), -alt_m, h[0], h[1], h[2])
    return int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000))


def _sys_status(sim, v):
    bits = v.flavour.sensor_bits(sim, v)
    if sim.world.battery_spec is not None:      # issue 14: the world's pack (sitl.resources)
        volt, current, pct = resources.sys_status_battery(sim, v)
        return [v.mav.sys_status_encode(*bits, 200, volt, current, pct, 0, 0, 0, 0, 0, 0)]
    batt = sim.battery_fraction(v)
    volt = int(1000 * (13.2 + 3.6 * batt))
    return [v.mav.sys_status_encode(*bits, 200, volt, -1, int(round(100 * batt)), 0, 0, 0, 0, 0, 0)]


def _system_time(sim, v):
    return [v.mav.system_time_encode(int((sim.unix_epoch_s + sim.t) * 1e6), sim.time_boot_ms(v))]


def _gps_raw_int(sim, v):
    if gps.fix_lost(v):                     # no fix: the last one's position (sitl.gps)
        return [v.mav.gps_raw_int_encode(int(sim.t * 1e6), gps.GPS_FIX_TYPE_NO_FIX,
                                         *_wire_geo(sim, v.gps_loss.p0, v.alt_m),
                                         65535, 65535, 65535, 65535, 0)]
    p, vel = gps.reported(sim, v)           # the estimate (the truth unless the GPS is lost)
    speed = float(np.hypot(*vel))
    cog = centidegrees(math.atan2(vel[0], vel[1])) if speed > 0.1 else 65535
    return [v.mav.gps_raw_int_encode(int(sim.t * 1e6), 3, *_wire_geo(sim, p, v.alt_m), 80, 120,
                                     min(65534, int(round(speed * 100))), cog, 12)]


def centidegrees(rad: float) -> int:
    """A heading in cdeg, 0..35999 (GLOBAL_POSITION_INT.hdg, GPS_RAW_INT.cog): rounded first,
    wrapped after, so 359.996 deg is 0, never 36000."""
    return int(round(math.degrees(rad) * 100)) % 36000


def _int16(x: float) -> int:
    """An int16 wire field, saturated (the eq 5-7 model has no speed limit: a far reference gives
    a speed beyond GLOBAL_POSITION_INT's 327.67 m/s; LOCAL_POSITION_NED carries the float)."""
    return max(-32768, min(32767, int(round(x))))


def _global_position_int(sim, v):
    p, vel = gps.reported(sim, v)
    return [v.mav.global_position_int_encode(
        sim.time_boot_ms(v), *_wire_geo(sim, p, v.alt_m), int(round(v.alt_m * 1000)),
        _int16(vel[1] * 100), _int16(vel[0] * 100), _int16(-v.vz_mps * 100),
        centidegrees(v.yaw_rad))]


def _local_position_ned(sim, v):
    p, vel = gps.reported(sim, v)
    return [v.mav.local_position_ned_encode(sim.time_boot_ms(v), float(p[1]), float(p[0]), -v.alt_m,
                                            float(vel[1]), float(vel[0]), -v.vz_mps)]


def _attitude(sim, v):
    # (the heading itself is the flight layer's: flight.update_heading, every step)
    # a multirotor leans into its speed: small-angle tilt, pitch forward with ground speed
    pitch = -min(0.35, 0.02 * float(np.hypot(*sim.velocity(v))))
    return [v.mav.attitude_encode(sim.time_boot_ms(v), 0.0, pitch,
                                  (v.yaw_rad + math.pi) % (2 * math.pi) - math.pi, 0.0, 0.0, 0.0)]


def _vfr_hud(sim, v):
    speed = float(np.hypot(*sim.velocity(v)))
    throttle = 0 if not v.armed else (50 if v.in_air else 10)
    return [v.mav.vfr_hud_encode(speed, speed, int(round(math.degrees(v.yaw_rad))) % 360,
                                 throttle, sim.home[2] + v.alt_m, v.vz_mps)]


def _battery_status(sim, v):
    """id 0: the flight battery; id 1: the water tank (function PAYLOAD), remaining = water left;
    with issue 14's [battery] / [water] tables, the world's pack and tank (sitl.resources)."""
    if sim.world.battery_spec is not None:
        battery = resources.flight_battery(sim, v)
    else:
        batt = sim.battery_fraction(v)
        cells = [int(1000 * (13.2 + 3.6 * batt))] + [65535] * 9
        battery = v.mav.battery_status_encode(0, 1, 3, 32767, cells, -1, -1, -1,
                                              int(round(100 * batt)))
    if sim.world.water_spec is not None:
        return [battery, resources.tank(sim, v)]
    water = int(round(100 * sim.water_left_fraction(v)))
    return [battery, v.mav.battery_status_encode(1, 4, 0, 32767, [65535] * 10, -1, -1, -1, water)]


def _home_position(sim, v):
    n, e = float(v.home_xy[1]), float(v.home_xy[0])
    return [v.mav.home_position_encode(*_wire_geo(sim, v.home_xy, 0.0), n, e, 0.0,
                                       [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(sim.t * 1e6))]


def px4_autopilot_version(sim, v):
    return [v.mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, v.sysid)]


def _mission_current(sim, v):
    """MISSION_CURRENT, once there is a mission (before that, nothing: a swarmfire economy,
    both autopilots send it with total 0 / UINT16_MAX)."""
    if v.mission is None or not v.mission.items:
        return []
    return [missions.current_message(sim, v)]


def _estimator_status(sim, v):
    """PX4's ESTIMATOR_STATUS (flags; the test ratios not modelled: 0); ArduPilot sends none."""
    if v.autopilot == "ardupilot":
        return []
    flags = gps.ESTIMATOR_NO_POSITION if gps.position_lost(sim, v) else gps.ESTIMATOR_HEALTHY
    return [v.mav.estimator_status_encode(int(sim.t * 1e6), flags, 0, 0, 0, 0, 0, 0, 0, 0)]


STREAMS = {   # message id -> (name, builder)
    0: ("HEARTBEAT", lambda sim, v: [v.flavour.heartbeat(v)]),
    1: ("SYS_STATUS", _sys_status),
    2: ("SYSTEM_TIME", _system_time),
    24: ("GPS_RAW_INT", _gps_raw_int),
    30: ("ATTITUDE", _attitude),
    32: ("LOCAL_POSITION_NED", _local_position_ned),
    33: ("GLOBAL_POSITION_INT", _global_position_int),
    42: ("MISSION_CURRENT", _mission_current),
    74: ("VFR_HUD", _vfr_hud),
    147: ("BATTERY_STATUS", _battery_status),
    148: ("AUTOPILOT_VERSION", lambda sim, v: v.flavour.autopilot_version(sim, v)),
    193: ("EKF_STATUS_REPORT", lambda sim, v: v.flavour.ekf_status_report(sim, v)),
    230: ("ESTIMATOR_STATUS", _estimator_status),
    242: ("HOME_POSITION", _home_position),
    245: ("EXTENDED_SYS_STATE",
          lambda sim, v: [v.mav.extended_sys_state_encode(0, v.landed_state)]),
    MSG_THERMAL_READING: ("THERMAL_READING", sensing.thermal_reading),
    MSG_FIRE_REPORT: ("FIRE_REPORT", sensing.fire_reports),
    MSG_FIRE_OUT: ("FIRE_OUT", sensing.fire_out),
}
_BY_NAME = {name: mid for mid, (name, _) in STREAMS.items()}

DEFAULT_INTERVALS_S = {0: 1.0, 1: 1.0, 2: 1.0, 24: 1.0, 30: 0.2, 32: 0.1, 33: 0.2, 42: 1.0, 74: 0.5,
                       147: 1.0, 242: 5.0, 245: 1.0, MSG_THERMAL_READING: 1.0, MSG_FIRE_REPORT: 1.0,
                       MSG_FIRE_OUT: 5.0}

# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM, as ArduPilot groups them)
DATA_STREAM_GROUPS = {
    1: (24,),                 # RAW_SENSORS
    2: (1, 24, 42, 245),      # EXTENDED_STATUS (MISSION_CURRENT: MSG_CURRENT_WAYPOINT)
    3: (), 4: (),             # RC_CHANNELS, RAW_CONTROLLER: nothing to send
    6: (33, 32),              # POSITION
    10: (30,),                # EXTRA1
    11: (74,),                # EXTRA2
    12: (2, 147, 242, 193),   # EXTRA3 (EKF_STATUS_REPORT: ArduCopter only)
}
DATA_STREAM_GROUPS[0] = tuple(sorted({m for g in DATA_STREAM_GROUPS.values() for m in g}))


def init_streams(v, defaults: dict | None = None) -> None:
    """The flavour's stream rates at boot (PX4: ``DEFAULT_INTERVALS_S``; ArduCopter: only the
    HEARTBEAT until asked), which SET_MESSAGE_INTERVAL 0 restores."""
    v.default_intervals = dict(DEFAULT_INTERVALS_S if defaults is None else defaults)
    v.intervals = dict(v.default_intervals)
    v.next_due = {mid: 0.0 for mid in v.intervals}
    v.deferred = []


def _emit(sim, v, mid: int) -> None:
    for msg in STREAMS[mid][1](sim, v):
        v.send(msg)


def on_step(sim, v, *, skip: frozenset = frozenset()) -> None:
    """Send every stream that is due at the current sim time.  ``skip``: message names sent
    anyway at this step (lockstep's tick observation): their schedule advances, nothing is sent."""
    if not v.connected:
        return
    t = sim.t
    for mid, iv in v.intervals.items():
        if iv <= 0:
            continue
        due = v.next_due.get(mid, 0.0)
        if t + 1e-9 >= due:
            if STREAMS[mid][0] not in skip:
                _emit(sim, v, mid)
            due += iv
            v.next_due[mid] = due if due > t else t + iv


def send_message(sim, v, name: str) -> None:
    _emit(sim, v, _BY_NAME[name])


# our dialect's sensing messages, which a vehicle without fire sensing (``Sim.fire_sensing``) has
# no stream for: the interval and request commands for them are refused as a stock autopilot
# refuses an id it has no message for (docs/sitl.md, "Dialect")
DIALECT_SENSING_IDS = (MSG_THERMAL_READING, MSG_FIRE_REPORT, MSG_FIRE_OUT)


def _no_sensing(sim, mid: int) -> bool:
    return not sim.fire_sensing and mid in DIALECT_SENSING_IDS


def set_interval(sim, v, mid: int, interval_us: float) -> int:
    if _no_sensing(sim, mid) and v.autopilot == "ardupilot":
        v.statustext(6, f"No ap_message for mavlink id ({mid})")     # GCS_Common.cpp
        return MAV_RESULT_DENIED
    if mid not in STREAMS or _no_sensing(sim, mid) or not math.isfinite(interval_us):
        return MAV_RESULT_FAILED
    if interval_us < 0:
        v.intervals[mid] = 0.0
    elif interval_us == 0:
        v.intervals[mid] = v.default_intervals.get(mid, 0.0)
    else:
        v.intervals[mid] = interval_us / 1e6
    v.next_due[mid] = sim.t
    return MAV_RESULT_ACCEPTED


def report_interval(sim, v, mid: int) -> int:
    if mid not in STREAMS or _no_sensing(sim, mid):
        return MAV_RESULT_FAILED
    iv = v.intervals.get(mid, 0.0)
    v.deferred.append(v.mav.message_interval_encode(mid, int(iv * 1e6) if iv > 0 else -1))
    return MAV_RESULT_ACCEPTED


def request_message(sim, v, mid: int) -> int:
    """Message ``mid`` once, sent after the command's COMMAND_ACK (``flush_deferred``)."""
    if _no_sensing(sim, mid):
        return MAV_RESULT_FAILED
    if mid not in STREAMS:
        return MAV_RESULT_UNSUPPORTED
    v.deferred.extend(STREAMS[mid][1](sim, v))
    return MAV_RESULT_ACCEPTED


def flush_deferred(sim, v) -> None:
    pending, v.deferred = v.deferred, []
    for m in pending:
        v.send(m)


def handle_request_data_stream(sim, v, msg) -> None:
    group = DATA_STREAM_GROUPS.get(msg.req_stream_id)
    if group is None:
        return
    rate = msg.req_message_rate
    for mid in group:
        if not msg.start_stop or rate <= 0:
            v.intervals[mid] = 0.0 if not msg.start_stop else v.default_intervals.get(mid, 0.0)
        else:
            v.intervals[mid] = 1.0 / rate
        v.next_due[mid] = sim.t


def handle_timesync(sim, v, msg) -> None:
    if msg.tc1 == 0:
        v.send(v.mav.timesync_encode(int(round(sim.t * 1e9)), msg.ts1))


HANDLERS = {"REQUEST_DATA_STREAM": handle_request_data_stream, "TIMESYNC": handle_timesync}
