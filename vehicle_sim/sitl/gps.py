"""GPS loss: the receiver loses its fix, the estimator dead-reckons and then gives the position
up, and each autopilot reacts as its own code does (docs/testing.md, the faults).

What is modelled, both flavours (``set_lost(sim, v, True)``, the testing API's
``fleet.gps_loss(i)``; in sim time):

* the receiver: GPS_RAW_INT at once ``fix_type`` 1 (GPS_FIX_TYPE_NO_FIX), 0 satellites,
  ``eph`` / ``epv`` 65535 (unknown), no velocity or course, the last fix's position;
  SYS_STATUS's GPS sensor (0x20) present and enabled but not healthy (PX4 also clears the
  pre-arm bit: it could not arm in a position mode);
* the estimator: it dead-reckons on the velocity it had at the loss for ``DEAD_RECKON_S`` (PX4
  EKF2: EKF2_NOAID_TOUT, 5 s by default; ArduPilot EKF3: ``posRetryTimeNoVel_ms`` = 7000, a
  constant of AP_NavEKF3.h), then holds that position (no aiding: constant position).  What the
  vehicle reports -- LOCAL_POSITION_NED, GLOBAL_POSITION_INT (horizontal; the altitude stays
  barometric, true) -- is that estimate, while the world goes on moving the true vehicle
  (``fleet.state`` in process is the truth).  Past ``DEAD_RECKON_S`` the estimator flags drop
  the horizontal velocity and position (ArduPilot EKF_STATUS_REPORT: attitude, vertical velocity
  and position, CONST_POS_MODE; PX4 ESTIMATOR_STATUS likewise); the variances are not modelled.
  The flight itself is not flown on the estimate before that (a simplification: the world's
  vehicle follows its commands on its true position); after it, the vehicle has no horizontal
  position control at all: level, its velocity decays (the hold point follows it).
* the reaction, once the position is given up, is each flavour's own (``ardupilot.failsafe.
  ekf_check``: ArduCopter/ekf_check.cpp, the EKF failsafe; ``px4.gps_fallback``: commander's
  Failsafe::checkModeFallback, Descend shown as AUTO.LAND); what each does, and on the fix's
  return: docs/testing.md, "GPS loss".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vehicle_sim.protocol import CopterMode

__all__ = ["GpsLoss", "set_lost", "step", "clear", "reported", "position_lost", "fix_lost",
           "copter_mode_refused", "COPTER_NEEDS_POSITION",
           "DEAD_RECKON_S", "EKF_CHECK_S", "GPS_FIX_TYPE_NO_FIX", "ESTIMATOR_HEALTHY",
           "ESTIMATOR_NO_POSITION"]

GPS_FIX_TYPE_NO_FIX, GPS_FIX_TYPE_3D_FIX = 1, 3
DEAD_RECKON_S = {"px4": 5.0, "ardupilot": 7.0}
EKF_CHECK_S = 1.0
# EKF_STATUS_FLAGS / ESTIMATOR_STATUS_FLAGS (the same bits): attitude 1, horizontal velocity 2,
# vertical velocity 4, horizontal position relative 8 / absolute 16, vertical absolute 32,
# constant position mode 128, predicted horizontal position relative 256 / absolute 512
ESTIMATOR_HEALTHY = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512
ESTIMATOR_NO_POSITION = 1 | 4 | 32 | 128
# ArduCopter modes whose Mode::requires_GPS() is true (those this simulator knows)
COPTER_NEEDS_POSITION = frozenset({CopterMode.GUIDED, CopterMode.LOITER, CopterMode.RTL,
                                    CopterMode.AUTO, CopterMode.BRAKE, CopterMode.POSHOLD,
                                    CopterMode.CIRCLE, CopterMode.DRIFT, CopterMode.SMART_RTL})


@dataclass
class GpsLoss:
    since_s: float
    p0: np.ndarray              # (2,) true position at the loss, scenario frame
    v0: np.ndarray              # (2,) velocity at the loss
    intended_mode: int | None = None    # PX4: the mode its fallback replaced
    reacted: bool = False       # the flavour's failsafe has fired
    good_since_s: float | None = None   # ArduPilot: the fix back, the EKF checks passing since


def set_lost(sim, v, lost: bool) -> None:
    """The GPS fault on (the fix lost now) or off (the fix back now)."""
    if lost and v.gps_loss is None:
        v.gps_loss = GpsLoss(sim.t, sim.position(v).copy(), sim.velocity(v).copy())
    elif not lost and v.gps_loss is not None:
        if v.gps_loss.good_since_s is None:
            v.gps_loss.good_since_s = sim.t
        v.gps_fix_back = True


def fix_lost(v) -> bool:
    """The receiver has no fix now."""
    return v.gps_loss is not None and not v.gps_fix_back


def position_lost(sim, v) -> bool:
    """The estimator has given the horizontal position up (dead reckoning over)."""
    g = v.gps_loss
    return g is not None and not v.gps_fix_back and \
        sim.t - g.since_s >= DEAD_RECKON_S[v.autopilot] - 1e-9


def reported(sim, v) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) the vehicle reports, scenario frame: the estimate."""
    if not fix_lost(v):
        return sim.position(v), sim.velocity(v)
    g = v.gps_loss
    dr = min(sim.t - g.since_s, DEAD_RECKON_S[v.autopilot])
    vel = g.v0 if sim.t - g.since_s < DEAD_RECKON_S[v.autopilot] - 1e-9 else np.zeros(2)
    return g.p0 + g.v0 * dr, vel


def step(sim, v) -> None:
    """Before each step's references: once the position is given up, no horizontal position
    control (the hold point follows the vehicle).  The reactions are the flavours' own
    (``ardupilot.failsafe.ekf_check``, ``px4.gps_fallback``)."""
    if position_lost(sim, v) and v.armed and v.alt_m > 0.0:
        v.hold_xy = sim.position(v).copy()


def clear(v) -> None:
    """The loss is over for good (the flavour's estimator has recovered)."""
    v.gps_loss = None
    v.gps_fix_back = False


def copter_mode_refused(sim, v, ap_mode: int) -> bool:
    """ArduCopter's Copter::set_mode: a mode that needs a position, without one."""
    return ap_mode in COPTER_NEEDS_POSITION and position_lost(sim, v)
