"""Tanks, refills, batteries, swaps and failsafes: one physics step of each vehicle's resources
(issue 14; the specs and docked states are ``vehicle_sim.world.resources``).

Compiled rules over ``step``'s records (``ResourceState`` per vehicle, ``ResourceParams`` from
``[water]`` / ``[battery]``), applied after the vehicles have moved and the fires have stepped, in
this order (``after_step``): ``drain``, ``docked_steps``, ``failsafe_levels``, ``docking``.  A
vehicle's rules read its own row only, so each rule loops over the vehicles (one call per rule,
not per vehicle); ``done`` marks a vehicle whose step has ended.
"""
from __future__ import annotations

import math

from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)
from vehicle_sim.world.power import powers_into
from vehicle_sim.world.resources import (ACTION_LAND, ACTION_NONE, ACTION_RTL, DOWN, FAILSAFE,
                                         FREE, REFILLING, SWAPPING)

__all__ = ["after_step", "inside"]


@njit(cache=True, inline="always")
def after_step(p, v, spray, sprayed, alive, RS, rp, dt, sources, bases, X):
    """Every rule for every vehicle alive, in order (module docstring).  ``spray``: the
    commanded sprayers, ``sprayed``: who sprayed this step; ``X``: the step's ``Scratch``
    (``st``, ``speed``, ``done``, ``mass``, ``power``: (n,) work arrays)."""
    docked, st, speed, done = RS.docked, X.st, X.speed, X.done
    for i in range(p.shape[0]):
        st[i] = docked[i]
        speed[i] = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        done[i] = not alive[i]
    drain(sprayed, st, speed, done, RS, rp, dt, X.mass, X.power)
    docked_steps(spray, st, speed, done, p, RS, rp, dt, sources)
    if rp.has_battery:
        failsafe_levels(done, p, RS, rp)
    docking(spray, st, speed, done, p, v, RS, rp, sources, bases)


@njit(cache=True, inline="always")
def drain(sprayed, st, speed, done, RS, rp, dt, mass, power):
    """The tank loses W_r dt while spraying; the battery P(|v|, airframe + water) dt while the
    motors run (not swapping, not down); an empty battery: DOWN.  Each vehicle's rows only, so
    the tanks first, then every vehicle's power at once (``powers_into``, vectorised), then the
    batteries."""
    water, battery, water_used, motors_on, docked = (RS.water, RS.battery, RS.water_used,
                                                     RS.motors_on, RS.docked)
    n = st.shape[0]
    if rp.has_water:
        for i in range(n):
            if sprayed[i] and not done[i]:
                water[i] -= rp.water_rate * dt
                water_used[i] += rp.water_rate * dt
                if water[i] < 0.0:
                    water[i] = 0.0
    if not rp.has_battery:
        return
    for i in range(n):
        mass[i] = rp.airframe_kg + (water[i] if rp.has_water else 0.0)
    powers_into(speed, mass, rp.disc_m2, rp.drag_m2, rp.efficiency, rp.avionics_w, rp.rho, power)
    for i in range(n):
        if not done[i] and st[i] != SWAPPING and st[i] != DOWN and motors_on[i]:
            battery[i] -= power[i] * dt
            if battery[i] <= 0.0:
                battery[i] = 0.0
                docked[i] = DOWN
                done[i] = True


@njit(cache=True, inline="always")
def _refilling(i, spray_cmd, speed, p, RS, rp, dt, sources):
    """A refill ends when the vehicle sprays, moves or leaves the source, or the tank is full."""
    s = RS.src[i]
    dx = p[i, 0] - sources.xy[s, 0]
    dy = p[i, 1] - sources.xy[s, 1]
    r = sources.radius[s]
    if spray_cmd or speed >= rp.hold_water_mps or dx * dx + dy * dy > r * r:
        RS.docked[i] = FREE                  # left before the tank was full
    else:
        RS.water[i] += RS.rate[i] * dt
        if RS.water[i] >= rp.tank_kg:
            RS.water[i] = rp.tank_kg
            RS.docked[i] = FREE
            RS.refills[i] += 1


@njit(cache=True, inline="always")
def _swapped(i, RS, rp):
    """A battery swap done: full battery, failsafe levels re-armed, swapped this visit."""
    RS.battery[i] = rp.capacity_j
    RS.fs_level[i] = 0
    RS.swaps[i] += 1
    RS.swapped[i] = True


@njit(cache=True, inline="always")
def docked_steps(spray, st, speed, done, p, RS, rp, dt, sources):
    """Refilling, swapping (the swap done: full battery, free), a failsafe landing counted
    down or an RTL home (then it lands); a vehicle down does nothing more."""
    dock_steps, docked, fs_action, home = RS.dock_steps, RS.docked, RS.fs_action, RS.home
    for i in range(st.shape[0]):
        if done[i]:
            continue
        if st[i] == REFILLING:
            _refilling(i, spray[i], speed[i], p, RS, rp, dt, sources)
        elif st[i] == SWAPPING:
            dock_steps[i] -= 1
            if dock_steps[i] <= 0:
                _swapped(i, RS, rp)
                docked[i] = FREE
            done[i] = True
        elif st[i] == FAILSAFE:
            if dock_steps[i] > 0:                    # landing
                dock_steps[i] -= 1
                if dock_steps[i] == 0:
                    docked[i] = DOWN
                    done[i] = True
            elif fs_action[i] == ACTION_RTL:
                dx = p[i, 0] - home[i, 0]
                dy = p[i, 1] - home[i, 1]
                if dx * dx + dy * dy <= rp.rtl_radius_m * rp.rtl_radius_m:   # home: land
                    dock_steps[i] = rp.land_steps
                    if dock_steps[i] == 0:               # no time to land: down at once
                        docked[i] = DOWN
                        done[i] = True
        if st[i] == DOWN:
            done[i] = True


@njit(cache=True, inline="always")
def _failsafe(i, code, RS, p):
    """A failsafe level's action ``code`` taking vehicle i: RTL does not override a landing."""
    if code == ACTION_NONE:
        return
    if RS.docked[i] != FAILSAFE:
        RS.failsafes[i] += 1
        RS.docked[i] = FAILSAFE
        RS.dock_steps[i] = -1
        RS.fs_action[i] = ACTION_NONE
    if code == ACTION_RTL and RS.fs_action[i] == ACTION_NONE:
        RS.fs_action[i] = ACTION_RTL
    elif code == ACTION_LAND and RS.fs_action[i] != ACTION_LAND:
        RS.fs_action[i] = ACTION_LAND
        RS.hold[i, 0] = p[i, 0]
        RS.hold[i, 1] = p[i, 1]


@njit(cache=True, inline="always")
def failsafe_levels(done, p, RS, rp):
    """The state of charge below critical_frac / low_frac: that level's action, once per level
    and battery; a failsafe landing starts (altitude / land speed)."""
    battery, fs_level, docked, fs_action, dock_steps = (RS.battery, RS.fs_level, RS.docked,
                                                        RS.fs_action, RS.dock_steps)
    for i in range(done.shape[0]):
        if done[i]:
            continue
        frac = battery[i] / rp.capacity_j
        if fs_level[i] < 2 and frac < rp.critical_frac:
            fs_level[i] = 2
            _failsafe(i, rp.critical_action, RS, p)
        elif fs_level[i] < 1 and frac < rp.low_frac:
            fs_level[i] = 1
            _failsafe(i, rp.low_action, RS, p)
        if docked[i] == FAILSAFE and fs_action[i] == ACTION_LAND and dock_steps[i] < 0:
            dock_steps[i] = rp.land_steps
            if dock_steps[i] == 0:
                docked[i] = DOWN


@njit(cache=True, inline="always")
def inside(x, y, xy, r):
    """The first site whose radius holds (x, y), or -1."""
    for s in range(xy.shape[0]):
        dx = x - xy[s, 0]
        dy = y - xy[s, 1]
        if dx * dx + dy * dy <= r[s] * r[s]:
            return s
    return -1


@njit(cache=True, inline="always")
def docking(spray, st, speed, done, p, v, RS, rp, sources, bases):
    """One swap per visit (a vehicle swapped is swapped again only once it has left every
    base's radius: a fresh battery drains at once while it hovers there); then a free vehicle
    holding inside a base's radius with a battery not full is swapped, inside a source's with
    a tank not full (not spraying) starts a refill."""
    swapped, docked, battery, water = RS.swapped, RS.docked, RS.battery, RS.water
    base_xy, base_r, base_steps = bases.xy, bases.radius, bases.steps
    src_xy, src_r = sources.xy, sources.radius
    for i in range(st.shape[0]):
        if done[i]:
            continue
        if swapped[i] and inside(p[i, 0], p[i, 1], base_xy, base_r) < 0:
            swapped[i] = False
        if st[i] != FREE or docked[i] != FREE or spray[i]:
            continue
        b = inside(p[i, 0], p[i, 1], base_xy, base_r)
        if rp.has_battery and not swapped[i] and speed[i] < rp.hold_battery_mps and \
                battery[i] < rp.capacity_j and b >= 0:
            v[i, 0] = 0.0
            v[i, 1] = 0.0
            if base_steps[b] <= 0:
                _swapped(i, RS, rp)
            else:
                docked[i] = SWAPPING
                RS.dock_steps[i] = base_steps[b]
            continue
        s = inside(p[i, 0], p[i, 1], src_xy, src_r)
        if rp.has_water and speed[i] < rp.hold_water_mps and water[i] < rp.tank_kg and s >= 0:
            docked[i] = REFILLING                # at the source's rate, or to full in its time
            RS.src[i] = s
            rate = sources.rate[s]
            RS.rate[i] = rate if rate == rate else (rp.tank_kg - water[i]) / sources.time[s]
