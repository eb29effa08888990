"""The paper's baselines: every UAV searches on its own (no swarm), then mitigates with dynamic
formation control (DFC, ``dfc.py``).  See docs/baselines.md for the reconstruction of OMS-DFC.

Search walks (a new waypoint only when the current one is reached, headings U(0, 2 pi)): Uniform,
Normal, Levy: eq 17's form with the same step length L_s and l ~ U(0, 1), |N(0, 1)| or MSCIDC's
truncated power law; OMS (Harikumar et al., IEEE T-ASE 2019): at each waypoint one of three levels
on the UAV's own sensing, Levy flight without information, Brownian search (legs s_b l, any
heading) near a possible fire, directionally driven Brownian search (heading within +-oms_cone of
the current one) while the reading rises; on the temperature detector (T vs xi, dT/dt > 0;
``baselines.oms_variant = "chemotaxis"``) or on the imager's eq 8 reading P = max_j P_j (P vs
gamma0, P risen since the last waypoint; ``"imager"``).

``dfc_tick`` is one planner period (compiled), ``DFCPlanner`` the planner object around it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner import common as c  # noqa: E402
from mission.planner import resources as res  # noqa: E402
from mission.planner.common import APPROACH, SEARCH, TWO_PI  # noqa: E402
from mission.planner.dfc import formation, may_join  # noqa: E402
from mission.planner.params import PlannerParams, tick_params  # noqa: E402
from mission.planner.search import search_waypoint  # noqa: E402
from mission.planner.walks import brownian_leg, levy_leg, normal_leg, uniform_leg  # noqa: E402
from vehicle_sim.seam import Commands, Observation  # noqa: E402

__all__ = ["WALK_CODES", "dfc_tick", "DFCPlanner"]

WALK_CODES = {"Uniform": 0, "Normal": 1, "Levy": 2, "OMS": 3}
UNIFORM, NORMAL, LEVY, OMS = 0, 1, 2, 3


# The pieces take the arrays they read (common's docstring); the resource policy's hook keeps the
# records: it runs only with [resource_policy], inside its branch.

# -- search --------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _oms_leg(k, v, T, dTdt, P, p_last, psi, rng, tp):
    """OMS's three levels at vehicle k's waypoint: (L_s, l, heading)."""
    if tp.oms_imager:                                   # on the imager's reading P = max_j P_j
        p_k = 0.0
        for j in range(P.shape[1]):
            if j == 0 or P[k, j] > p_k:
                p_k = P[k, j]
        info, rising = not (p_k <= tp.gamma0), p_k > p_last[k]
        p_last[k] = p_k
    else:                                               # on the temperature detector
        info, rising = not (T[k] < tp.xi_k), dTdt[k] > 0.0
    if not info:
        return tp.levy_step_m, levy_leg(rng, tp.levy_mu, tp.levy_max_leg), psi
    l = brownian_leg(rng, tp.brownian_abs)
    if rising:                                          # directionally driven
        phi = c.heading_of(v[k, 0], v[k, 1], psi)
        psi = rng.uniform(phi - tp.oms_cone_rad, phi + tp.oms_cone_rad)
    return tp.brownian_step_m, l, psi


@njit(cache=True, inline="always")
def baseline_waypoint(k, walk, p, v, T, dTdt, P, wp, p_last, rng, tp):
    """Vehicle k's next waypoint: eq 17's form from its own position with its walk's leg."""
    psi = rng.uniform(0.0, TWO_PI)
    if walk == UNIFORM:
        step, l = tp.levy_step_m, uniform_leg(rng)
    elif walk == NORMAL:
        step, l = tp.levy_step_m, normal_leg(rng)
    elif walk == LEVY:
        step, l = tp.levy_step_m, levy_leg(rng, tp.levy_mu, tp.levy_max_leg)
    else:
        step, l, psi = _oms_leg(k, v, T, dTdt, P, p_last, psi, rng, tp)
    wp[k, 0], wp[k, 1] = search_waypoint(p[k, 0], p[k, 1], step, l, psi, tp.width_m,
                                         tp.height_m)


@njit(cache=True, inline="always")
def _search(walk, role, alive, wp, p_last, p, v, T, dTdt, P, rng, tp, p_ref):
    """Every searching UAV flies to its waypoint, a new one when it is reached (or missing)."""
    for k in range(p.shape[0]):
        if role[k] != SEARCH or not alive[k]:
            continue
        d = math.hypot(p[k, 0] - wp[k, 0], p[k, 1] - wp[k, 1])
        if d < tp.waypoint_tolerance_m or np.isnan(d):
            baseline_waypoint(k, walk, p, v, T, dTdt, P, wp, p_last, rng, tp)
        p_ref[k, 0] = wp[k, 0]
        p_ref[k, 1] = wp[k, 1]


# -- fires -----------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def committed(j, fire_of, alive):
    """UAVs approaching or quenching fire j."""
    n = 0
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k]:
            n += 1
    return n


@njit(cache=True, inline="always")
def _fire_out(j, out, nq, fire_of, alive, role, wp):
    out[j] = True
    nq[j] = 0
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k]:
            role[k] = SEARCH
            fire_of[k] = -1
            wp[k] = np.nan


@njit(cache=True, inline="always")
def _detections(t, out, detected_at, known, role, fire_of, alive, P, shown, tp):
    """A searching UAV that sees a burning fire takes it up (rule 1 permitting)."""
    a, b = known[1], known[2]
    for k in range(role.shape[0]):
        if role[k] != SEARCH or not alive[k]:
            continue
        for j in range(out.shape[0]):
            if P[k, j] > tp.gamma and not out[j]:
                c.fire_update(j, known, shown)
                if np.isnan(detected_at[j]):
                    detected_at[j] = t
                if tp.dfc_rules and not may_join(committed(j, fire_of, alive),
                                                 c.fire_area(a[j], b[j]), tp.dfc_footprint_m2):
                    continue                            # rule 1: keep searching
                role[k] = APPROACH
                fire_of[k] = j
                break


@njit(cache=True, inline="always")
def _mitigate(out, quen, nq, known, remainder, buffer, role, fire_of, alive, theta, p, P, tp, W,
              p_ref, v_ff, spray):
    """Approachers fly to the front and join its formation; the formation flies DFC."""
    a = known[1]
    th, gaps, order = W.real[0], W.real[1], W.index[:2]
    for j in range(a.shape[0]):
        if out[j] or not np.isfinite(a[j]):
            continue
        prof = c.profile(j, known)
        for k in range(role.shape[0]):
            if role[k] == APPROACH and fire_of[k] == j and alive[k]:
                c.approach(k, j, p, P, prof, tp, p_ref, role, theta, quen, nq)
        if nq[j] > 0:
            formation(j, quen, nq, theta, prof, remainder, buffer, tp, th, gaps, order, p_ref,
                      v_ff, spray)


# -- the resource policy's hooks (records: they run only in the policy's branch) ------------------
@njit(cache=True, _nrt=False)
def _resource_events(pol, pp, obs, V, F, tp, back):
    """The policy's departures and returns: a UAV back returns to the fire it left while that
    burns and rule 1 has room for it, else resumes its own search."""
    alive, role, fire_of, wp = V.alive, V.role, V.fire_of, V.wp
    nb = res.policy_events(pol, pp, obs, alive, back)
    for m in range(nb):
        k = back[m]
        j = fire_of[k]
        room = j >= 0 and not F.out[j] and (
            not tp.dfc_rules or may_join(committed(j, fire_of, alive) - int(alive[k]),
                                         c.fire_area(F.a[j], F.b[j]), tp.dfc_footprint_m2))
        c.back_on_duty(k, j if room else -1, role, fire_of, wp)


# -- one tick --------------------------------------------------------------------------------------
@njit(cache=True, _nrt=False)
def dfc_tick(V, F, obs, walk, rng, tp, pol, pp, p_ref, v_ff, spray):
    """One planner period of a DFC baseline, writing the commands into p_ref, v_ff, spray;
    ``pol``, ``pp``: the resource policy's state and parameters (``pp.on`` false without
    [resource_policy]).  Compiled without reference counting as ``mscidc_tick``: nothing here
    allocates, ``V.work`` holds the work arrays."""
    role, fire_of, wp, theta, _, _, _, alive, p_last, W = V
    out, nq, quen = F.out, F.nq, F.quen
    p, P = obs.p, obs.P
    known = (F.centre, F.a, F.b, F.theta)                   # the fires' profiles as known ...
    shown = (obs.fire_centre, obs.fire_a, obs.fire_b, obs.fire_theta)   # ... and as reported
    c.begin_tick(alive, obs.alive, p, p_ref, v_ff, spray)
    if pp.on:
        _resource_events(pol, pp, obs, V, F, tp, W.index[1])
    for j in range(nq.shape[0]):          # lost quenchers leave; a fire nobody on it sees is out
        c.drop_lost(j, quen, nq, alive)
        if not out[j] and c.fire_news(j, nq, known, shown, fire_of, alive, role, p, P, tp, pp.on):
            _fire_out(j, out, nq, fire_of, alive, role, wp)
    _detections(obs.t, out, F.detected_at, known, role, fire_of, alive, P, shown, tp)
    _search(walk, role, alive, wp, p_last, p, obs.v, obs.T, obs.dTdt, P, rng, tp, p_ref)
    _mitigate(out, quen, nq, known, F.remainder, F.buffer, role, fire_of, alive, theta, p, P, tp,
              W, p_ref, v_ff, spray)
    if pp.on:
        res.policy_command(pol, p_ref, v_ff, spray)


class DFCPlanner:
    """A baseline as a planner (``step(Observation) -> Commands``): independent UAVs searching
    with ``walk`` (``WALK_CODES``), then DFC; its state in ``common``'s records."""

    compiled_loop = "dfc"

    def __init__(self, params: PlannerParams, walk: str, n: int, rng: np.random.Generator):
        if walk not in WALK_CODES:
            raise ValueError(f"unknown baseline walk {walk!r}; expected one of "
                             f"{tuple(WALK_CODES)}")
        self.prm = params
        self.tp = tick_params(params)
        self.walk = walk
        self.walk_code = WALK_CODES[walk]
        self.method = f"{walk}-DFC"
        self.rng = rng
        self.V = c.vehicles(n)
        self.F = c.fires(params.n_fires, n, 0)
        self.pp = res.policy_params(params.resources)
        self.pol = res.policy_state(n)

    def step(self, obs: Observation) -> Commands:
        cmd = c.commands(obs.n)
        dfc_tick(self.V, self.F, c.seen(obs), self.walk_code, self.rng, self.tp, self.pol,
                 self.pp, cmd.p_ref, cmd.v_ff, cmd.spray)
        return cmd

    @property
    def role(self) -> np.ndarray:
        return self.V.role

    @property
    def fires_remaining(self) -> int:
        return int(np.sum(~self.F.out))

    @property
    def buffer_s(self) -> float:
        """DFC rule 2's buffer time: formation-seconds lost to overlapped footprints."""
        return float(self.F.buffer.sum())

    def phase_counts(self) -> tuple[int, int]:
        q = int(np.sum(self.V.alive & (self.V.role != SEARCH)))
        return int(self.V.alive.sum()) - q, q
