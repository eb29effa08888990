"""Missions flown: PX4's Mission mode (AUTO.MISSION) and ArduCopter's AUTO, one executor.

The items are flown through the same position reference the OFFBOARD / GUIDED setpoints feed
the world (``flight.reference`` -> ``Commands.p_ref, v_ff, spray`` -> eqs 5-7), in sim time, so
lockstep and speed-up fly a mission as they fly setpoints.  What each autopilot does differently
is its flavour's ``MissionRules`` (``vehicle_sim.sitl.px4_mission``, ``vehicle_sim.sitl.
ardupilot.auto``): acceptance radius, which items get a MISSION_ITEM_REACHED, when DO items run,
what an RTL item and the end of the mission do.  DO items run in order when they become current
(both autopilots: PX4 when its turn comes, ArduPilot's AP_Mission as it passes them looking for
the next navigation item).

Items flown (the others a flavour stores are skipped with a STATUSTEXT, ours):

* NAV_TAKEOFF: climb where the vehicle is to the item's altitude (above home, or AMSL in the
  GLOBAL frames); done within ``alt_tol`` of it.
* NAV_WAYPOINT (and NAV_SPLINE_WAYPOINT, flown straight): fly to it; reached inside the rules'
  acceptance radius and altitude tolerance; then hold param1 seconds (both autopilots' hold
  time).  NAV_LOITER_TIME: the same with param1 the loiter time; NAV_LOITER_UNLIM never ends.
* NAV_LAND: fly to its position (0, 0: here), descend, done when landed (then the flavour's
  auto-disarm).  NAV_RETURN_TO_LAUNCH: the rules' (PX4: RTL mode; ArduCopter: RTL inside AUTO).
* DO_CHANGE_SPEED: param2 > 0 m/s caps the horizontal speed: the reference point moves towards
  the target at that speed (a trajectory, as the autopilots' position controllers follow one)
  instead of jumping there (eq 6 then flies at its own V0); -1 no change.
* DO_SET_ACTUATOR (PX4) / DO_SET_SERVO (ArduCopter): the sprayer, mapped as the commands are
  (``protocol.SPRAY_ACTUATOR_INDEX``, ``SPRAY_SERVO_CHANNEL``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vehicle_sim.sitl import mission_items as mi
from vehicle_sim.sitl import missions
from vehicle_sim.sitl.vehicle import (
    LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF,
)

__all__ = ["Run", "start", "reference", "landed_state", "reached", "do_item", "MIN_XY_ALT_M"]

MIN_XY_ALT_M = 1.0          # as flight.MIN_XY_ALT_M: below it a vehicle holds its position
_NAMES = {16: "WP", 17: "LoitUnlim", 19: "LoitTime", 20: "RTL", 21: "Land", 22: "Takeoff",
          82: "SplineWP", 178: "ChangeSpeed", 183: "SetServo", 187: "SetActuator"}


@dataclass
class Run:
    """A mission being flown: the item, its phase and the targets the reference follows."""
    seq: int
    started: bool = False            # the item at ``seq`` has begun
    xy: np.ndarray | None = None     # horizontal target (scenario frame)
    alt: float | None = None         # altitude target above home [m]
    kind: str = ""                   # "takeoff" | "goto" | "land" | "rtl" | "wait"
    hold_s: float = 0.0              # hold time after arriving (waypoint, loiter time)
    hold_until: float | None = None
    carrot: np.ndarray | None = None # the moving reference under DO_CHANGE_SPEED
    speed: float | None = None       # DO_CHANGE_SPEED [m/s]
    done: bool = False
    climb_first: float | None = None # PX4: a takeoff inserted before a non-takeoff first item


def start(sim, v, seq: int | None = None) -> None:
    """Start (or resume at ``seq``, default the current item) flying the mission."""
    s = v.mission
    seq = s.current if seq is None else seq
    s.current = seq
    speed = s.run.speed if s.run is not None else None
    s.run = Run(seq=seq, speed=speed)
    missions.send_current(sim, v)


def reached(sim, v, seq: int) -> None:
    v.mission.reached = seq
    v.send(v.mav.mission_item_reached_encode(seq))


def _say_start(v, item) -> None:
    """AP_Mission::start_command's "Mission: N Type" (PX4 says nothing; both say it here)."""
    v.statustext(6, f"Mission: {item.seq} {_NAMES.get(item.command, item.command)}")


def reference(sim, v, p: np.ndarray, dt: float):
    """(p_ref, v_ff, spray) of a vehicle in the mission mode."""
    zero = np.zeros(2)
    run = v.mission.run
    if run is None or not v.armed or not v.flavour.mission.may_fly(sim, v):
        v.hold_xy = p.copy()
        return p.copy(), zero, False
    _advance(sim, v, p)
    run = v.mission.run
    if run is None or run.done or run.xy is None:
        return v.hold_xy.copy(), zero, v.spray_on and v.in_air
    if run.kind == "rtl":
        return v.flavour.mission.rtl_reference(sim, v, p)
    if run.climb_first is not None or v.alt_m < MIN_XY_ALT_M and run.kind != "land":
        v.alt_target_m = max(v.alt_target_m, run.climb_first or 0.0, run.alt or 0.0)
        v.hold_xy = p.copy()
        return p.copy(), zero, False
    v.alt_target_m = run.alt
    return _towards(v, run, p, dt) + (v.spray_on,)


def _towards(v, run: Run, p: np.ndarray, dt: float):
    """The reference to the target: the target itself, or under DO_CHANGE_SPEED a point moving
    towards it at that speed, with its velocity as the feed-forward."""
    if run.speed is None or run.speed <= 0:
        return run.xy.copy(), np.zeros(2)
    if run.carrot is None:
        run.carrot = p.copy()
    d = run.xy - run.carrot
    dist = float(np.hypot(*d))
    step = run.speed * dt
    if dist <= step:
        run.carrot = run.xy.copy()
        return run.carrot.copy(), np.zeros(2)
    u = d / dist
    run.carrot = run.carrot + u * step
    return run.carrot.copy(), u * run.speed


def _advance(sim, v, p: np.ndarray) -> None:
    """Begin the current item, finish it when its condition holds, move on (DO items run at
    once); at most one pass over the mission per step."""
    s = v.mission
    for _ in range(len(s.items) + 1):
        run = s.run
        if run is None or run.done:
            return
        if run.seq >= len(s.items):
            run.done = True
            v.flavour.mission.finished(sim, v)
            return
        item = s.items[run.seq]
        if not mi.is_nav(item.command):
            do_item(sim, v, item)
            _next(sim, v, run)
            continue
        if not run.started:
            _begin(sim, v, run, item, p)
            if run.done or v.mission.run is not run:
                return                  # the item handed the vehicle to another mode
            if run.kind == "skip":
                _next(sim, v, run)
                continue
        if not _complete(sim, v, run, p):
            return
        if v.flavour.mission.reached_for(item):
            reached(sim, v, item.seq)
        _next(sim, v, run)


def _next(sim, v, run: Run) -> None:
    run.seq += 1
    run.started, run.kind, run.hold_until, run.carrot, run.climb_first = False, "", None, None, None
    s = v.mission
    if run.seq < len(s.items) and mi.is_nav(s.items[run.seq].command):
        s.current = run.seq
        missions.send_current(sim, v)


def do_item(sim, v, item) -> None:
    """A DO item: run it now; the rules say whether it gets a MISSION_ITEM_REACHED."""
    _say_start(v, item)
    if item.command == mi.DO_CHANGE_SPEED:
        if item[2] > 0:
            v.mission.run.speed = float(item[2])
            v.mission.run.carrot = None
        elif item[2] == -2:             # MAVLink: -2 = back to the default speed
            v.mission.run.speed = None
    elif item.command in (mi.DO_SET_ACTUATOR, mi.DO_SET_SERVO):
        v.flavour.mission.sprayer_item(sim, v, item)
    if v.flavour.mission.reached_for(item):
        reached(sim, v, item.seq)


def _begin(sim, v, run: Run, item, p: np.ndarray) -> None:
    run.started = True
    c = item.command
    _say_start(v, item)
    if c == mi.NAV_RETURN_TO_LAUNCH:
        run.kind = "rtl"
        run.xy = p.copy()
        v.flavour.mission.rtl_item(sim, v, run)
    elif c in (mi.NAV_TAKEOFF, mi.NAV_WAYPOINT, 82, mi.NAV_LOITER_TIME, mi.NAV_LOITER_UNLIM,
               mi.NAV_LAND):
        run.xy, run.alt = mi.target(sim, v, item)
        run.kind = {mi.NAV_TAKEOFF: "takeoff", mi.NAV_LAND: "land"}.get(c, "goto")
        if c == mi.NAV_TAKEOFF:
            run.xy = p.copy()
        elif c == mi.NAV_LAND:
            run.alt = v.alt_m
        run.hold_s = max(0.0, float(item[1])) if c in (16, 82, 19) and math.isfinite(item[1]) else 0.0
        if c != mi.NAV_TAKEOFF and v.landed_state == LANDED_ON_GROUND:
            run.climb_first = v.flavour.mission.takeoff_first(sim, v)
    else:
        run.kind = "skip"
        v.statustext(4, f"Mission: item {item.seq} (cmd {c}) not simulated, skipped")
    v.flavour.mission.began(sim, v, run)


def _complete(sim, v, run: Run, p: np.ndarray) -> bool:
    """Whether the item being flown is done (its hold time included)."""
    rules = v.flavour.mission
    item = v.mission.items[run.seq]
    if run.climb_first is not None:
        if v.alt_m < run.climb_first - rules.alt_tol(v):
            return False
        run.climb_first = None
    if run.kind == "takeoff":
        return v.alt_m >= run.alt - rules.alt_tol(v)
    if run.kind == "rtl":
        return rules.rtl_done(sim, v)
    dist = float(np.hypot(*(run.xy - p)))
    if run.kind == "land":
        if run.alt > 0.0 and rules.arrived(v, item, dist, 0.0):
            run.alt = 0.0               # over the landing point: descend
        return run.alt == 0.0 and v.landed_state == LANDED_ON_GROUND
    if run.hold_until is None:
        if not rules.arrived(v, item, dist, v.alt_m - run.alt):
            return False
        run.hold_until = math.inf if item.command == mi.NAV_LOITER_UNLIM else sim.t + run.hold_s
    return sim.t + 1e-9 >= run.hold_until


def landed_state(v) -> int:
    """EXTENDED_SYS_STATE's landed state in the mission mode (vertical axis, flight.py)."""
    run = v.mission.run
    if run is not None and (run.kind == "land" and run.alt == 0.0 or
                            run.kind == "rtl" and v.rtl_phase == 2):
        return LANDED_LANDING
    if v.landed_state in (LANDED_ON_GROUND, LANDED_TAKEOFF) and v.alt_m < v.alt_target_m - 0.5:
        return LANDED_TAKEOFF if v.alt_m > 0.05 else v.landed_state
    return LANDED_IN_AIR if v.alt_m > 0.3 else v.landed_state
