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
              swarm_fire, replan, repel_phi, dest (S, 2), leader ("leader" member waypoints)
    fires     centre (n_f, 2), a, b, detected_at, out, quen (n_f, n) + nq (quenchers in joining
              order), fsw (n_f, S) + nfs (swarms on the fire in joining order)
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from vehicle_sim.world._kernels import signed_distance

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
def fire_update(j, fc, fa, fb, ofc, ofa, ofb):
    """FireKnowledge.update: take the reported profile if one is reported."""
    if np.isfinite(ofa[j]):
        fc[j, 0] = ofc[j, 0]
        fc[j, 1] = ofc[j, 1]
        fa[j] = ofa[j]
        fb[j] = ofb[j]


@njit(cache=True)
def fire_area(j, fa, fb):
    return math.pi * fa[j] * fb[j] if np.isfinite(fa[j]) else 0.0


@njit(cache=True)
def approach_target(px, py, cx, cy, a, b):
    """common.approach_targets for one vehicle: (target x, target y, distance, angle)."""
    d, t = signed_distance(px - cx, py - cy, a, b)
    return cx + a * math.cos(t), cy + b * math.sin(t), d, t


@njit(cache=True)
def front_point(cx, cy, a, b, th, th_dot):
    """mitigation.front_waypoint (eq 21) for one angle: (px, py, vx, vy)."""
    c = math.cos(th)
    s = math.sin(th)
    return cx + a * c, cy + b * s, -a * s * th_dot, b * c * th_dot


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
def _command_front(k, fc, j, a, b, th, th_dot, p_ref, v_ff, spray):
    """Fly vehicle k to the front waypoint at angle th with its feed-forward, spraying (eq 21)."""
    px, py, vx, vy = front_point(fc[j, 0], fc[j, 1], a, b, th, th_dot)
    p_ref[k, 0] = px
    p_ref[k, 1] = py
    v_ff[k, 0] = vx
    v_ff[k, 1] = vy
    spray[k] = True


@njit(cache=True)
def _approach(k, j, p, P, fc, a, b, gamma, fp, p_ref, role, theta, quen, nq):
    """Vehicle k approaching fire j: fly to the nearest front point; on arrival (within spray
    range and seeing the fire) it becomes a quencher at that angle, last in joining order."""
    tx, ty, d, tk = approach_target(p[k, 0], p[k, 1], fc[j, 0], fc[j, 1], a, b)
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
    repel_phi[i] = np.nan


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
    repel_phi[i] = np.nan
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
def mscidc_tick(V, S, F, obs, rng, fp, p_ref, v_ff, spray):
    """One tick of MSCIDCPlanner.step, writing the commands into p_ref, v_ff, spray."""
    role, fire_of, wp, theta, theta_r, mu, sector, alive = V
    bounds, swarm_of, swarm_fire, replan, repel_phi, dest, leader = S
    fc, fa, fb, fdet, fout, quen, nq, fsw, nfs = F
    t, p, v, T, dTdt, P, ofc, ofa, ofb, oalive = obs
    n = p.shape[0]
    n_s = swarm_fire.shape[0]
    n_f = fa.shape[0]
    gamma, gamma0 = fp[GAMMA], fp[GAMMA0]
    live = np.empty(n, dtype=np.int64)
    _begin_tick(alive, oalive, p, p_ref, v_ff, spray)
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
            fire_update(j, fc, fa, fb, ofc, ofa, ofb)
        elif nq[j] > 0:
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
                    fire_update(j, fc, fa, fb, ofc, ofa, ofb)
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
                if _approach(k, j, p, P, fc, a, b, gamma, fp, p_ref, role, theta, quen, nq):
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
            _command_front(k, fc, j, a, b, theta[k], th_dot, p_ref, v_ff, spray)   # eq 21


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
def dfc_tick(V, F, obs, walk, rng, fp, p_ref, v_ff, spray):
    """One tick of IndependentDFCPlanner.step."""
    role, fire_of, wp, theta, alive, p_last = V
    fc, fa, fb, fdet, fout, quen, nq, rem, buf = F
    t, p, v, T, dTdt, P, ofc, ofa, ofb, oalive = obs
    n = p.shape[0]
    n_f = fa.shape[0]
    gamma = fp[GAMMA]
    _begin_tick(alive, oalive, p, p_ref, v_ff, spray)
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
            fire_update(j, fc, fa, fb, ofc, ofa, ofb)
        elif nq[j] > 0:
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
                fire_update(j, fc, fa, fb, ofc, ofa, ofb)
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
                _approach(k, j, p, P, fc, a, b, gamma, fp, p_ref, role, theta, quen, nq)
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
            _command_front(k, fc, j, a, b, theta[k], th_dot, p_ref, v_ff, spray)
            spray[k] = m < k_on
