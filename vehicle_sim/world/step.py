"""The world as ``init`` / ``step`` over named records (brax's layout), compiled with numba; the
layout, the optional physics as branches and why: docs/architecture.md, "The world".

    wp = world_params(scenario, physics, n)          WorldParams: constants (a NamedTuple)
    W = init_state(scenario, physics, positions)     WorldState: arrays, stepped in place
    k = world_step(W, k, p_ref, v_ff, spray, rng, wp, obs, wire)    one planner period

``world_tick`` (``wire``: rounded as MAVLink carries it) is the step of the compiled mission loop
and the RL environment; ``core.World`` calls ``world_step`` unrounded.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vehicle_sim.world import _jit_cache  # noqa: F401  (before any @njit: the cache key)
from vehicle_sim.world.ellipse import front_distances_into, signed_distance, to_fire_frame
from vehicle_sim.world.fire import grow_and_quench, quench_rate
from vehicle_sim.world.kinematics import first_order_step, reference_velocity, zoh_gains
from vehicle_sim.world.resources import DOWN, FAILSAFE, FREE, SWAPPING, ACTION_RTL
from vehicle_sim.world.sensors import detection_probability, excess_temperature
from vehicle_sim.world.supply import after_step

__all__ = ["WorldParams", "WorldState", "ResourceParams", "ResourceState", "Sources", "Bases",
           "Growth", "Scratch", "OBS_FIELDS", "world_params", "init_state", "world_step",
           "world_tick", "sense", "f32"]

# the observation arrays the step writes (the seam's Observation fields after t)
OBS_FIELDS = ("p", "v", "T", "dTdt", "P", "fire_centre", "fire_a", "fire_b", "alive",
              "fire_theta", "water_kg", "battery_frac", "docked")


class ResourceParams(NamedTuple):
    """``[water]`` and ``[battery]`` (resources.WaterSpec / BatterySpec) as the rules read them."""
    has_water: bool
    water_rate: float           # W_r, kg/s
    tank_kg: float              # inf without [water]
    hold_water_mps: float       # below this speed inside a source: refilling
    has_battery: bool
    capacity_j: float           # inf without [battery]
    airframe_kg: float          # power model (power.power_w)
    disc_m2: float
    drag_m2: float
    efficiency: float
    avionics_w: float
    rho: float
    hold_battery_mps: float     # below this speed inside a base: swapped
    low_frac: float             # the failsafe's two levels and their actions (ACTION_*)
    low_action: int
    critical_frac: float
    critical_action: int
    land_steps: int             # physics steps of a failsafe landing
    rtl_radius_m: float


class WorldParams(NamedTuple):
    substeps: int
    dt: float                   # physics step, s
    V0: float                   # eqs 5-7
    tau: float
    lam: float
    v_max: float
    R: float                    # eq 2 (the paper's fire)
    r_q: float                  # eqs 9-13
    swath: float
    spray_range: float
    spread_under_spray: bool
    planner_dt: float
    water_rate: float           # W_r, kg/s (water used without [water])
    dT_front: float             # sensors: temperature and eq 8
    ell: float
    sigma_T: float
    sigma_D: float
    sigma: float
    R_sen: float
    gamma: float
    moving: bool                # the wind-driven ellipse
    resources: bool             # [water] or [battery]
    battery_mah: int            # BATTERY_STATUS's pack (0 without [battery])
    res: ResourceParams


class ResourceState(NamedTuple):
    """Per vehicle: tanks, batteries, docked states (``World``'s arrays, stepped in place)."""
    water: np.ndarray           # kg in the tank
    battery: np.ndarray         # J
    docked: np.ndarray          # FREE ... DOWN (int8)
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
    motors_on: np.ndarray       # the battery drains (the SITL clears it on the ground)


class Sources(NamedTuple):
    xy: np.ndarray              # (n_s, 2)
    radius: np.ndarray
    rate: np.ndarray            # kg/s, NaN: a fixed refill time
    time: np.ndarray            # s, NaN: a rate


class Bases(NamedTuple):
    xy: np.ndarray              # (n_b, 2)
    radius: np.ndarray
    steps: np.ndarray           # physics steps of a swap


class Growth(NamedTuple):
    """The fires' growth per wind-schedule entry (fire.FireField.growth_table)."""
    t_s: np.ndarray
    a_rate: np.ndarray          # da/dt
    b_rate: np.ndarray          # db/dt
    c_rate: np.ndarray          # dc/dt, the centre downwind
    phi: np.ndarray             # downwind angle


class Scratch(NamedTuple):
    """The step's work arrays, each written before it is read within one call (allocated once
    with the state, so the step allocates nothing and compiles without reference counts)."""
    nearest_j: np.ndarray       # (n,) the front each sprayer is on (-1: none)
    nearest_t: np.ndarray       # (n,) the parametric angle of its nearest point there
    angles: np.ndarray          # (n,) one fire's sprayers' angles (fire.quench_rate)
    sprayed: np.ndarray         # (n,) who sprays this physics step (with resources)
    st: np.ndarray              # (n,) int8: the resource rules' docked state at the step's start
    speed: np.ndarray           # (n,) |v|
    done: np.ndarray            # (n,) the vehicle's rules have ended this step
    mass: np.ndarray            # (n,) kg on board (the power model's)
    power: np.ndarray           # (n,) W drawn
    dTdt: np.ndarray            # (n,) the noiseless temperature's change per second
    d: np.ndarray               # (n, n_f) signed front distances


class WorldState(NamedTuple):
    p: np.ndarray               # (n, 2) vehicles
    v: np.ndarray
    alive: np.ndarray
    spraying: np.ndarray
    water_used: np.ndarray      # kg (without [water]: W_r per planner period sprayed)
    centres: np.ndarray         # (n_f, 2) fires
    a: np.ndarray
    b: np.ndarray
    theta: np.ndarray
    burning: np.ndarray
    peak: np.ndarray            # burnt area, m^2
    out_time: np.ndarray
    T_clean: np.ndarray         # noiseless temperature at the last reading
    RS: ResourceState
    sources: Sources
    bases: Bases
    wind: Growth
    scratch: Scratch


# -- init ----------------------------------------------------------------------------------------
def _resource_params(scenario, physics) -> ResourceParams:
    ws, bs = scenario.water, scenario.battery
    w_r = physics.quench_rate_m2ps * physics.critical_flow_rate
    water = (ws is not None, w_r, math.inf if ws is None else ws.tank_capacity_kg,
             0.0 if ws is None else ws.hold_speed_mps)
    if bs is None:
        return ResourceParams(*water, False, math.inf, *(0.0,) * 8, 0, 0.0, 0, 0, 0.0)
    land = int(round(physics.altitude_m / bs.land_speed_mps / physics.physics_dt_s))
    return ResourceParams(
        *water, True, bs.capacity_j, bs.airframe_mass_kg, bs.rotor_disc_area_m2,
        bs.drag_area_m2, bs.power_efficiency, bs.avionics_power_w, bs.air_density_kg_per_m3,
        bs.hold_speed_mps, bs.low_frac, bs.low_code, bs.critical_frac, bs.critical_code, land,
        bs.rtl_acceptance_radius_m)


def world_params(scenario, physics, moving: bool) -> WorldParams:
    """The constants of a scenario's world (``moving``: its fire model is the wind's)."""
    prm, bs = physics, scenario.battery
    res = _resource_params(scenario, physics)
    return WorldParams(
        int(prm.substeps), prm.physics_dt_s, prm.cruise_speed_mps, prm.tau_m, prm.lam,
        prm.max_speed_mps, prm.spread_rate_mps, prm.quench_rate_m2ps, prm.spray_swath_m,
        prm.spray_range_m, bool(prm.spread_under_spray), prm.planner_dt_s, res.water_rate,
        prm.front_excess_temperature_k, prm.temperature_decay_length_m,
        prm.temperature_noise_k, prm.dtdt_noise_k_per_s, prm.sigma_m, prm.sensing_radius_m,
        prm.gamma, bool(moving), scenario.water is not None or bs is not None,
        0 if bs is None else int(bs.capacity_mah), res)


def resource_state(n: int, positions: np.ndarray, rp: ResourceParams,
                   water_used: np.ndarray) -> ResourceState:
    """Full tanks and batteries (inf without the table), every vehicle free, home where it
    starts; ``water_used``: the world's own array (one count of the water sprayed)."""
    zeros = [np.zeros(n, dtype=np.int64) for _ in range(6)]
    return ResourceState(
        np.full(n, rp.tank_kg), np.full(n, rp.capacity_j), np.zeros(n, dtype=np.int8),
        zeros[0], np.zeros(n), zeros[1], zeros[2], zeros[3], positions.copy(),
        positions.copy(), zeros[4], zeros[5], np.zeros(n, dtype=np.int64), water_used,
        np.zeros(n, dtype=bool), np.ones(n, dtype=bool))


def _sites(scenario, dt: float) -> tuple[Sources, Bases]:
    """The water sources and battery bases as the kernels' arrays (a refill's rate or time NaN
    where the source gives the other, a swap's time in physics steps); none without the table."""
    ws, bs = scenario.water, scenario.battery
    src = np.array([[s.x_m, s.y_m, s.radius_m, s.refill_rate_kg_per_s, s.refill_time_s]
                    for s in (ws.sources if ws else ())], dtype=float).reshape(-1, 5)
    base = np.array([[b.x_m, b.y_m, b.radius_m, b.swap_time_s]
                     for b in (bs.bases if bs else ())], dtype=float).reshape(-1, 4)
    return (Sources(src[:, :2].copy(), src[:, 2].copy(), src[:, 3].copy(), src[:, 4].copy()),
            Bases(base[:, :2].copy(), base[:, 2].copy(),
                  np.round(base[:, 3] / dt).astype(np.int64)))


def scratch(n: int, n_fires: int) -> Scratch:
    """The step's work arrays for n vehicles and n_fires fires."""
    return Scratch(np.empty(n, dtype=np.int64), np.empty(n), np.empty(n),
                   np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.int8), np.empty(n),
                   np.empty(n, dtype=np.bool_), np.empty(n), np.empty(n), np.empty(n),
                   np.empty((n, n_fires)))


def init_state(scenario, physics, fires, positions: np.ndarray, rp: ResourceParams) -> WorldState:
    """A world at t = 0: the vehicles at ``positions`` at rest, the fires of ``fires``
    (fire.make_fire_field; its arrays are the state's), nothing sprayed."""
    p = np.array(positions, dtype=float).reshape(-1, 2)
    n = p.shape[0]
    sources, bases = _sites(scenario, physics.physics_dt_s)
    water_used = np.zeros(n)
    return WorldState(p, np.zeros((n, 2)), np.ones(n, dtype=bool), np.zeros(n, dtype=bool),
                      water_used, fires.centres, fires.a, fires.b, fires.theta, fires.burning,
                      fires.peak_area, fires.out_time, np.zeros(n),
                      resource_state(n, p, rp, water_used), sources, bases,
                      Growth(*fires.growth_table()), scratch(n, fires.centres.shape[0]))


# -- step ----------------------------------------------------------------------------------------
@njit(cache=True)
def f32(x):
    """A float as MAVLink's float32 fields carry it (round to nearest), back in float64."""
    return float(np.float32(x))


@njit(cache=True, inline="always")
def growth_at(W, wp, t):
    """(da/dt, db/dt, dc/dt, phi, cos phi, sin phi) in force at t: the wind-schedule entry
    (as wind.Wind.at), read once per planner period; the paper's fire grows at R."""
    if not wp.moving:
        return wp.R, wp.R, 0.0, 0.0, 1.0, 0.0
    g = W.wind
    i = 0
    for m in range(g.t_s.shape[0]):
        if g.t_s[m] <= t + 1e-9:
            i = m
    phi = g.phi[i]
    return g.a_rate[i], g.b_rate[i], g.c_rate[i], phi, math.cos(phi), math.sin(phi)


# The whole step, from ``world_tick`` down, allocates nothing (its work arrays are the state's
# ``Scratch``) and is compiled without reference counts (``_nrt=False``); the pieces only the step
# calls have no Python wrappers.  Why, measured: docs/performance.md, "Session 8 (world engineer)".

@njit(cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def move(p, v, alive, spraying, p_ref, v_ff, wp, decay, gain, sprayed, rs):
    """Eqs 5-7 for every vehicle over one physics step.  With resources (``rs``, the
    ResourceState; None on the paper's world, whose compile then drops the branch): a vehicle
    swapping or down does not move; one the failsafe took flies home (RTL) or holds (land), no
    feed-forward, spray off; the others fly the planner's setpoints and spray when free with
    water in the tank (``sprayed``)."""
    if rs is not None:
        docked, water, fs_action, home, hold = rs.docked, rs.water, rs.fs_action, rs.home, rs.hold
    for i in range(p.shape[0]):
        prx, pry, vfx, vfy = p_ref[i, 0], p_ref[i, 1], v_ff[i, 0], v_ff[i, 1]
        if rs is not None:
            st = docked[i]
            sprayed[i] = spraying[i] and alive[i] and st == FREE and water[i] > 0.0
            if alive[i] and (st == SWAPPING or st == DOWN):
                v[i, 0] = 0.0
                v[i, 1] = 0.0
                continue
            if alive[i] and st == FAILSAFE:
                target = home if fs_action[i] == ACTION_RTL else hold
                prx, pry, vfx, vfy = target[i, 0], target[i, 1], 0.0, 0.0
        vrx, vry = 0.0, 0.0                # a lost vehicle has v_r = 0
        if alive[i]:
            vrx, vry = reference_velocity(p[i, 0], p[i, 1], prx, pry, vfx, vfy, wp.V0, wp.tau,
                                          wp.v_max)
        p[i, 0], p[i, 1], v[i, 0], v[i, 1] = first_order_step(p[i, 0], p[i, 1], v[i, 0],
                                                              v[i, 1], vrx, vry, wp.dt, decay,
                                                              gain)


@njit(cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def nearest_fronts(p, alive, fires, sprayed, spray_range, nearest_j, nearest_t):
    """Which front each sprayer is on (the nearest within ``spray_range``; -1: none) and the
    parametric angle of its nearest point there; True if any sprayer is on a front."""
    centres, a, b, theta, burning = fires[0], fires[1], fires[2], fires[3], fires[4]
    found = False
    for i in range(p.shape[0]):
        nearest_j[i] = -1
        if not (sprayed[i] and alive[i]):
            continue
        best = spray_range
        for j in range(centres.shape[0]):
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
            u, w = to_fire_frame(dx, dy, theta[j])
            d, t = signed_distance(u, w, a[j], b[j])
            if abs(d) <= best:
                best = abs(d)
                nearest_j[i] = j
                nearest_t[i] = t
                found = True
    return found


@njit(cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def fires_step(p, alive, fires, sprayed, k, wp, growth, scratch):
    """One physics step of every burning fire (``fires``: the WorldState's fire arrays, centres
    to out_time): the quench of the sprayers on its front (eqs 9-13), its spread (eq 2 or the
    wind-driven ellipse), ending at step k."""
    nearest_j, nearest_t, angles = scratch
    centres, a, b, theta, burning, peak, out_time = fires
    any_spray = nearest_fronts(p, alive, fires, sprayed, wp.spray_range, nearest_j, nearest_t)
    for j in range(centres.shape[0]):
        if not burning[j]:
            continue
        q = 0.0
        if any_spray:
            q = quench_rate(j, nearest_j, nearest_t, angles, a[j], b[j], wp.r_q, wp.swath)
        grow_and_quench(j, q, k * wp.dt, wp.dt, growth, wp.spread_under_spray, wp.moving,
                        centres, a, b, theta, burning, peak, out_time)


@njit(cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def advance(W, k, p_ref, v_ff, wp, rs):
    """``substeps`` physics steps with the commands held (zero-order hold); returns the new step
    count.  Per step: the vehicles move, the fires step, the resource rules (``rs``: W.RS with
    resources, None without; numba prunes ``rs is not None`` branches on a None argument, so the
    paper's world is this same source compiled without them)."""
    n = W.p.shape[0]
    decay, gain = zoh_gains(wp.lam, wp.dt)
    growth = growth_at(W, wp, k * wp.dt)
    X = W.scratch
    scratch = (X.nearest_j, X.nearest_t, X.angles)
    p, v, alive, spraying = W.p, W.v, W.alive, W.spraying
    fires = (W.centres, W.a, W.b, W.theta, W.burning, W.peak, W.out_time)
    sprayed = X.sprayed if rs is not None else spraying
    for _ in range(wp.substeps):
        move(p, v, alive, spraying, p_ref, v_ff, wp, decay, gain, sprayed, rs)
        k += 1
        fires_step(p, alive, fires, sprayed, k, wp, growth, scratch)
        if rs is not None:
            after_step(p, v, spraying, sprayed, alive, rs, wp.res, wp.dt, W.sources, W.bases, X)
    if rs is not None:
        for i in range(n):                 # who sprayed in the last physics step
            spraying[i] = sprayed[i]
    return k


@njit(cache=True, inline="always")
def _temperature(W, wp, first):
    """The noiseless excess temperature at each vehicle (summed over the fires, into
    ``T_clean``) and its change per second since the last reading (0 at the ``first``), from the
    (n, n_f) signed front distances (``W.scratch.d``)."""
    T_clean, d, dTdt = W.T_clean, W.scratch.d, W.scratch.dTdt
    front_distances_into(W.p, W.centres, W.a, W.b, W.theta, W.burning, d)
    for k in range(d.shape[0]):
        T = 0.0
        for j in range(d.shape[1]):
            T += excess_temperature(d[k, j], wp.dT_front, wp.ell)
        dTdt[k] = 0.0 if first else (T - T_clean[k]) / wp.planner_dt
        T_clean[k] = T


@njit(cache=True)
def _wired(x, wire):
    """x as MAVLink's float32 fields carry it with ``wire`` (seam.wire_observation), else x."""
    return f32(x) if wire else x


@njit(cache=True, inline="always")
def _readings(W, rng, wp, wire, obs):
    """Sensor noise (every T draw, then every dT/dt draw), eq 8 and the profiles of the fires
    some vehicle sees (NaN for the others)."""
    T, dTdt, P, fc, fa, fb, theta_o = obs[2], obs[3], obs[4], obs[5], obs[6], obs[7], obs[9]
    T_clean, alive, centres, a, b, theta = W.T_clean, W.alive, W.centres, W.a, W.b, W.theta
    d, dTdt_clean = W.scratch.d, W.scratch.dTdt
    n, nf = d.shape
    for k in range(n):
        T[k] = _wired(T_clean[k] + rng.normal(0.0, wp.sigma_T) if wp.sigma_T else T_clean[k],
                      wire)
    for k in range(n):
        dTdt[k] = _wired(dTdt_clean[k] + rng.normal(0.0, wp.sigma_D) if wp.sigma_D
                         else dTdt_clean[k], wire)
    for j in range(nf):
        seen = False
        for k in range(n):
            pk = detection_probability(d[k, j], wp.sigma, wp.R_sen) if alive[k] else 0.0
            P[k, j] = _wired(pk, wire)
            seen = seen or pk > wp.gamma
        fc[j, 0] = _wired(centres[j, 0], wire) if seen else np.nan
        fc[j, 1] = _wired(centres[j, 1], wire) if seen else np.nan
        fa[j] = _wired(a[j], wire) if seen else np.nan
        fb[j] = _wired(b[j], wire) if seen else np.nan
        theta_o[j] = _wired(theta[j], wire) if seen else np.nan


@njit(cache=True, inline="always")
def _own_state(W, wp, wire, obs):
    """Positions, velocities, liveness and (with resources) tank, charge and docked state; on
    the wire the tank in whole mL, the charge in whole mAh consumed (truncated)."""
    p_o, v_o, alive_o, water_o, frac_o, docked_o = obs[0], obs[1], obs[8], obs[10], obs[11], obs[12]
    p, v, alive = W.p, W.v, W.alive
    water, battery, docked = W.RS.water, W.RS.battery, W.RS.docked
    cap = float(wp.battery_mah)
    for k in range(p.shape[0]):
        for c in range(2):
            p_o[k, c] = _wired(p[k, c], wire)
            v_o[k, c] = _wired(v[k, c], wire)
        alive_o[k] = alive[k]
        if not wp.resources:
            continue
        frac = battery[k] / wp.res.capacity_j
        water_o[k] = np.rint(water[k] * 1000.0) / 1000.0 if wire else water[k]
        if wire:
            frac = (cap - np.trunc(cap * (1.0 - frac))) / cap if wp.battery_mah > 0 else 1.0
        frac_o[k] = frac
        docked_o[k] = docked[k]


# The compiled callers pass ``first`` and ``wire`` as run-time bools (``bool(True)``), as the
# Python callers do: one compile of each function, not one per literal (docs/performance.md).

@njit(cache=True, _nrt=False)
def sense(W, rng, wp, first, wire, obs):
    """The sensors after a planner period into the observation arrays (``OBS_FIELDS``):
    temperature (dT/dt: its change since the last reading, 0 at the ``first``), eq 8, the fires
    seen, the vehicles' own state."""
    _temperature(W, wp, first)
    _readings(W, rng, wp, wire, obs)
    _own_state(W, wp, wire, obs)


@njit(cache=True, _nrt=False)
def world_step(W, k, p_ref, v_ff, spray, rng, wp, obs, wire):
    """One planner period: the commands (``spray`` of the vehicles alive; rounded to float32 in
    place with ``wire``) held over ``advance``, the water used without [water], then ``sense``.
    Returns the new physics step count."""
    spraying, alive, water_used = W.spraying, W.alive, W.water_used
    for i in range(spraying.shape[0]):
        spraying[i] = spray[i] and alive[i]
        if wire:                                     # seam.wire_commands
            p_ref[i, 0] = f32(p_ref[i, 0])
            p_ref[i, 1] = f32(p_ref[i, 1])
            v_ff[i, 0] = f32(v_ff[i, 0])
            v_ff[i, 1] = f32(v_ff[i, 1])
    if wp.resources:
        k = advance(W, k, p_ref, v_ff, wp, W.RS)
    else:
        k = advance(W, k, p_ref, v_ff, wp, None)
        for i in range(spraying.shape[0]):
            water_used[i] += (1.0 if spraying[i] else 0.0) * wp.planner_dt * wp.water_rate
    sense(W, rng, wp, bool(False), wire, obs)      # run-time bools (the note above sense)
    return k


@njit(cache=True, _nrt=False)
def world_tick(W, k_step, p_ref, v_ff, spray, rng, wp, obs_arrays):
    """``wire_observation(World.step(wire_commands(cmd)))`` in one call, into the observation
    arrays; returns the new step count (the compiled mission loop's and the env's world tick)."""
    return world_step(W, k_step, p_ref, v_ff, spray, rng, wp, obs_arrays, bool(True))
