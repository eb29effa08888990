"""The planners compiled (numba): one planner tick of MSCIDC and of the DFC baselines.

Why: the readable planners (``mscidc.MSCIDCPlanner``, ``baselines.IndependentDFCPlanner``) spend
about 200 us of interpreter time per tick on a 15-UAV mission, four times the whole budget of the
performance target.  These kernels are the same algorithm, statement for statement, written as
loops over the same state (arrays instead of lists), so that a tick costs a few microseconds and a
whole mission can run inside one compiled loop (``mission.link.engine``).  Random draws come from the
same ``numpy.random.Generator`` in the same order (numba's Generator is NumPy's, bit for bit), and
scalar transcendental functions are libm's in both versions; the only differences from the
readable planners are last-bit ones in NumPy's vectorised ``exp``/``arctan2``/``power``.
tests/test_compiled_planner.py checks each piece and whole trajectories against the readable ones.

State layout (all NumPy arrays, mutated in place; see ``MSCIDCState``):
    vehicles  role, fire_of, wp (n, 2), theta, theta_r, mu, sector, alive
    swarms    bounds (S + 1: members of swarm i are bounds[i]..bounds[i+1]-1), swarm_of,
              swarm_fire, replan, repel_phi, dest (S, 2), leader ("leader" member waypoints),
              repel_n (S, 3: repulsions begun, legs flown to their waypoint, seconds repelled)
    fires     centre (n_f, 2), a, b, detected_at, out, quen (n_f, n) + nq (quenchers in joining
              order), fsw (n_f, S) + nfs (swarms on the fire in joining order)
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner import compiled_resources as cr  # noqa: E402
from vehicle_sim.world._kernels import signed_distance, to_fire_frame  # noqa: E402

__all__ = ["float_params", "mscidc_tick", "dfc_tick", "WALK_CODES", "MEMBER_WP_CODES"]

TWO_PI = 2.0 * math.pi
SEARCH, APPROACH, QUENCH = 0, 1, 2
WALK_CODES = {"Uniform": 0, "Normal": 1, "Levy": 2, "OMS": 3}

# Indices into the float parameter vector (``float_params``).
(GAMMA, GAMMA0, XI, K_PHI, K_E, LEVY_MU, LEVY_MAX, LEVY_STEP, BROWN_STEP, WP_TOL, R_S, K_M,
 D_THETA, Q_SPEED, SPRAY_RANGE, DELTA_A, DFC_GAIN, OMS_CONE, DT, WIDTH, HEIGHT, DELTA_F,
 DELTA_S, BROWN_ABS, MEMBER_WP, DFC_RULES, DFC_FOOTPRINT, OMS_IMAGER, REPULSION) = range(29)
# fp[MEMBER_WP]: [swarm] member_waypoints as a code
MEMBER_WP_CODES = {"swarm": 0.0, "per_member": 1.0, "leader": 2.0}


def float_params(prm) -> np.ndarray:
    """PlannerParams as the kernels' parameter vector (integers stored exactly as floats)."""
    return np.array([prm.gamma, prm.gamma0, prm.xi_k, prm.k_phi, prm.k_e, prm.levy_mu,
                     prm.levy_max_leg, prm.levy_step_m, prm.brownian_step_m,
                     prm.waypoint_tolerance_m, prm.swarm_radius_m, prm.k_m, prm.delta_theta,
                     prm.quench_speed_mps, prm.spray_range_m, prm.delta_a_m2, prm.dfc_gain,
                     prm.oms_cone_rad, prm.dt, prm.width_m, prm.height_m, prm.delta_f,
                     prm.delta_s, 1.0 if prm.brownian_leg == "abs" else 0.0,
                     MEMBER_WP_CODES[prm.member_waypoints],
                     1.0 if prm.dfc_rules == "oms" else 0.0, prm.dfc_footprint_m2,
                     1.0 if prm.oms_variant == "imager" else 0.0,
                     1.0 if prm.repulsion == "on" else 0.0], dtype=float)


# -- pieces shared by both planners -------------------------------------------------------------
@njit(cache=True)
def heading_of(vx, vy, fallback):
    """common.heading_of."""
    if vx * vx + vy * vy < 1.0:
        return fallback
    return math.atan2(vy, vx)


@njit(cache=True)
def reflect(x, size):
    """swarm.reflect_into_area for one coordinate."""
    x = x % (2.0 * size)
    return 2.0 * size - x if x > size else x


@njit(cache=True)
def levy_leg(rng, mu, l_max):
    """walks.levy_legs, one draw."""
    u = rng.random()
    if abs(mu - 1.0) < 1e-12:
        return l_max ** u
    k = 1.0 - mu
    return (1.0 - u * (1.0 - l_max ** k)) ** (1.0 / k)


@njit(cache=True)
def brownian_leg(rng, fp):
    """walks.brownian_legs, one draw: N(0, 1), or |N(0, 1)| with ``brownian_leg = "abs"``."""
    leg = rng.standard_normal()
    return abs(leg) if fp[BROWN_ABS] != 0.0 else leg


@njit(cache=True)
def fire_update(j, fc, fa, fb, fth, ofc, ofa, ofb, oth):
    """FireKnowledge.update: take the reported profile (and orientation) if one is reported."""
    if np.isfinite(ofa[j]):
        fc[j, 0] = ofc[j, 0]
        fc[j, 1] = ofc[j, 1]
        fa[j] = ofa[j]
        fb[j] = ofb[j]
        fth[j] = oth[j]


@njit(cache=True)
def fire_area(j, fa, fb):
    return math.pi * fa[j] * fb[j] if np.isfinite(fa[j]) else 0.0


@njit(cache=True)
def approach_target(px, py, cx, cy, a, b, theta_f):
    """common.approach_targets for one vehicle: (target x, target y, distance, angle); on a fire
    of orientation theta_f the query in the fire's frame and the target back (ellipse.py)."""
    u, w = to_fire_frame(px - cx, py - cy, theta_f)
    d, t = signed_distance(u, w, a, b)
    if theta_f == 0.0:
        return cx + a * math.cos(t), cy + b * math.sin(t), d, t
    fu = a * math.cos(t)
    fw = b * math.sin(t)
    c = math.cos(theta_f)
    s = math.sin(theta_f)
    return cx + (c * fu - s * fw), cy + (s * fu + c * fw), d, t


@njit(cache=True)
def front_point(cx, cy, a, b, th, th_dot, theta_f):
    """mitigation.front_waypoint (eq 21) for one angle: (px, py, vx, vy), the offset rotated by
    the fire's orientation theta_f (0: the paper's axis-aligned form)."""
    c = math.cos(th)
    s = math.sin(th)
    if theta_f == 0.0:
        return cx + a * c, cy + b * s, -a * s * th_dot, b * c * th_dot
    cf = math.cos(theta_f)
    sf = math.sin(theta_f)
    u, w = a * c, b * s
    du, dw = -a * s * th_dot, b * c * th_dot
    return cx + cf * u - sf * w, cy + sf * u + cf * w, cf * du - sf * dw, sf * du + cf * dw


@njit(cache=True)
def omega_of(speed, a, b):
    """mitigation.nominal_angular_velocity."""
    r_eff = math.sqrt(0.5 * (a * a + b * b))
    return speed / max(r_eff, 1.0)


@njit(cache=True)
def _begin_tick(alive, oalive, p, p_ref, v_ff, spray):
    """Liveness from the link; common.empty_commands (hold position, no feed-forward, no spray)."""
    for k in range(p.shape[0]):
        alive[k] = oalive[k]
        p_ref[k, 0] = p[k, 0]
        p_ref[k, 1] = p[k, 1]
        v_ff[k, 0] = 0.0
        v_ff[k, 1] = 0.0
        spray[k] = False


@njit(cache=True)
def _drop_lost(j, quen, nq, alive):
    """Remove lost vehicles from fire j's quenchers, keeping the joining order; True if any."""
    c = 0
    for m in range(nq[j]):
        k = quen[j, m]
        if alive[k]:
            quen[j, c] = k
            c += 1
    lost = c < nq[j]
    nq[j] = c
    return lost


@njit(cache=True)
def _command_front(k, fc, j, a, b, th, th_dot, fth, p_ref, v_ff, spray):
    """Fly vehicle k to the front waypoint at angle th with its feed-forward, spraying (eq 21)."""
    px, py, vx, vy = front_point(fc[j, 0], fc[j, 1], a, b, th, th_dot, fth[j])
    p_ref[k, 0] = px
    p_ref[k, 1] = py
    v_ff[k, 0] = vx
    v_ff[k, 1] = vy
    spray[k] = True


@njit(cache=True)
def _approach(k, j, p, P, fc, a, b, fth, gamma, fp, p_ref, role, theta, quen, nq):
    """Vehicle k approaching fire j: fly to the nearest front point; on arrival (within spray
    range and seeing the fire) it becomes a quencher at that angle, last in joining order."""
    tx, ty, d, tk = approach_target(p[k, 0], p[k, 1], fc[j, 0], fc[j, 1], a, b, fth[j])
    p_ref[k, 0] = tx
    p_ref[k, 1] = ty
    if abs(d) <= fp[SPRAY_RANGE] and P[k, j] > gamma:
        role[k] = QUENCH
        theta[k] = tk
        quen[j, nq[j]] = k
        nq[j] += 1
        return True
    return False


# -- MSCIDC ----------------------------------------------------------------------------------------
@njit(cache=True)
def _live(bounds, alive, i, out):
    c = 0
    for k in range(bounds[i], bounds[i + 1]):
        if alive[k]:
            out[c] = k
            c += 1
    return c


@njit(cache=True)
def _fires_remaining(out):
    c = 0
    for j in range(out.shape[0]):
        if not out[j]:
            c += 1
    return c


@njit(cache=True)
def _merge_ok(area, f_r, n_qs, fp):
    """merging.merge_condition (eq 22)."""
    return (area > fp[DELTA_A] or f_r < fp[DELTA_F]) and n_qs < fp[DELTA_S]


@njit(cache=True)
def _assign_sectors(j, quen, nq, theta, theta_r, sector):
    """MSCIDCPlanner._assign_sectors: equal-area sectors in the cyclic order of the angles."""
    n = nq[j]
    if n == 0:
        return
    keys = np.empty(n)
    for m in range(n):
        keys[m] = theta[quen[j, m]] % TWO_PI
    order = np.argsort(keys, kind="mergesort")        # stable, as Python's sorted
    for m in range(n):
        k = quen[j, order[m]]
        sector[k] = m
        lo = TWO_PI * m / n
        hi = TWO_PI * (m + 1) / n
        th = theta[k] % TWO_PI
        theta[k] = th
        theta_r[k] = min(max(th, lo), hi)


@njit(cache=True)
def _join(i, j, t, bounds, role, fire_of, swarm_fire, repel_phi, fdet, fsw, nfs):
    if nfs[j] == 0 and np.isnan(fdet[j]):
        fdet[j] = t
    fsw[j, nfs[j]] = i
    nfs[j] += 1
    swarm_fire[i] = j
    for k in range(bounds[i], bounds[i + 1]):
        role[k] = APPROACH
        fire_of[k] = j
    repel_phi[i] = np.nan


@njit(cache=True)
def _search_heading(i, live, nl, v, T, dTdt, repel_phi, rng, fp):
    """MSCIDCPlanner._search_heading: (index of k* in live, phi, phi0, explore)."""
    T_s = T[live[0]]
    ks = 0
    for m in range(1, nl):
        if T[live[m]] > T_s:
            T_s = T[live[m]]
        if dTdt[live[m]] > dTdt[live[ks]]:
            ks = m
    k_star = live[ks]                                                  # eq 14
    phi = heading_of(v[k_star, 0], v[k_star, 1], rng.uniform(-math.pi, math.pi))
    repel = not np.isnan(repel_phi[i])
    if repel:
        phi = repel_phi[i]
    phi0 = fp[K_PHI] / (1.0 + math.exp(-fp[K_E] * max(T_s, 0.0)))     # eq 16
    return ks, phi, phi0, T_s < fp[XI] or repel


@njit(cache=True)
def _leg(explore, rng, fp):
    """MSCIDCPlanner._legs, one draw: (l, L_s)."""
    if explore:
        return levy_leg(rng, fp[LEVY_MU], fp[LEVY_MAX]), fp[LEVY_STEP]
    return brownian_leg(rng, fp), fp[BROWN_STEP]


@njit(cache=True)
def _member_waypoints(i, live, nl, due, nd, p, v, T, dTdt, wp, replan, repel_phi, rng, fp):
    """MSCIDCPlanner._member_waypoints: eq 17 for the members due, kept in the projected
    boundary (swarm.keep_in_projected_boundary)."""
    ks, phi, phi0, explore = _search_heading(i, live, nl, v, T, dTdt, repel_phi, rng, fp)
    k_star = live[ks]
    W, H = fp[WIDTH], fp[HEIGHT]
    for d in range(nd):
        k = due[d]
        psi = rng.uniform(phi - phi0, phi + phi0)                      # eq 15
        leg, step = _leg(explore, rng, fp)
        r = step * leg                                                 # eq 17
        x = reflect(p[k_star, 0] + r * math.cos(psi), W)
        y = reflect(p[k_star, 1] + r * math.sin(psi), H)
        m = 0
        sx = 0.0
        sy = 0.0
        for o in range(nl):
            ko = live[o]
            if ko != k and np.isfinite(wp[ko, 0]):
                sx += wp[ko, 0]
                sy += wp[ko, 1]
                m += 1
        if m > 0:
            mx = sx / m
            my = sy / m
            ox = x - mx
            oy = y - my
            lim = 0.9 * fp[R_S] * (m + 1) / m
            dist = math.hypot(ox, oy)
            scale = lim / dist if dist > lim else 1.0
            x = mx + ox * scale
            y = my + oy * scale
        wp[k, 0] = reflect(x, W)
        wp[k, 1] = reflect(y, H)
    replan[i] = False


@njit(cache=True)
def _new_waypoints(i, live, nl, p, v, T, dTdt, wp, replan, repel_phi, rng, fp):
    """MSCIDCPlanner._new_waypoints: eqs 14-17 and local attraction for one swarm."""
    ks, phi, phi0, explore = _search_heading(i, live, nl, v, T, dTdt, repel_phi, rng, fp)
    k_star = live[ks]
    psi = np.empty(nl)
    for m in range(nl):
        psi[m] = rng.uniform(phi - phi0, phi + phi0)                   # eq 15
    step = fp[LEVY_STEP] if explore else fp[BROWN_STEP]
    legs = np.empty(nl)
    for m in range(nl):                        # Levy (exploration) / Brownian (exploitation)
        legs[m] = _leg(explore, rng, fp)[0]
    W, H = fp[WIDTH], fp[HEIGHT]
    x = np.empty(nl)
    y = np.empty(nl)
    for m in range(nl):                                                # eq 17
        r = step * legs[m]
        x[m] = reflect(p[k_star, 0] + r * math.cos(psi[m]), W)
        y[m] = reflect(p[k_star, 1] + r * math.sin(psi[m]), H)
    cx, cy = x[ks], y[ks]
    lim = 0.9 * fp[R_S]                                                # local attraction
    for m in range(nl):
        ox = x[m] - cx
        oy = y[m] - cy
        dist = math.hypot(ox, oy)
        scale = lim / dist if dist > lim else 1.0
        wp[live[m], 0] = reflect(cx + ox * scale, W)
        wp[live[m], 1] = reflect(cy + oy * scale, H)
    replan[i] = False
    return ks


@njit(cache=True)
def _free_member_waypoints(i, live, nl, due, nd, p, v, T, dTdt, wp, dest, repel_phi, rng, fp):
    """MSCIDCPlanner._free_member_waypoints: eqs 14-17 for the members due, from the current k*,
    kept within 0.9 r_s of the swarm's destination."""
    ks, phi, phi0, explore = _search_heading(i, live, nl, v, T, dTdt, repel_phi, rng, fp)
    k_star = live[ks]
    W, H = fp[WIDTH], fp[HEIGHT]
    cx, cy = dest[i, 0], dest[i, 1]
    lim = 0.9 * fp[R_S]
    for d in range(nd):
        k = due[d]
        psi = rng.uniform(phi - phi0, phi + phi0)                      # eq 15
        leg, step = _leg(explore, rng, fp)
        r = step * leg                                                 # eq 17
        ox = reflect(p[k_star, 0] + r * math.cos(psi), W) - cx
        oy = reflect(p[k_star, 1] + r * math.sin(psi), H) - cy
        dist = math.hypot(ox, oy)                                      # local attraction
        scale = lim / dist if dist > lim else 1.0
        wp[k, 0] = reflect(cx + ox * scale, W)
        wp[k, 1] = reflect(cy + oy * scale, H)


@njit(cache=True)
def _leg_over(i, live, nl, p, wp, alive, leader, fp):
    """MSCIDCPlanner._leg_over: (the swarm's leg is over, by reaching its waypoint)."""
    tol = fp[WP_TOL]
    if fp[MEMBER_WP] != 2.0:
        over = False
        at = False
        for m in range(nl):
            k = live[m]
            gx = p[k, 0] - wp[k, 0]
            gy = p[k, 1] - wp[k, 1]
            d = math.sqrt(gx * gx + gy * gy)
            over = over or not (d >= tol)              # reached, or no waypoint
            at = at or d < tol
        return over, at
    lead = leader[i]
    if lead < 0 or not alive[lead]:
        return True, False
    gx = p[lead, 0] - wp[lead, 0]
    gy = p[lead, 1] - wp[lead, 1]
    d = math.sqrt(gx * gx + gy * gy)
    return not (d >= tol), d < tol


@njit(cache=True)
def mscidc_tick(V, S, F, obs, rng, fp, pol, pp, p_ref, v_ff, spray):
    """One tick of MSCIDCPlanner.step, writing the commands into p_ref, v_ff, spray; ``pol``,
    ``pp``: the resource policy's state and parameters (``compiled_resources``; ``pp.on`` false
    without [resource_policy])."""
    role, fire_of, wp, theta, theta_r, mu, sector, alive = V
    bounds, swarm_of, swarm_fire, replan, repel_phi, dest, leader, repel_n = S
    fc, fa, fb, fdet, fout, quen, nq, fsw, nfs, fth = F
    t, p, v, T, dTdt, P, ofc, ofa, ofb, oalive, oth, owater, ofrac, odocked = obs
    n = p.shape[0]
    n_s = swarm_fire.shape[0]
    n_f = fa.shape[0]
    gamma, gamma0 = fp[GAMMA], fp[GAMMA0]
    live = np.empty(n, dtype=np.int64)
    _begin_tick(alive, oalive, p, p_ref, v_ff, spray)
    if pp.on:
        _mscidc_resource_events(pol, pp, obs, alive, swarm_of, swarm_fire, fout, role, fire_of,
                                wp, live)
    # lost vehicles leave their sectors
    for j in range(n_f):
        if _drop_lost(j, quen, nq, alive):
            _assign_sectors(j, quen, nq, theta, theta_r, sector)
    # fire knowledge through the swarms on each fire; nobody on the front sees it: out
    for j in range(n_f):
        if fout[j] or nfs[j] == 0:
            continue
        sees = False
        for s in range(nfs[j]):
            nl = _live(bounds, alive, fsw[j, s], live)
            for m in range(nl):
                if P[live[m], j] > gamma:
                    sees = True
        if sees:
            fire_update(j, fc, fa, fb, fth, ofc, ofa, ofb, oth)
        elif nq[j] > 0 or (pp.on and _swarms_find_fire_out(j, bounds, alive, role, fsw, nfs, p,
                                                            fc, fa, fb, fth, fp, live)):
            fout[j] = True
            for s in range(nfs[j]):
                i = fsw[j, s]
                swarm_fire[i] = -1
                replan[i] = True
                for k in range(bounds[i], bounds[i + 1]):
                    role[k] = SEARCH
                    fire_of[k] = -1
            nfs[j] = 0
            nq[j] = 0
    # a repulsion ends where its leg does (MSCIDCPlanner._end_repulsion_legs)
    for i in range(n_s):
        if np.isnan(repel_phi[i]) or swarm_fire[i] >= 0:
            continue
        nl = _live(bounds, alive, i, live)
        if nl == 0:
            continue
        over, reached = _leg_over(i, live, nl, p, wp, alive, leader, fp)
        if over:
            repel_phi[i] = np.nan
            if reached:
                repel_n[i, 1] += 1.0
    # encounters: searching swarms whose live members sense a burning fire (P > gamma0)
    cand = np.zeros(n_s, dtype=np.bool_)
    for i in range(n_s):
        if swarm_fire[i] >= 0:
            continue
        for k in range(bounds[i], bounds[i + 1]):
            if alive[k]:
                for j in range(n_f):
                    if not fout[j] and P[k, j] > gamma0:
                        cand[i] = True
    f_r = _fires_remaining(fout)
    for i in range(n_s):
        if not cand[i]:
            continue
        nl = _live(bounds, alive, i, live)
        if nl == 0:
            continue
        for j in range(n_f):
            if fout[j]:
                continue
            pmax = P[live[0], j]
            for m in range(1, nl):
                pmax = max(pmax, P[live[m], j])
            if nfs[j] == 0:
                if pmax > gamma:                               # a member detects fire j
                    fire_update(j, fc, fa, fb, fth, ofc, ofa, ofb, oth)
                    _join(i, j, t, bounds, role, fire_of, swarm_fire, repel_phi, fdet, fsw, nfs)
                    break
            elif pmax > gamma0:                                # a fire another swarm mitigates
                if _merge_ok(fire_area(j, fa, fb), f_r, nfs[j], fp):
                    _join(i, j, t, bounds, role, fire_of, swarm_fire, repel_phi, fdet, fsw, nfs)
                    break
                if fp[REPULSION] != 0.0 and np.isnan(repel_phi[i]):   # repulsion
                    ks = 0
                    for m in range(1, nl):
                        if dTdt[live[m]] > dTdt[live[ks]]:
                            ks = m
                    k_star = live[ks]
                    phi = heading_of(v[k_star, 0], v[k_star, 1], rng.uniform(-math.pi, math.pi))
                    repel_phi[i] = phi + math.pi
                    replan[i] = True
                    repel_n[i, 0] += 1.0
    # global recruitment late in the mission (F_r < delta_f)
    if f_r < fp[DELTA_F]:
        for i in range(n_s):
            if swarm_fire[i] >= 0 or _live(bounds, alive, i, live) == 0:
                continue
            best = -1
            for j in range(n_f):
                if nfs[j] > 0 and not fout[j] and _merge_ok(fire_area(j, fa, fb), f_r, nfs[j], fp):
                    if best < 0 or fire_area(j, fa, fb) > fire_area(best, fa, fb):
                        best = j
            if best >= 0:
                _join(i, best, np.nan, bounds, role, fire_of, swarm_fire, repel_phi, fdet, fsw, nfs)
    if pp.on:
        _call_in(t, p, oalive, pol, pp, bounds, alive, S, F, role, fire_of, fp, live)
    # search: replan where a waypoint is reached (or missing), then local attraction
    tol = fp[WP_TOL]
    due = np.empty(n, dtype=np.int64)
    for i in range(n_s):
        if swarm_fire[i] >= 0:
            continue
        need = replan[i]
        has = False
        for k in range(bounds[i], bounds[i + 1]):
            if alive[k]:
                has = True
                gx = p[k, 0] - wp[k, 0]
                gy = p[k, 1] - wp[k, 1]
                if not (math.sqrt(gx * gx + gy * gy) >= tol):    # reached, or NaN
                    need = True
        if not has:
            continue
        if fp[MEMBER_WP] == 2.0:                   # "leader": k*'s leg, members free around it
            nl = _live(bounds, alive, i, live)
            lead = leader[i]
            swarm_due = replan[i] or lead < 0
            if not swarm_due:
                gx = p[lead, 0] - wp[lead, 0]
                gy = p[lead, 1] - wp[lead, 1]
                swarm_due = not alive[lead] or not (math.sqrt(gx * gx + gy * gy) >= tol)
            if swarm_due:
                ks = _new_waypoints(i, live, nl, p, v, T, dTdt, wp, replan, repel_phi, rng, fp)
                leader[i] = live[ks]
                dest[i, 0] = wp[live[ks], 0]
                dest[i, 1] = wp[live[ks], 1]
            else:
                nd = 0
                for m in range(nl):
                    k = live[m]
                    gx = p[k, 0] - wp[k, 0]
                    gy = p[k, 1] - wp[k, 1]
                    if not (math.sqrt(gx * gx + gy * gy) >= tol):
                        due[nd] = k
                        nd += 1
                if nd > 0:
                    _free_member_waypoints(i, live, nl, due, nd, p, v, T, dTdt, wp, dest,
                                           repel_phi, rng, fp)
        elif fp[MEMBER_WP] == 1.0:
            nl = _live(bounds, alive, i, live)
            nd = 0
            for m in range(nl):
                k = live[m]
                if replan[i]:
                    wp[k, 0] = np.nan
                    wp[k, 1] = np.nan
                    due[nd] = k
                    nd += 1
                else:
                    gx = p[k, 0] - wp[k, 0]
                    gy = p[k, 1] - wp[k, 1]
                    if not (math.sqrt(gx * gx + gy * gy) >= tol):
                        due[nd] = k
                        nd += 1
            if nd > 0:
                _member_waypoints(i, live, nl, due, nd, p, v, T, dTdt, wp, replan, repel_phi,
                                  rng, fp)
        elif need:
            nl = _live(bounds, alive, i, live)
            _new_waypoints(i, live, nl, p, v, T, dTdt, wp, replan, repel_phi, rng, fp)
        cnt = 0.0
        sx = 0.0
        sy = 0.0
        for k in range(bounds[i], bounds[i + 1]):
            if alive[k]:
                cnt += 1.0
                sx += p[k, 0]
                sy += p[k, 1]
        cx = sx / max(cnt, 1.0)                                          # eq 3
        cy = sy / max(cnt, 1.0)
        for k in range(bounds[i], bounds[i + 1]):
            if alive[k]:
                ox = p[k, 0] - cx
                oy = p[k, 1] - cy
                if math.sqrt(ox * ox + oy * oy) >= fp[R_S]:               # eq 4
                    p_ref[k, 0] = cx
                    p_ref[k, 1] = cy
                else:
                    p_ref[k, 0] = wp[k, 0]
                    p_ref[k, 1] = wp[k, 1]
        if not np.isnan(repel_phi[i]):
            repel_n[i, 2] += fp[DT]                  # a tick of a repulsion leg
    # divide-and-conquer mitigation (eqs 18-21)
    for j in range(n_f):
        if nfs[j] == 0 or not np.isfinite(fa[j]):
            continue
        a, b = fa[j], fb[j]
        arrived = False
        for s in range(nfs[j]):
            nl = _live(bounds, alive, fsw[j, s], live)
            for m in range(nl):
                k = live[m]
                if role[k] != APPROACH:
                    continue
                if _approach(k, j, p, P, fc, a, b, fth, gamma, fp, p_ref, role, theta, quen, nq):
                    mu[k] = 1.0
                    arrived = True
        if arrived:
            _assign_sectors(j, quen, nq, theta, theta_r, sector)
        nqj = nq[j]
        if nqj == 0:
            continue
        omega = omega_of(fp[Q_SPEED], a, b)
        decay = math.exp(fp[K_M] * fp[DT])
        for m in range(nqj):
            k = quen[j, m]
            lo = TWO_PI * sector[k] / nqj
            hi = TWO_PI * (sector[k] + 1) / nqj
            if theta_r[k] - lo < fp[D_THETA] and mu[k] < 0:                 # eq 20
                mu[k] = 1.0
            if hi - theta_r[k] < fp[D_THETA] and mu[k] > 0:
                mu[k] = -1.0
            e = theta[k] - theta_r[k]                                       # eq 19, exact
            e_star = -(1.0 - mu[k]) * omega / fp[K_M]
            e_new = e_star + (e - e_star) * decay
            th_r = theta_r[k] + mu[k] * omega * fp[DT]
            th_dot = omega + fp[K_M] * e_new
            theta[k] = th_r + e_new
            theta_r[k] = th_r
            _command_front(k, fc, j, a, b, theta[k], th_dot, fth, p_ref, v_ff, spray)   # eq 21
    if pp.on:
        cr.policy_command(pol, p_ref, v_ff, spray)


# -- the baselines: independent search, dynamic formation control --------------------------------
@njit(cache=True)
def _baseline_waypoint(k, walk, p, v, T, dTdt, P, p_last, wp, rng, fp):
    """IndependentDFCPlanner._new_waypoint."""
    psi = rng.uniform(0.0, TWO_PI)
    if walk == 0:
        step = fp[LEVY_STEP] * rng.random()
    elif walk == 1:
        step = fp[LEVY_STEP] * abs(rng.standard_normal())
    elif walk == 2:
        step = fp[LEVY_STEP] * levy_leg(rng, fp[LEVY_MU], fp[LEVY_MAX])
    elif fp[OMS_IMAGER] != 0.0:                             # OMS: three levels on the imager
        p_k = 0.0
        for j in range(P.shape[1]):
            if j == 0 or P[k, j] > p_k:
                p_k = P[k, j]
        if p_k <= fp[GAMMA0]:
            step = fp[LEVY_STEP] * levy_leg(rng, fp[LEVY_MU], fp[LEVY_MAX])
        else:
            step = fp[BROWN_STEP] * brownian_leg(rng, fp)
            if p_k > p_last[k]:
                phi = heading_of(v[k, 0], v[k, 1], psi)
                psi = rng.uniform(phi - fp[OMS_CONE], phi + fp[OMS_CONE])
        p_last[k] = p_k
    else:                                                   # OMS: three levels
        if T[k] < fp[XI]:
            step = fp[LEVY_STEP] * levy_leg(rng, fp[LEVY_MU], fp[LEVY_MAX])
        else:
            step = fp[BROWN_STEP] * brownian_leg(rng, fp)
            if dTdt[k] > 0.0:
                phi = heading_of(v[k, 0], v[k, 1], psi)
                psi = rng.uniform(phi - fp[OMS_CONE], phi + fp[OMS_CONE])
    wp[k, 0] = reflect(p[k, 0] + step * math.cos(psi), fp[WIDTH])
    wp[k, 1] = reflect(p[k, 1] + step * math.sin(psi), fp[HEIGHT])


@njit(cache=True)
def _committed(j, fire_of, alive):
    """IndependentDFCPlanner._committed: UAVs approaching or quenching fire j."""
    c = 0
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k]:
            c += 1
    return c


@njit(cache=True)
def _may_join(n_committed, area, footprint):
    """dfc.may_join (rule 1)."""
    return n_committed == 0 or (n_committed + 1) * footprint <= area


@njit(cache=True)
def _effective_sprayers(n, area, footprint):
    """dfc.effective_sprayers (rule 2)."""
    return min(float(n), max(1.0, area / footprint))


@njit(cache=True)
def _successor_gaps(th, n):
    """dfc.successor_gaps for th[:n] (already in [0, 2 pi))."""
    gaps = np.empty(n)
    if n == 1:
        gaps[0] = TWO_PI
        return gaps
    order = np.argsort(th[:n], kind="mergesort")
    for m in range(n):
        nxt = th[order[m + 1]] if m + 1 < n else th[order[0]] + TWO_PI
        gaps[order[m]] = nxt - th[order[m]]
    return gaps


@njit(cache=True)
def dfc_tick(V, F, obs, walk, rng, fp, pol, pp, p_ref, v_ff, spray):
    """One tick of IndependentDFCPlanner.step (``pol``, ``pp``: as ``mscidc_tick``)."""
    role, fire_of, wp, theta, alive, p_last = V
    fc, fa, fb, fdet, fout, quen, nq, rem, buf, fth = F
    t, p, v, T, dTdt, P, ofc, ofa, ofb, oalive, oth, owater, ofrac, odocked = obs
    n = p.shape[0]
    n_f = fa.shape[0]
    gamma = fp[GAMMA]
    _begin_tick(alive, oalive, p, p_ref, v_ff, spray)
    if pp.on:
        _dfc_resource_events(pol, pp, obs, alive, fire_of, fout, fa, fb, role, wp, fp)
    for j in range(n_f):
        _drop_lost(j, quen, nq, alive)
    # fires: nobody on the front sees it any more: out
    for j in range(n_f):
        if fout[j]:
            continue
        on = False
        sees = False
        for k in range(n):
            if fire_of[k] == j and alive[k]:
                on = True
                if P[k, j] > gamma:
                    sees = True
        if not on:
            continue
        if sees:
            fire_update(j, fc, fa, fb, fth, ofc, ofa, ofb, oth)
        elif nq[j] > 0 or (pp.on and _uavs_find_fire_out(j, fire_of, alive, role, p, fc, fa, fb,
                                                         fth, fp)):
            fout[j] = True
            nq[j] = 0
            for k in range(n):
                if fire_of[k] == j and alive[k]:
                    role[k] = SEARCH
                    fire_of[k] = -1
                    wp[k, 0] = np.nan
                    wp[k, 1] = np.nan
    # detections by searching UAVs
    for k in range(n):
        if role[k] != SEARCH or not alive[k]:
            continue
        for j in range(n_f):
            if P[k, j] > gamma and not fout[j]:
                fire_update(j, fc, fa, fb, fth, ofc, ofa, ofb, oth)
                if np.isnan(fdet[j]):
                    fdet[j] = t
                if fp[DFC_RULES] != 0.0 and not _may_join(_committed(j, fire_of, alive),
                                                          fire_area(j, fa, fb), fp[DFC_FOOTPRINT]):
                    continue                                # rule 1: keep searching
                role[k] = APPROACH
                fire_of[k] = j
                break
    # search: a new waypoint when the current one is reached (or missing)
    for k in range(n):
        if role[k] != SEARCH or not alive[k]:
            continue
        d = math.hypot(p[k, 0] - wp[k, 0], p[k, 1] - wp[k, 1])
        if d < fp[WP_TOL] or np.isnan(d):
            _baseline_waypoint(k, walk, p, v, T, dTdt, P, p_last, wp, rng, fp)
        p_ref[k, 0] = wp[k, 0]
        p_ref[k, 1] = wp[k, 1]
    # dynamic formation control
    th = np.empty(n)
    for j in range(n_f):
        if fout[j] or not np.isfinite(fa[j]):
            continue
        a, b = fa[j], fb[j]
        for k in range(n):
            if role[k] == APPROACH and fire_of[k] == j and alive[k]:
                _approach(k, j, p, P, fc, a, b, fth, gamma, fp, p_ref, role, theta, quen, nq)
        nqj = nq[j]
        if nqj == 0:
            continue
        omega = omega_of(fp[Q_SPEED], a, b)
        for m in range(nqj):
            th[m] = theta[quen[j, m]] % TWO_PI
        gaps = _successor_gaps(th, nqj)
        k_on = nqj
        if fp[DFC_RULES] != 0.0:                            # rule 2: overlapped footprints
            area = fire_area(j, fa, fb)
            n_eff = _effective_sprayers(nqj, area, fp[DFC_FOOTPRINT])
            total = rem[j] + n_eff
            k_on = int(math.floor(total))
            rem[j] = total - k_on
            buf[j] += (1.0 - n_eff / nqj) * fp[DT]
        for m in range(nqj):
            k = quen[j, m]
            th_dot = omega + fp[DFC_GAIN] * (gaps[m] - TWO_PI / nqj)
            theta[k] = (theta[k] + th_dot * fp[DT]) % TWO_PI
            _command_front(k, fc, j, a, b, theta[k], th_dot, fth, p_ref, v_ff, spray)
            spray[k] = m < k_on
    if pp.on:
        cr.policy_command(pol, p_ref, v_ff, spray)


# -- the resource policy's hooks (mscidc.py / baselines.py "resources" sections) -----------------
@njit(cache=True)
def _within_spray_of_front(k, j, p, fc, fa, fb, fth, fp):
    """|d| of vehicle k to fire j's known front within spray range (approach_targets' d)."""
    _, _, d, _ = approach_target(p[k, 0], p[k, 1], fc[j, 0], fc[j, 1], fa[j], fb[j], fth[j])
    return abs(d) <= fp[SPRAY_RANGE]


@njit(cache=True)
def _swarms_find_fire_out(j, bounds, alive, role, fsw, nfs, p, fc, fa, fb, fth, fp, live):
    """MSCIDCPlanner._front_reached_unseen: every quencher may have been away when the fire went
    out; an approacher of its swarms within spray range of the known front that sees nothing
    finds it out."""
    if not np.isfinite(fa[j]):
        return False
    for s in range(nfs[j]):
        nl = _live(bounds, alive, fsw[j, s], live)
        for m in range(nl):
            k = live[m]
            if role[k] == APPROACH and _within_spray_of_front(k, j, p, fc, fa, fb, fth, fp):
                return True
    return False


@njit(cache=True)
def _uavs_find_fire_out(j, fire_of, alive, role, p, fc, fa, fb, fth, fp):
    """IndependentDFCPlanner._front_reached_unseen (the UAVs on fire j)."""
    if not np.isfinite(fa[j]):
        return False
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k] and role[k] == APPROACH and \
                _within_spray_of_front(k, j, p, fc, fa, fb, fth, fp):
            return True
    return False


@njit(cache=True)
def _policy_events(pol, pp, obs, alive, back):
    """ResourcePolicy.update_from(obs), then the planner's alive masked by ``on_duty``; returns
    how many UAVs are back (their indices in ``back``)."""
    t, p, oalive, owater, ofrac, odocked = obs[0], obs[1], obs[9], obs[11], obs[12], obs[13]
    nb = cr.policy_update(pol, pp, t, p, oalive, owater, ofrac, odocked, back)
    cr.on_duty_only(pol, alive)
    return nb


@njit(cache=True)
def _mscidc_resource_events(pol, pp, obs, alive, swarm_of, swarm_fire, fout, role, fire_of, wp,
                            back):
    """MSCIDCPlanner._resource_events and _rejoin: a UAV back rejoins its swarm's task (it
    approaches the swarm's fire while that burns, else searches from a new waypoint)."""
    nb = _policy_events(pol, pp, obs, alive, back)
    for m in range(nb):
        k = back[m]
        j = swarm_fire[swarm_of[k]]
        if j >= 0 and not fout[j]:
            role[k] = APPROACH
            fire_of[k] = j
        else:
            role[k] = SEARCH
            fire_of[k] = -1
        wp[k, 0] = np.nan
        wp[k, 1] = np.nan


@njit(cache=True)
def _dfc_resource_events(pol, pp, obs, alive, fire_of, fout, fa, fb, role, wp, fp):
    """IndependentDFCPlanner._resource_events and _rejoin: a UAV back returns to the fire it
    left while that burns and rule 1 has room for it, else resumes its own search."""
    back = np.empty(alive.shape[0], dtype=np.int64)
    nb = _policy_events(pol, pp, obs, alive, back)
    for m in range(nb):
        k = back[m]
        j = fire_of[k]
        room = j >= 0 and not fout[j] and (
            fp[DFC_RULES] == 0.0 or _may_join(_committed(j, fire_of, alive) - int(alive[k]),
                                              fire_area(j, fa, fb), fp[DFC_FOOTPRINT]))
        if room:
            role[k] = APPROACH
        else:
            role[k] = SEARCH
            fire_of[k] = -1
        wp[k, 0] = np.nan
        wp[k, 1] = np.nan


@njit(cache=True)
def _committed_present(j, pol, oalive, alive, bounds, fsw, nfs):
    """(members committed to fire j: present, away refilling or swapping included; members on
    its front) of the swarms on fire j (MSCIDCPlanner._call_in)."""
    committed = 0
    on_front = 0
    for s in range(nfs[j]):
        i = fsw[j, s]
        for k in range(bounds[i], bounds[i + 1]):
            e = pol.errand[k]
            if oalive[k] and (e == cr.ON_DUTY or e == cr.WATER or e == cr.BATTERY):
                committed += 1
            if alive[k]:
                on_front += 1
    return committed, on_front


@njit(cache=True)
def _nearest_searching_swarm(cx, cy, p, bounds, alive, swarm_fire, live):
    """The searching swarm with a live member whose centre (eq 3) is nearest (cx, cy), or -1."""
    best = -1
    d_best = np.inf
    for i in range(swarm_fire.shape[0]):
        if swarm_fire[i] >= 0:
            continue
        nl = _live(bounds, alive, i, live)
        if nl == 0:
            continue
        sx = 0.0
        sy = 0.0
        for m in range(nl):
            sx += p[live[m], 0]
            sy += p[live[m], 1]
        d = math.hypot(sx / nl - cx, sy / nl - cy)
        if best < 0 or d < d_best:
            best = i
            d_best = d
    return best


@njit(cache=True)
def _call_in(t, p, oalive, pol, pp, bounds, alive, S, F, role, fire_of, fp, live):
    """MSCIDCPlanner._call_in: a fire whose members on the front fell below call_in_below_frac
    of those committed calls in the nearest searching swarm (one per fire per period) while
    N_qs < delta_s."""
    swarm_fire, repel_phi = S[2], S[4]
    fc, fa, fdet, fout, fsw, nfs = F[0], F[1], F[3], F[4], F[7], F[8]
    for j in range(fa.shape[0]):
        if fout[j] or nfs[j] == 0 or not np.isfinite(fa[j]) or nfs[j] >= fp[DELTA_S]:
            continue
        committed, on_front = _committed_present(j, pol, oalive, alive, bounds, fsw, nfs)
        if committed == 0 or on_front >= pp.call_in_frac * committed:
            continue
        i = _nearest_searching_swarm(fc[j, 0], fc[j, 1], p, bounds, alive, swarm_fire, live)
        if i >= 0:
            _join(i, j, t, bounds, role, fire_of, swarm_fire, repel_phi, fdet, fsw, nfs)
