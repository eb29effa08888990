"""Compiled inner loop of the world (numba).

The same physics as the NumPy reference path of ``World`` (``ellipse.nearest_on_ellipse``,
``kinematics``, ``world.spray_coverage``, ``fire.FireField.step``), written as scalar loops so one
planner period of sub-steps costs microseconds instead of milliseconds.  tests/test_kernels.py
checks the two paths agree.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)
from vehicle_sim.world.ellipse import BISECTIONS, FLAT_RATIO, NORMAL_MIN, S_MAX

TWO_PI = 2.0 * math.pi
SQRT_HALF = math.sqrt(0.5)


@njit(cache=True, fastmath=False)
def _norm(x, y, x2y2):
    """|(x, y)| given x2y2 = x*x + y*y: its square root where x2y2 is a normal finite double
    (every point of a mission: the same operations as before), else hypot, which neither
    underflows near the centre nor overflows far away (``ellipse._norm``)."""
    if NORMAL_MIN <= x2y2 < math.inf:
        return math.sqrt(x2y2)
    return math.hypot(x, y)


@njit(cache=True, fastmath=False)
def _unit_nearest(px, py, a, b):
    """The 4 evolute iterations of ``ellipse.nearest_on_ellipse`` for a query (px, py) >= 0:
    (cos t, sin t) of the nearest point's parametric angle, in the first quadrant; flatter than
    ``FLAT_RATIO``: ``_flat_nearest``."""
    if a > FLAT_RATIO * b or b > FLAT_RATIO * a:
        return _flat_nearest(px, py, a, b)
    tx = SQRT_HALF
    ty = SQRT_HALF
    a2_b2 = a * a - b * b
    ia = 1.0 / a                     # divisions hoisted out of the loop (the loop is latency bound)
    ib = 1.0 / b
    ca = a2_b2 * ia
    cb = a2_b2 * ib
    for _ in range(4):
        x = a * tx
        y = b * ty
        ex = ca * (tx * tx * tx)
        ey = -cb * (ty * ty * ty)
        rx = x - ex
        ry = y - ey
        qx = px - ex
        qy = py - ey
        r = _norm(rx, ry, rx * rx + ry * ry)
        q = _norm(qx, qy, qx * qx + qy * qy)
        if q <= 0.0:
            q = 1e-12
        s = min(r / q, S_MAX)
        tx = min(max((qx * s + ex) * ia, 0.0), 1.0)
        ty = min(max((qy * s + ey) * ib, 0.0), 1.0)
        n = _norm(tx, ty, tx * tx + ty * ty)
        if n == 0.0:                 # query at the centre: pick the nearer co-vertex
            tx, ty = (1.0, 0.0) if a < b else (0.0, 1.0)
        else:
            inv = 1.0 / n
            tx *= inv
            ty *= inv
    return tx, ty


@njit(cache=True, fastmath=False)
def _flat_nearest(px, py, a, b):
    """``ellipse._flat_nearest``, scalar: (cos t, sin t) of the nearest point of a very flat
    ellipse by bisection on the Lagrange multiplier (Eberly 2013)."""
    swap = a < b
    if swap:                          # the major axis along the first coordinate
        a, b, px, py = b, a, py, px
    if py > 0.0 and px > 0.0:
        z0 = px / a
        z1 = py / b
        r0 = (a / b) * (a / b)
        n0 = r0 * z0
        r1 = r0 - 1.0
        g = z0 * z0 + z1 * z1 - 1.0
        lo = z1
        hi = math.hypot(n0, z1) if g > 0.0 else 1.0
        s = 0.5 * (lo + hi)
        if not hi < math.inf:         # so far that r0 z0 overflows: the normal's limit
            m = max(px, py)
            return _flat_unit(a * (px / m), b * (py / m), swap)
        for _ in range(BISECTIONS):
            s = 0.5 * (lo + hi)
            if s == lo or s == hi:
                break
            f0 = n0 / (s + r1)
            f1 = z1 / s
            f = f0 * f0 + f1 * f1 - 1.0
            if f > 0.0:
                lo = s
            elif f < 0.0:
                hi = s
            else:
                break
        u = n0 / (s + r1)             # x / a and y / b of the nearest point
        v = z1 / s
    elif py > 0.0:                    # on the minor axis: the co-vertex
        u, v = 0.0, 1.0
    else:                             # on the major axis: inside the evolute's cusp, or the vertex
        u = min(a * px / (a * a - b * b), 1.0)
        v = math.sqrt(max(1.0 - u * u, 0.0))
    return _flat_unit(u, v, swap)


@njit(cache=True, fastmath=False)
def _flat_unit(u, v, swap):
    n = math.hypot(u, v)
    u /= n
    v /= n
    return (v, u) if swap else (u, v)


@njit(cache=True, fastmath=False)
def nearest_point(dx, dy, a, b):
    """Scalar twin of ``ellipse.nearest_on_ellipse``: the nearest point and its angle."""
    tx, ty = _unit_nearest(abs(dx), abs(dy), a, b)
    sx = -1.0 if dx < 0 else 1.0
    sy = -1.0 if dy < 0 else 1.0
    qx = sx * a * tx
    qy = sy * b * ty
    t = math.atan2(sy * ty, sx * tx) % TWO_PI
    return qx, qy, t


@njit(cache=True)
def signed_distance(dx, dy, a, b):
    qx, qy, t = nearest_point(dx, dy, a, b)
    ex = dx - qx
    ey = dy - qy
    d = math.sqrt(ex * ex + ey * ey)
    if (dx / a) ** 2 + (dy / b) ** 2 < 1.0:
        d = -d
    return d, t


@njit(cache=True)
def front_distance(dx, dy, a, b):
    """``signed_distance`` without the angle (the atan2 is a tenth of a mission's cost)."""
    tx, ty = _unit_nearest(abs(dx), abs(dy), a, b)
    sx = -1.0 if dx < 0 else 1.0
    sy = -1.0 if dy < 0 else 1.0
    ex = dx - sx * a * tx
    ey = dy - sy * b * ty
    d = math.sqrt(ex * ex + ey * ey)
    if (dx / a) ** 2 + (dy / b) ** 2 < 1.0:
        d = -d
    return d


@njit(cache=True)
def front_distances(p, centres, a, b, burning):
    """(n, n_f) signed distances to each burning front (inf for fires that are out)."""
    n = p.shape[0]
    nf = centres.shape[0]
    out = np.full((n, nf), np.inf)
    for j in range(nf):
        if not burning[j]:
            continue
        for k in range(n):
            out[k, j] = front_distance(p[k, 0] - centres[j, 0], p[k, 1] - centres[j, 1], a[j], b[j])
    return out


@njit(cache=True)
def perimeter(a, b):
    s = a + b
    if s <= 0.0:
        return 0.0
    h = ((a - b) / s) ** 2
    return math.pi * s * (1.0 + 3.0 * h / (10.0 + math.sqrt(4.0 - 3.0 * h)))


@njit(cache=True)
def coverage(angles, count, perim, swath):
    """Scalar twin of ``world.spray_coverage`` for ``angles[:count]``."""
    if count == 0:
        return 0.0
    if count == 1:
        return min(swath, perim)
    s = np.sort(angles[:count] % TWO_PI) * (perim / TWO_PI)
    total = 0.0
    for i in range(count):
        nxt = s[i + 1] if i + 1 < count else s[0] + perim
        total += min(nxt - s[i], swath)
    return total


@njit(cache=True)
def _move(p, v, i, prx, pry, vfx, vfy, moving, dt, V0, tau, decay, gain, v_max):
    """Eqs 5-7 for vehicle i over one step (exact ZOH, |v_r| clipped to v_max); a vehicle not
    ``moving`` (lost) has v_r = 0.  ``advance``'s vehicle step, operation for operation (kept
    inline there: the paper path's loop is measured slower through the call)."""
    if moving:
        ex = prx - p[i, 0]
        ey = pry - p[i, 1]
        s = V0 / (tau + math.hypot(ex, ey))
        vrx = s * ex + vfx
        vry = s * ey + vfy
        sp = math.sqrt(vrx * vrx + vry * vry)
        if sp > v_max:                    # airframe limit (kinematics.reference_velocity)
            f = v_max / sp
            vrx *= f
            vry *= f
    else:
        vrx = 0.0
        vry = 0.0
    dvx = v[i, 0] - vrx
    dvy = v[i, 1] - vry
    p[i, 0] += vrx * dt + dvx * gain
    p[i, 1] += vry * dt + dvy * gain
    v[i, 0] = vrx + dvx * decay
    v[i, 1] = vry + dvy * decay


@njit(cache=True)
def _fires_step(p, spray, alive, centres, a, b, burning, peak, out_time, k, dt, R, r_q, swath,
                spray_range, spread_under_spray, angles, nearest_j, nearest_t):
    """One step of every fire: spread (eq 2) and the quench of the sprayers on its front;
    ``advance``'s fire step, operation for operation (tests/test_resources.py checks them equal)."""
    n = p.shape[0]
    nf = centres.shape[0]
    # which front each sprayer is on
    any_spray = False
    for i in range(n):
        nearest_j[i] = -1
        if not (spray[i] and alive[i]):
            continue
        best = spray_range
        for j in range(nf):
            if not burning[j]:
                continue
            dx = p[i, 0] - centres[j, 0]
            dy = p[i, 1] - centres[j, 1]
            # The front lies between the circles of radius b and a about the centre: beyond
            # them by more than the spray range (plus 1 m of rounding margin) |d| cannot be
            # within range, so the nearest-point iteration is skipped (same result, exactly).
            r2 = dx * dx + dy * dy
            outer = max(a[j], b[j]) + spray_range + 1.0
            inner = min(a[j], b[j]) - spray_range - 1.0
            if r2 > outer * outer or (inner > 0.0 and r2 < inner * inner):
                continue
            d, t = signed_distance(dx, dy, a[j], b[j])
            if abs(d) <= best:
                best = abs(d)
                nearest_j[i] = j
                nearest_t[i] = t
                any_spray = True
    for j in range(nf):
        if not burning[j]:
            continue
        q = 0.0
        if any_spray:
            c = 0
            for i in range(n):
                if nearest_j[i] == j:
                    angles[c] = nearest_t[i]
                    c += 1
            if c:
                q = r_q * coverage(angles, c, perimeter(a[j], b[j]), swath) / swath
        grow = 1.0 if (spread_under_spray or not q > 0.0) else 0.0
        a_g = a[j] + grow * (R * dt)
        b_g = b[j] + grow * (R * dt)
        area_g = math.pi * a_g * b_g
        new_area = area_g - q * dt
        if new_area <= 0.0:
            a[j] = 0.0
            b[j] = 0.0
            burning[j] = False
            out_time[j] = k * dt
        else:
            scale = math.sqrt(new_area / area_g)
            a[j] = a_g * scale
            b[j] = b_g * scale
            if new_area > peak[j]:
                peak[j] = new_area


@njit(cache=True)
def advance(p, v, p_ref, v_ff, spray, alive, centres, a, b, burning, peak, out_time,
            k0, substeps, dt, V0, tau, lam, R, r_q, swath, spray_range, v_max, spread_under_spray):
    """Integrate ``substeps`` physics steps in place; returns the new step count.

    Per step: eqs 5-7 for every vehicle (exact ZOH, |v_r| clipped to v_max), then each fire spreads (eq 2) and loses
    ``r_q * coverage / swath`` of area to the sprayers within ``spray_range`` of its front.  Without
    ``spread_under_spray`` (the "paper" quench model, ``fire.FireField``) a sprayed fire does not
    spread.
    """
    n = p.shape[0]
    nf = centres.shape[0]
    decay = math.exp(-lam * dt)
    gain = (1.0 - decay) / lam
    angles = np.empty(n)
    nearest_j = np.empty(n, dtype=np.int64)
    nearest_t = np.empty(n)
    k = k0
    for _ in range(substeps):
        for i in range(n):
            if alive[i]:
                ex = p_ref[i, 0] - p[i, 0]
                ey = p_ref[i, 1] - p[i, 1]
                s = V0 / (tau + math.hypot(ex, ey))
                vrx = s * ex + v_ff[i, 0]
                vry = s * ey + v_ff[i, 1]
                sp = math.sqrt(vrx * vrx + vry * vry)
                if sp > v_max:                    # airframe limit (kinematics.reference_velocity)
                    f = v_max / sp
                    vrx *= f
                    vry *= f
            else:
                vrx = 0.0
                vry = 0.0
            dvx = v[i, 0] - vrx
            dvy = v[i, 1] - vry
            p[i, 0] += vrx * dt + dvx * gain
            p[i, 1] += vry * dt + dvy * gain
            v[i, 0] = vrx + dvx * decay
            v[i, 1] = vry + dvy * decay
        k += 1
        # which front each sprayer is on
        any_spray = False
        for i in range(n):
            nearest_j[i] = -1
            if not (spray[i] and alive[i]):
                continue
            best = spray_range
            for j in range(nf):
                if not burning[j]:
                    continue
                dx = p[i, 0] - centres[j, 0]
                dy = p[i, 1] - centres[j, 1]
                # The front lies between the circles of radius b and a about the centre: beyond
                # them by more than the spray range (plus 1 m of rounding margin) |d| cannot be
                # within range, so the nearest-point iteration is skipped (same result, exactly).
                r2 = dx * dx + dy * dy
                outer = max(a[j], b[j]) + spray_range + 1.0
                inner = min(a[j], b[j]) - spray_range - 1.0
                if r2 > outer * outer or (inner > 0.0 and r2 < inner * inner):
                    continue
                d, t = signed_distance(dx, dy, a[j], b[j])
                if abs(d) <= best:
                    best = abs(d)
                    nearest_j[i] = j
                    nearest_t[i] = t
                    any_spray = True
        for j in range(nf):
            if not burning[j]:
                continue
            q = 0.0
            if any_spray:
                c = 0
                for i in range(n):
                    if nearest_j[i] == j:
                        angles[c] = nearest_t[i]
                        c += 1
                if c:
                    q = r_q * coverage(angles, c, perimeter(a[j], b[j]), swath) / swath
            grow = 1.0 if (spread_under_spray or not q > 0.0) else 0.0
            a_g = a[j] + grow * (R * dt)
            b_g = b[j] + grow * (R * dt)
            area_g = math.pi * a_g * b_g
            new_area = area_g - q * dt
            if new_area <= 0.0:
                a[j] = 0.0
                b[j] = 0.0
                burning[j] = False
                out_time[j] = k * dt
            else:
                scale = math.sqrt(new_area / area_g)
                a[j] = a_g * scale
                b[j] = b_g * scale
                if new_area > peak[j]:
                    peak[j] = new_area
    return k


# -- resources (issue 14): tanks, sources, batteries, bases, failsafes ---------------------------
# docked states and failsafe actions (vehicle_sim.world.resources)
FREE, REFILLING, SWAPPING, FAILSAFE, DOWN = 0, 1, 2, 3, 4
ACTION_NONE, ACTION_RTL, ACTION_LAND = 0, 1, 2
G = 9.80665
NEWTON_STEPS = 6
# resource parameter vector (World._resource_params)
(R_WR, R_TANK, R_HOLD_W, R_HAS_WATER, R_CAP_J, R_MASS0, R_DISC, R_DRAG, R_ETA, R_AVIONICS, R_RHO,
 R_HOLD_B, R_LOW, R_LOW_ACT, R_CRIT, R_CRIT_ACT, R_LAND_STEPS, R_RTL_RADIUS, R_HAS_BATTERY) = range(19)
N_RESOURCE_PARAMS = 19


class ResourceState(NamedTuple):
    """Per vehicle (World's arrays, stepped in place; the kernels read them by name: a record's
    fields cost nothing, unpacking 16 arrays per vehicle and step cost more than the rules)."""
    water: np.ndarray           # kg in the tank
    battery: np.ndarray         # J
    docked: np.ndarray          # FREE ... DOWN
    dock_steps: np.ndarray      # steps left of a swap / a landing
    rate: np.ndarray            # refill rate, kg/s
    src: np.ndarray             # the source refilling it
    fs_level: np.ndarray        # highest failsafe level reached
    fs_action: np.ndarray       # ACTION_* while FAILSAFE
    home: np.ndarray            # (n, 2) where an RTL returns
    hold: np.ndarray            # (n, 2) where a failsafe landing holds
    refills: np.ndarray
    swaps: np.ndarray
    failsafes: np.ndarray
    water_used: np.ndarray      # kg sprayed
    swapped: np.ndarray         # swapped this visit of a base
    motors_on: np.ndarray


@njit(cache=True)
def power_w(V, m, disc, drag, eta, avionics, rho):
    """Scalar twin of ``power.power_w`` (the same operations in the same order)."""
    W = m * G
    D = 0.5 * rho * drag * V * V
    T = math.sqrt(W * W + D * D)
    sin_a = D / T
    cos_a = W / T
    u = V * cos_a
    w = V * sin_a
    vh2 = T / (2.0 * rho * disc)
    vi = math.sqrt(vh2)
    for _ in range(NEWTON_STEPS):
        s = w + vi
        g = math.sqrt(u * u + s * s)
        f = vi * g - vh2
        df = g + vi * s / g
        vi = vi - f / df
    return T * (w + vi) / eta + avionics


@njit(cache=True)
def _failsafe(i, code, RS, p):
    """A failsafe level's action ``code`` taking vehicle i (World._failsafe): RTL does not
    override a landing."""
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


# World._resources_after_step, rule by rule for every vehicle (a vehicle's rules depend on its
# own row only, so rule-major order is the reference's vehicle-major order).  ``st``: the docked
# state at the start of the step; ``done``: the reference returned for that vehicle.  Loops over
# the vehicles inside each rule: a numba call per vehicle costs more than the rule.

@njit(cache=True)
def _drain(sprayed, st, speed, done, water, water_used, battery, docked, motors_on, RP, dt):
    """The tank loses W_r dt while spraying; the battery P(|v|, airframe + water) dt while the
    motors run (not swapping, not down); an empty battery: DOWN."""
    has_water = RP[R_HAS_WATER] != 0.0
    has_battery = RP[R_HAS_BATTERY] != 0.0
    for i in range(st.shape[0]):
        if done[i]:
            continue
        if sprayed[i] and has_water:
            water[i] -= RP[R_WR] * dt
            water_used[i] += RP[R_WR] * dt
            if water[i] < 0.0:
                water[i] = 0.0
        if has_battery and st[i] != SWAPPING and st[i] != DOWN and motors_on[i]:
            m = RP[R_MASS0] + (water[i] if has_water else 0.0)
            battery[i] -= power_w(speed[i], m, RP[R_DISC], RP[R_DRAG], RP[R_ETA],
                                  RP[R_AVIONICS], RP[R_RHO]) * dt
            if battery[i] <= 0.0:
                battery[i] = 0.0
                docked[i] = DOWN
                done[i] = True


@njit(cache=True)
def _refilling(i, spray_cmd, speed, p, RS, RP, dt, src_xy, src_r):
    """A refill ends when the vehicle sprays, moves or leaves the source, or the tank is full."""
    s = RS.src[i]
    dx = p[i, 0] - src_xy[s, 0]
    dy = p[i, 1] - src_xy[s, 1]
    if spray_cmd or speed >= RP[R_HOLD_W] or dx * dx + dy * dy > src_r[s] * src_r[s]:
        RS.docked[i] = FREE                  # left before the tank was full
    else:
        RS.water[i] += RS.rate[i] * dt
        if RS.water[i] >= RP[R_TANK]:
            RS.water[i] = RP[R_TANK]
            RS.docked[i] = FREE
            RS.refills[i] += 1


@njit(cache=True)
def _docked_steps(spray, st, speed, done, p, RS, RP, dt, src_xy, src_r):
    """Refilling, swapping (the swap done: full battery, free), a failsafe landing counted
    down or an RTL home (then it lands); a vehicle down does nothing more."""
    for i in range(st.shape[0]):
        if done[i]:
            continue
        if st[i] == REFILLING:
            _refilling(i, spray[i], speed[i], p, RS, RP, dt, src_xy, src_r)
        elif st[i] == SWAPPING:
            RS.dock_steps[i] -= 1
            if RS.dock_steps[i] <= 0:
                RS.battery[i] = RP[R_CAP_J]
                RS.fs_level[i] = 0
                RS.docked[i] = FREE
                RS.swaps[i] += 1
                RS.swapped[i] = True
            done[i] = True
        elif st[i] == FAILSAFE:
            if RS.dock_steps[i] > 0:                 # landing
                RS.dock_steps[i] -= 1
                if RS.dock_steps[i] == 0:
                    RS.docked[i] = DOWN
                    done[i] = True
            elif RS.fs_action[i] == ACTION_RTL:
                dx = p[i, 0] - RS.home[i, 0]
                dy = p[i, 1] - RS.home[i, 1]
                if dx * dx + dy * dy <= RP[R_RTL_RADIUS] * RP[R_RTL_RADIUS]:
                    RS.dock_steps[i] = int(RP[R_LAND_STEPS])     # home: land
                    if RS.dock_steps[i] == 0:
                        RS.docked[i] = DOWN
                        done[i] = True
        if st[i] == DOWN:
            done[i] = True


@njit(cache=True)
def _failsafe_levels(done, p, RS, RP):
    """The state of charge below critical_frac / low_frac: that level's action, once per level
    and battery; a failsafe landing starts (altitude / land speed)."""
    for i in range(done.shape[0]):
        if done[i]:
            continue
        frac = RS.battery[i] / RP[R_CAP_J]
        if RS.fs_level[i] < 2 and frac < RP[R_CRIT]:
            RS.fs_level[i] = 2
            _failsafe(i, int(RP[R_CRIT_ACT]), RS, p)
        elif RS.fs_level[i] < 1 and frac < RP[R_LOW]:
            RS.fs_level[i] = 1
            _failsafe(i, int(RP[R_LOW_ACT]), RS, p)
        if RS.docked[i] == FAILSAFE and RS.fs_action[i] == ACTION_LAND and RS.dock_steps[i] < 0:
            RS.dock_steps[i] = int(RP[R_LAND_STEPS])
            if RS.dock_steps[i] == 0:
                RS.docked[i] = DOWN


@njit(cache=True)
def _inside(x, y, xy, r):
    """The first site whose radius holds (x, y), or -1."""
    for s in range(xy.shape[0]):
        dx = x - xy[s, 0]
        dy = y - xy[s, 1]
        if dx * dx + dy * dy <= r[s] * r[s]:
            return s
    return -1


@njit(cache=True)
def _docking(spray, st, speed, done, p, v, RS, RP, src_xy, src_r, src_rate, src_time, base_xy,
             base_r, base_steps):
    """One swap per visit (a vehicle swapped is swapped again only once it has left every
    base's radius: a fresh battery drains at once while it hovers there); then a free vehicle
    holding inside a base's radius with a battery not full is swapped, inside a source's with
    a tank not full (not spraying) starts a refill, at the source's rate or from its level to
    full in the source's refill time."""
    has_water = RP[R_HAS_WATER] != 0.0
    has_battery = RP[R_HAS_BATTERY] != 0.0
    for i in range(st.shape[0]):
        if done[i]:
            continue
        if RS.swapped[i] and _inside(p[i, 0], p[i, 1], base_xy, base_r) < 0:
            RS.swapped[i] = False
        if st[i] != FREE or RS.docked[i] != FREE or spray[i]:
            continue
        b = _inside(p[i, 0], p[i, 1], base_xy, base_r)
        if has_battery and not RS.swapped[i] and speed[i] < RP[R_HOLD_B] and \
                RS.battery[i] < RP[R_CAP_J] and b >= 0:
            v[i, 0] = 0.0
            v[i, 1] = 0.0
            if base_steps[b] <= 0:
                RS.battery[i] = RP[R_CAP_J]
                RS.fs_level[i] = 0
                RS.swaps[i] += 1
                RS.swapped[i] = True
            else:
                RS.docked[i] = SWAPPING
                RS.dock_steps[i] = base_steps[b]
            continue
        s = _inside(p[i, 0], p[i, 1], src_xy, src_r)
        if has_water and speed[i] < RP[R_HOLD_W] and RS.water[i] < RP[R_TANK] and s >= 0:
            RS.docked[i] = REFILLING
            RS.src[i] = s
            if src_rate[s] == src_rate[s]:            # not NaN: a rate
                RS.rate[i] = src_rate[s]
            else:                                     # a fixed time from any level to full
                RS.rate[i] = (RP[R_TANK] - RS.water[i]) / src_time[s]


@njit(cache=True)
def _resource_vehicles(p, v, p_ref, v_ff, spray, alive, RS, dt, V0, tau, decay, gain, v_max,
                       sprayed):
    """One step of every vehicle under its resource state (``advance_resources``): swapping or
    down it does not move; taken by the failsafe it flies home (RTL) or holds (land), no
    feed-forward; else the planner's setpoints.  ``_move``'s operations, inline (a call per
    vehicle costs more than the step)."""
    water, docked, fs_action, home, hold = RS.water, RS.docked, RS.fs_action, RS.home, RS.hold
    for i in range(p.shape[0]):
        st = docked[i]
        sprayed[i] = spray[i] and alive[i] and st == FREE and water[i] > 0.0
        if alive[i] and (st == SWAPPING or st == DOWN):
            v[i, 0] = 0.0
            v[i, 1] = 0.0
            continue
        if alive[i] and st == FAILSAFE:
            target = home if fs_action[i] == ACTION_RTL else hold
            prx, pry, vfx, vfy = target[i, 0], target[i, 1], 0.0, 0.0
        else:
            prx, pry, vfx, vfy = p_ref[i, 0], p_ref[i, 1], v_ff[i, 0], v_ff[i, 1]
        vrx = 0.0
        vry = 0.0
        if alive[i]:
            ex = prx - p[i, 0]
            ey = pry - p[i, 1]
            sc = V0 / (tau + math.hypot(ex, ey))
            vrx = sc * ex + vfx
            vry = sc * ey + vfy
            sp = math.sqrt(vrx * vrx + vry * vry)
            if sp > v_max:                    # airframe limit (kinematics.reference_velocity)
                f = v_max / sp
                vrx *= f
                vry *= f
        dvx = v[i, 0] - vrx
        dvy = v[i, 1] - vry
        p[i, 0] += vrx * dt + dvx * gain
        p[i, 1] += vry * dt + dvy * gain
        v[i, 0] = vrx + dvx * decay
        v[i, 1] = vry + dvy * decay


@njit(cache=True)
def _resource_updates(p, v, spray, sprayed, alive, RS, RP, dt, src_xy, src_r, src_rate,
                      src_time, base_xy, base_r, base_steps, st, speed, done):
    """World._resources_after_step for every vehicle alive: tank, battery, docked states,
    failsafe (the rules above, in the reference's order).  ``st``, ``speed``, ``done``: (n,)
    scratch arrays."""
    for i in range(p.shape[0]):
        st[i] = RS.docked[i]
        speed[i] = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        done[i] = not alive[i]
    _drain(sprayed, st, speed, done, RS.water, RS.water_used, RS.battery, RS.docked,
           RS.motors_on, RP, dt)
    _docked_steps(spray, st, speed, done, p, RS, RP, dt, src_xy, src_r)
    if RP[R_HAS_BATTERY] != 0.0:
        _failsafe_levels(done, p, RS, RP)
    _docking(spray, st, speed, done, p, v, RS, RP, src_xy, src_r, src_rate, src_time, base_xy,
             base_r, base_steps)


@njit(cache=True)
def advance_resources(p, v, p_ref, v_ff, spray, alive, centres, a, b, burning, peak, out_time,
                      k0, substeps, dt, V0, tau, lam, R, r_q, swath, spray_range, v_max,
                      spread_under_spray, RS, RP, src_xy, src_r, src_rate, src_time, base_xy,
                      base_r, base_steps, sprayed):
    """``advance`` with tanks, batteries and the autopilot's failsafe (World, resources on).

    Per step, before moving: a vehicle swapping its battery or down does not move (v = 0); one
    taken by the failsafe flies to its home (RTL) or holds where the failsafe took it (land),
    spray off; the others fly the planner's setpoints, and spray only when free with water in the
    tank.  Then eqs 5-7, the fires, and per vehicle ``_resources_after_step``.  ``sprayed``
    (n,) receives who sprayed in the last step."""
    n = p.shape[0]
    decay = math.exp(-lam * dt)
    gain = (1.0 - decay) / lam
    angles = np.empty(n)
    nearest_j = np.empty(n, dtype=np.int64)
    nearest_t = np.empty(n)
    st = np.empty(n, dtype=np.int8)
    speed = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    k = k0
    for _ in range(substeps):
        _resource_vehicles(p, v, p_ref, v_ff, spray, alive, RS, dt, V0, tau, decay, gain, v_max,
                           sprayed)
        k += 1
        _fires_step(p, sprayed, alive, centres, a, b, burning, peak, out_time, k, dt, R, r_q,
                    swath, spray_range, spread_under_spray, angles, nearest_j, nearest_t)
        _resource_updates(p, v, spray, sprayed, alive, RS, RP, dt, src_xy, src_r, src_rate,
                          src_time, base_xy, base_r, base_steps, st, speed, done)
    return k


@njit(cache=True)
def _fires_step_wind(p, spray, alive, centres, a, b, theta, burning, peak, out_time, k, dt,
                     a_rate, b_rate, c_rate, phi, r_q, swath, spray_range, spread_under_spray,
                     angles, nearest_j, nearest_t):
    """One physics step of the wind-driven fires (``advance_wind``, ``advance_resources_wind``):
    the sprayers' nearest fronts in each fire's own frame, growth along phi, then the quench."""
    n = p.shape[0]
    nf = centres.shape[0]
    cphi = math.cos(phi)
    sphi = math.sin(phi)
    any_spray = False
    for i in range(n):
        nearest_j[i] = -1
        if not (spray[i] and alive[i]):
            continue
        best = spray_range
        for j in range(nf):
            if not burning[j]:
                continue
            dx = p[i, 0] - centres[j, 0]
            dy = p[i, 1] - centres[j, 1]
            r2 = dx * dx + dy * dy
            outer = max(a[j], b[j]) + spray_range + 1.0
            inner = min(a[j], b[j]) - spray_range - 1.0
            if r2 > outer * outer or (inner > 0.0 and r2 < inner * inner):
                continue
            u, w = to_fire_frame(dx, dy, theta[j])
            d, t = signed_distance(u, w, a[j], b[j])
            if abs(d) <= best:
                best = abs(d)
                nearest_j[i] = j
                nearest_t[i] = t
                any_spray = True
    for j in range(nf):
        if not burning[j]:
            continue
        q = 0.0
        if any_spray:
            c = 0
            for i in range(n):
                if nearest_j[i] == j:
                    angles[c] = nearest_t[i]
                    c += 1
            if c:
                q = r_q * coverage(angles, c, perimeter(a[j], b[j]), swath) / swath
        if spread_under_spray or not q > 0.0:
            a_g, b_g, th = grow_rotated(a[j], b[j], theta[j], a_rate * dt, b_rate * dt, phi)
            centres[j, 0] += c_rate * dt * cphi
            centres[j, 1] += c_rate * dt * sphi
            theta[j] = th
        else:
            a_g = a[j]
            b_g = b[j]
        area_g = math.pi * a_g * b_g
        new_area = area_g - q * dt
        if new_area <= 0.0:
            a[j] = 0.0
            b[j] = 0.0
            burning[j] = False
            out_time[j] = k * dt
        else:
            scale = math.sqrt(new_area / area_g)
            a[j] = a_g * scale
            b[j] = b_g * scale
            area = math.pi * a[j] * b[j]
            if area > peak[j]:
                peak[j] = area


@njit(cache=True)
def advance_resources_wind(p, v, p_ref, v_ff, spray, alive, centres, a, b, theta, burning, peak,
                           out_time, k0, substeps, dt, V0, tau, lam, a_rate, b_rate, c_rate, phi,
                           r_q, swath, spray_range, v_max, spread_under_spray, RS, RP, src_xy,
                           src_r, src_rate, src_time, base_xy, base_r, base_steps, sprayed):
    """Resources on the wind-driven ellipse: ``advance_resources``' vehicles and resources,
    ``advance_wind``'s fires (the wind read once per planner period, as there)."""
    n = p.shape[0]
    decay = math.exp(-lam * dt)
    gain = (1.0 - decay) / lam
    angles = np.empty(n)
    nearest_j = np.empty(n, dtype=np.int64)
    nearest_t = np.empty(n)
    st = np.empty(n, dtype=np.int8)
    speed = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    k = k0
    for _ in range(substeps):
        _resource_vehicles(p, v, p_ref, v_ff, spray, alive, RS, dt, V0, tau, decay, gain, v_max,
                           sprayed)
        k += 1
        _fires_step_wind(p, sprayed, alive, centres, a, b, theta, burning, peak, out_time, k, dt,
                         a_rate, b_rate, c_rate, phi, r_q, swath, spray_range,
                         spread_under_spray, angles, nearest_j, nearest_t)
        _resource_updates(p, v, spray, sprayed, alive, RS, RP, dt, src_xy, src_r, src_rate,
                          src_time, base_xy, base_r, base_steps, st, speed, done)
    return k


@njit(cache=True)
def f32(x):
    """A float as MAVLink's float32 fields carry it (round to nearest), back in float64."""
    return float(np.float32(x))


@njit(cache=True)
def clean_temperature(p, centres, a, b, burning, dT_front, ell, T_out):
    """Noiseless excess temperature (sensors.excess_temperature summed over the fires) and the
    (n, n_f) signed front distances it came from."""
    d = front_distances(p, centres, a, b, burning)
    for k in range(p.shape[0]):
        s = 0.0
        for j in range(centres.shape[0]):
            s += dT_front * math.exp(-max(d[k, j], 0.0) / ell)
        T_out[k] = s
    return d


@njit(cache=True)
def observe(d, T_clean, dTdt_clean, alive, centres, a, b, rng, sT, sD, sigma, R_sen, gamma,
            wire, T, dTdt, P, fc, fa, fb):
    """World._observe: sensor noise (all T draws, then all dT/dt draws, as the NumPy path), eq 8
    detection probabilities and the profiles of the fires some vehicle sees.  With ``wire`` every
    float is rounded as MAVLink carries it (seam.wire_observation)."""
    n, nf = d.shape
    for k in range(n):
        T[k] = T_clean[k] + rng.normal(0.0, sT) if sT else T_clean[k]
    for k in range(n):
        dTdt[k] = dTdt_clean[k] + rng.normal(0.0, sD) if sD else dTdt_clean[k]
    two_s2 = 2.0 * sigma * sigma
    for j in range(nf):
        seen = False
        for k in range(n):
            dd = max(d[k, j], 0.0)
            pk = math.exp(-dd * dd / two_s2) if dd <= R_sen and alive[k] else 0.0
            P[k, j] = f32(pk) if wire else pk
            if pk > gamma:
                seen = True
        if seen:
            fc[j, 0] = centres[j, 0]
            fc[j, 1] = centres[j, 1]
            fa[j] = a[j]
            fb[j] = b[j]
        else:
            fc[j, 0] = np.nan
            fc[j, 1] = np.nan
            fa[j] = np.nan
            fb[j] = np.nan
    if wire:
        for k in range(n):
            T[k] = f32(T[k])
            dTdt[k] = f32(dTdt[k])
        for j in range(nf):
            fc[j, 0] = f32(fc[j, 0])
            fc[j, 1] = f32(fc[j, 1])
            fa[j] = f32(fa[j])
            fb[j] = f32(fb[j])


# -- the wind-driven ellipse (fire.WindFireField): rotated, moving fires -------------------------
# Separate kernels, so the paper's axis-aligned path above stays exactly as it was (and as fast).

@njit(cache=True)
def to_fire_frame(dx, dy, theta):
    """ellipse.to_fire_frame for one point: R(-theta) (dx, dy); the identity for theta = 0."""
    if theta == 0.0:
        return dx, dy
    c = math.cos(theta)
    s = math.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy


@njit(cache=True)
def front_distances_rot(p, centres, a, b, theta, burning):
    """``front_distances`` on rotated fires."""
    n = p.shape[0]
    nf = centres.shape[0]
    out = np.full((n, nf), np.inf)
    for j in range(nf):
        if not burning[j]:
            continue
        for k in range(n):
            u, w = to_fire_frame(p[k, 0] - centres[j, 0], p[k, 1] - centres[j, 1], theta[j])
            out[k, j] = front_distance(u, w, a[j], b[j])
    return out


@njit(cache=True)
def clean_temperature_rot(p, centres, a, b, theta, burning, dT_front, ell, T_out):
    """``clean_temperature`` on rotated fires."""
    d = front_distances_rot(p, centres, a, b, theta, burning)
    for k in range(p.shape[0]):
        s = 0.0
        for j in range(centres.shape[0]):
            s += dT_front * math.exp(-max(d[k, j], 0.0) / ell)
        T_out[k] = s
    return d


@njit(cache=True)
def _wrap_pi(x):
    return (x + math.pi) % TWO_PI - math.pi


@njit(cache=True)
def grow_rotated(a, b, theta, da, db, phi):
    """Scalar twin of ``fire.grow_rotated`` (same operations, same order)."""
    if phi == theta:
        return a + da, b + db, theta
    c = math.cos(theta)
    s = math.sin(theta)
    cw = math.cos(phi)
    sw = math.sin(phi)
    p = a * c * c + b * s * s + da * cw * cw + db * sw * sw
    r = a * s * s + b * c * c + da * sw * sw + db * cw * cw
    q = (a - b) * c * s + (da - db) * cw * sw
    psi = 0.5 * math.atan2(2.0 * q, p - r)
    mid = 0.5 * (p + r)
    rad = math.sqrt(0.25 * (p - r) ** 2 + q * q)
    best_off = 0.0
    best_k = -1
    for k in range(4):
        off = _wrap_pi(psi + 0.5 * math.pi * k - theta)
        if best_k < 0 or abs(off) < abs(best_off):
            best_off = off
            best_k = k
    if best_k % 2 == 0:
        return mid + rad, mid - rad, (theta + best_off) % TWO_PI
    return mid - rad, mid + rad, (theta + best_off) % TWO_PI


@njit(cache=True)
def advance_wind(p, v, p_ref, v_ff, spray, alive, centres, a, b, theta, burning, peak, out_time,
                 k0, substeps, dt, V0, tau, lam, a_rate, b_rate, c_rate, phi, r_q, swath,
                 spray_range, v_max, spread_under_spray):
    """``advance`` for the wind-driven ellipse: the same vehicle step (eqs 5-7), the sprayers'
    nearest fronts in each fire's own frame, and each fire grown by (a_rate, b_rate) along the
    downwind angle phi (``grow_rotated``) with its centre moving downwind at c_rate, then
    quenched as in ``fire.WindFireField.step``."""
    n = p.shape[0]
    decay = math.exp(-lam * dt)
    gain = (1.0 - decay) / lam
    angles = np.empty(n)
    nearest_j = np.empty(n, dtype=np.int64)
    nearest_t = np.empty(n)
    k = k0
    for _ in range(substeps):
        for i in range(n):
            _move(p, v, i, p_ref[i, 0], p_ref[i, 1], v_ff[i, 0], v_ff[i, 1], alive[i], dt, V0,
                  tau, decay, gain, v_max)
        k += 1
        _fires_step_wind(p, spray, alive, centres, a, b, theta, burning, peak, out_time, k, dt,
                         a_rate, b_rate, c_rate, phi, r_q, swath, spray_range,
                         spread_under_spray, angles, nearest_j, nearest_t)
    return k
