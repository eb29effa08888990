"""What MSCIDC and the baselines share: the roles, the planner's records, its knowledge of the
fires, the approach to a front and the commands of a tick.

Every planner function is compiled (numba ``@njit``; plain Python under ``NUMBA_DISABLE_JIT=1``).
Its state lives in named records of arrays mutated in place (brax's ``init``/``step`` split: a
constructor builds the record once, the tick steps it); both planners use the same record types,
so a shared piece is compiled once.  Every piece takes the arrays it reads, not the records, and
is ``@njit(inline="always")`` where it runs per swarm, fire or member; the steps of Algorithm 1
and a replan's waypoint draws (``search.swarm_waypoints`` and its kin) are ordinary calls (an
inlined function's IR is copied into every call site: compile time).  The ticks (``mscidc_tick``,
``dfc_tick``) and those steps are compiled ``_nrt=False``, without reference counting: they
allocate nothing (their work arrays are ``Vehicles.work``).  Why, measured: docs/performance.md,
session 8.  Called from Python, a piece compiles on its own.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)

from mission.planner.mitigation import front_point  # noqa: E402
from vehicle_sim.seam import Commands, Observation  # noqa: E402
from vehicle_sim.world._kernels import signed_distance, to_fire_frame  # noqa: E402

__all__ = ["SEARCH", "APPROACH", "QUENCH", "TWO_PI", "Vehicles", "Fires", "Seen", "vehicles",
           "fires", "seen", "commands", "Work", "stable_order", "heading_of", "fire_update",
           "fire_area", "approach_target", "fire_news", "approach", "back_on_duty", "begin_tick",
           "drop_lost", "command_front", "profile", "to_waypoint", "reached"]

SEARCH, APPROACH, QUENCH = 0, 1, 2
TWO_PI = 2.0 * math.pi
_RUN = 16             # stable_order's insertion-sorted runs


class Work(NamedTuple):
    """The tick's work arrays, allocated with the planner's records (``Vehicles.work``) so that a
    tick allocates nothing and runs without reference counts (``@njit(_nrt=False)``)."""
    index: np.ndarray       # (4, n) int64: live members, members due, a sort's order, its buffer
    real: np.ndarray        # (4, n) float64: sort keys, then a swarm's waypoint draws (3 rows)


class Vehicles(NamedTuple):
    role: np.ndarray        # SEARCH, APPROACH, QUENCH
    fire_of: np.ndarray     # the fire approached or quenched, -1
    wp: np.ndarray          # (n, 2) search waypoint, NaN for none
    theta: np.ndarray       # parametric angle on the front (eq 21)
    theta_r: np.ndarray     # eq 19's reference angle (MSCIDC)
    mu: np.ndarray          # eq 20's direction (MSCIDC)
    sector: np.ndarray      # eq 18's sector index (MSCIDC)
    alive: np.ndarray       # answering (and on duty) this tick
    p_last: np.ndarray      # OMS on the imager: the reading at the last waypoint
    work: "Work"            # the tick's work arrays (no state: written before read each tick)


class Fires(NamedTuple):
    """What the planner knows of the fires, one row per fire (from its own vehicles' imagers)."""
    centre: np.ndarray
    a: np.ndarray
    b: np.ndarray
    theta: np.ndarray       # orientation of semi-axis a (wind-driven fires)
    detected_at: np.ndarray
    out: np.ndarray         # declared out by the planner
    quen: np.ndarray        # (n_f, n) quenchers, in joining order; nq of them
    nq: np.ndarray
    fsw: np.ndarray         # (n_f, S) swarms on the fire, in joining order; nfs of them
    nfs: np.ndarray
    remainder: np.ndarray   # DFC rule 2: the running remainder of sprayers on burning fuel
    buffer: np.ndarray      # DFC rule 2: formation-seconds lost to overlapped footprints


# The seam's Observation (vehicle_sim.seam) as the compiled tick takes it (``seen``)
Seen = NamedTuple("Seen", [(f.name, f.type) for f in fields(Observation)])


def vehicles(n: int) -> Vehicles:
    return Vehicles(np.full(n, SEARCH, dtype=np.int64), np.full(n, -1, dtype=np.int64),
                    np.full((n, 2), np.nan), np.zeros(n), np.zeros(n), np.ones(n),
                    np.full(n, -1, dtype=np.int64), np.ones(n, dtype=np.bool_), np.zeros(n),
                    Work(np.zeros((4, n), dtype=np.int64), np.zeros((4, n))))


def fires(n_f: int, n: int, n_s: int) -> Fires:
    return Fires(np.full((n_f, 2), np.nan), np.full(n_f, np.nan), np.full(n_f, np.nan),
                 np.zeros(n_f), np.full(n_f, np.nan), np.zeros(n_f, dtype=np.bool_),
                 np.zeros((n_f, n), dtype=np.int64), np.zeros(n_f, dtype=np.int64),
                 np.zeros((n_f, max(n_s, 1)), dtype=np.int64), np.zeros(n_f, dtype=np.int64),
                 np.zeros(n_f), np.zeros(n_f))


def seen(obs: Observation) -> Seen:
    """An Observation as the tick takes it (contiguous float64 / bool arrays), the seam's
    optional fields filled with what None means: orientation 0 (the paper's fires), an
    unlimited tank (inf) and battery (1.0), docked 0 (free)."""
    f = np.ascontiguousarray
    n, n_f = obs.n, obs.fire_a.shape[0]
    theta = np.zeros(n_f) if obs.fire_theta is None else f(obs.fire_theta, dtype=float)
    water = np.full(n, np.inf) if obs.water_kg is None else f(obs.water_kg, dtype=float)
    frac = np.ones(n) if obs.battery_frac is None else f(obs.battery_frac, dtype=float)
    docked = np.zeros(n, np.int8) if obs.docked is None else f(obs.docked, dtype=np.int8)
    return Seen(float(obs.t), f(obs.p, dtype=float), f(obs.v, dtype=float),
                f(obs.T, dtype=float), f(obs.dTdt, dtype=float), f(obs.P, dtype=float),
                f(obs.fire_centre, dtype=float), f(obs.fire_a, dtype=float),
                f(obs.fire_b, dtype=float), f(obs.alive, dtype=bool), theta, water, frac, docked)


@njit(cache=True, inline="always")
def stable_order(keys, n, order, buf):
    """``order[:n]`` = np.argsort(keys[:n], kind="stable") (NaN last, equal keys in index
    order), through ``buf`` (n ints): it allocates nothing, and a stable sort's order is unique.
    Up to ``_RUN`` keys (a fire's few quenchers) an insertion sort, inlined; beyond, a call."""
    if n <= _RUN:
        _insertion_sort(keys, 0, n, order)
    else:
        _merge_sort(keys, n, order, buf)


@njit(cache=True, _nrt=False)
def _merge_sort(keys, n, order, buf):
    """``stable_order`` in O(n log n): insertion sorts of runs of ``_RUN``, then bottom-up merges
    through ``buf``."""
    for lo in range(0, n, _RUN):
        _insertion_sort(keys, lo, min(lo + _RUN, n), order)
    src, dst = order, buf
    in_buf = False
    width = _RUN
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            a, b = lo, mid
            for m in range(lo, hi):
                if b < hi and (a >= mid or _before(keys[src[b]], keys[src[a]])):
                    dst[m] = src[b]
                    b += 1
                else:
                    dst[m] = src[a]
                    a += 1
        src, dst = dst, src
        in_buf = not in_buf
        width *= 2
    if in_buf:
        for m in range(n):
            order[m] = buf[m]


@njit(cache=True, inline="always")
def _insertion_sort(keys, lo, hi, order):
    """``order[lo:hi]`` = lo .. hi - 1 in ``stable_order``'s order of their keys."""
    for m in range(lo, hi):
        q = m
        while q > lo and _before(keys[m], keys[order[q - 1]]):
            order[q] = order[q - 1]
            q -= 1
        order[q] = m


@njit(cache=True, inline="always")
def _before(x, y):
    """x sorts strictly before y in NumPy's order (NaN after every number)."""
    return x < y or (y != y and x == x)


def commands(n: int) -> Commands:
    """The arrays a tick writes its commands into."""
    return Commands(p_ref=np.empty((n, 2)), v_ff=np.empty((n, 2)), spray=np.empty(n, dtype=bool))


@njit(cache=True, inline="always")
def heading_of(vx, vy, fallback):
    """Direction of a velocity vector, or ``fallback`` when the vehicle is (nearly) still."""
    if vx * vx + vy * vy < 1.0:
        return fallback
    return math.atan2(vy, vx)


@njit(cache=True, inline="always")
def fire_update(j, known, shown):
    """Take fire j's reported profile (and orientation), if one is reported: ``known`` the
    Fires' (centre, a, b, theta), ``shown`` the Seen's (fire_centre, fire_a, fire_b,
    fire_theta)."""
    centre, a, b, theta = known
    seen_centre, seen_a, seen_b, seen_theta = shown
    if np.isfinite(seen_a[j]):
        centre[j, 0] = seen_centre[j, 0]
        centre[j, 1] = seen_centre[j, 1]
        a[j] = seen_a[j]
        b[j] = seen_b[j]
        theta[j] = seen_theta[j]


@njit(cache=True, inline="always")
def fire_area(a, b):
    """A_f of a known profile of semi-axes a, b (0 for a fire not seen yet, a NaN)."""
    return math.pi * a * b if np.isfinite(a) else 0.0


@njit(cache=True, inline="always")
def approach_target(px, py, cx, cy, a, b, theta_f):
    """The nearest front point of a known profile: (target x, target y, signed distance,
    parametric angle); on a fire of orientation theta_f the query in the fire's frame and the
    target back (vehicle_sim.world.ellipse), theta_f = 0 exactly the paper's axis-aligned form."""
    u, w = to_fire_frame(px - cx, py - cy, theta_f)
    d, t = signed_distance(u, w, a, b)
    if theta_f == 0.0:
        return cx + a * math.cos(t), cy + b * math.sin(t), d, t
    fu = a * math.cos(t)
    fw = b * math.sin(t)
    c = math.cos(theta_f)
    s = math.sin(theta_f)
    return cx + (c * fu - s * fw), cy + (s * fu + c * fw), d, t


@njit(cache=True, inline="always")
def fire_news(j, nq, known, shown, fire_of, alive, role, p, P, tp, policy_on):
    """What the live UAVs on fire j (``fire_of``; in MSCIDC always their swarm's fire) tell of
    it: its reported profile (``fire_update``) when one of them sees it (P > gamma); when none
    does, True (it is out) if it has quenchers or, with the resource policy, an approacher within
    spray range of its known front (every quencher may have been away when it went out)."""
    sees = False
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k] and P[k, j] > tp.gamma:
            sees = True
    if sees:
        fire_update(j, known, shown)
        return False
    if nq[j] > 0:                           # its quenchers (live: drop_lost ran) see nothing
        return True
    if not policy_on or not np.isfinite(known[1][j]):
        return False
    cx, cy, a, b, theta_f = profile(j, known)
    for k in range(fire_of.shape[0]):
        if fire_of[k] == j and alive[k] and role[k] == APPROACH:
            _, _, d, _ = approach_target(p[k, 0], p[k, 1], cx, cy, a, b, theta_f)
            if abs(d) <= tp.spray_range_m:
                return True
    return False


@njit(cache=True, inline="always")
def approach(k, j, p, P, prof, tp, p_ref, role, theta, quen, nq):
    """Vehicle k approaching fire j (``prof``: its ``profile``) flies to the nearest front point;
    arrived there (within spray range and seeing the fire), it is a quencher at that parametric
    angle, last in joining order.  Returns whether it arrived."""
    cx, cy, a, b, theta_f = prof
    tx, ty, d, tk = approach_target(p[k, 0], p[k, 1], cx, cy, a, b, theta_f)
    p_ref[k, 0] = tx
    p_ref[k, 1] = ty
    if not (abs(d) <= tp.spray_range_m and P[k, j] > tp.gamma):
        return False
    role[k] = QUENCH
    theta[k] = tk
    quen[j, nq[j]] = k
    nq[j] += 1
    return True


@njit(cache=True, inline="always")
def back_on_duty(k, j, role, fire_of, wp):
    """UAV k, back from a resource errand, approaches fire j, or searches when j is -1; from a
    new waypoint either way."""
    role[k] = APPROACH if j >= 0 else SEARCH
    fire_of[k] = j
    wp[k] = np.nan


@njit(cache=True, inline="always")
def begin_tick(alive, seen_alive, p, p_ref, v_ff, spray):
    """Liveness from the link (Vehicles.alive from Seen.alive); the empty commands (hold
    position, no feed-forward, no spray)."""
    for k in range(p.shape[0]):
        alive[k] = seen_alive[k]
        p_ref[k, 0] = p[k, 0]
        p_ref[k, 1] = p[k, 1]
        v_ff[k, 0] = 0.0
        v_ff[k, 1] = 0.0
        spray[k] = False


@njit(cache=True, inline="always")
def drop_lost(j, quen, nq, alive):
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


@njit(cache=True, inline="always")
def profile(j, known):
    """Fire j's known profile (``known``: the Fires' (centre, a, b, theta)) as floats
    (cx, cy, a, b, theta_f), read once per fire: the per-vehicle pieces then take no array."""
    centre, a, b, theta = known
    return centre[j, 0], centre[j, 1], a[j], b[j], theta[j]


@njit(cache=True, inline="always")
def command_front(k, prof, th, th_dot, p_ref, v_ff, spray):
    """Fly vehicle k to the front (``prof``: its fire's ``profile``) waypoint at angle th with
    its feed-forward, spraying (eq 21)."""
    cx, cy, a, b, theta_f = prof
    px, py, vx, vy = front_point(cx, cy, a, b, th, th_dot, theta_f)
    p_ref[k, 0] = px
    p_ref[k, 1] = py
    v_ff[k, 0] = vx
    v_ff[k, 1] = vy
    spray[k] = True


@njit(cache=True, inline="always")
def to_waypoint(p, wp, k):
    """Vehicle k's distance to its waypoint (NaN without one)."""
    gx = p[k, 0] - wp[k, 0]
    gy = p[k, 1] - wp[k, 1]
    return math.sqrt(gx * gx + gy * gy)


@njit(cache=True, inline="always")
def reached(p, wp, k, tol):
    """Vehicle k is within ``tol`` of its waypoint, or has none (NaN)."""
    return not (to_waypoint(p, wp, k) >= tol)
