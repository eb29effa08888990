"""One mission in-process: the planner and the world joined by direct calls (the in-process link).

Seeding: ``SeedSequence(seed)`` spawns three independent streams, for the initial positions, the
planner and the sensor noise, so the same seed gives the same mission byte for byte, and two
methods flown with the same seed share the sensor-noise stream (common random numbers).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from mission.link import engine
from mission.link.engine import detect_fires
from mission.planner.factory import build_planner, initial_positions
from mission.planner.params import PlannerParams
from mission.planner.protocol import phase_counts_of, roles_of
from mission.planner.registry import PlannerSpec, resolve
from mission.planner.swarm import swarms
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario import Scenario, ScenarioError
from vehicle_sim.seam import (Observation, wire_battery_frac, wire_commands, wire_observation,
                              wire_water_kg)
from vehicle_sim.scenario.seeding import mission_streams
from vehicle_sim.world.core import World
from vehicle_sim.world.fire import fire_expansion_ratio

__all__ = ["FireResult", "MissionResult", "run_mission", "mission_streams", "MissionSetup",
           "observation_of", "mission_result", "planner_totals", "resource_totals",
           "REPULSION_KEYS"]


@dataclass
class FireResult:
    index: int
    centre_m: list[float]
    initial_area_m2: float
    detection_time_s: float | None
    extinction_time_s: float | None
    burnt_area_m2: float


REPULSION_KEYS = ("repulsions", "repulsion_legs", "repulsion_time_s")


@dataclass
class MissionResult:
    method: str
    swarm_sizes: list[int]
    seed: int
    completed: bool
    detection_time_s: float | None
    mission_time_s: float | None
    fer: float
    burnt_area_m2: float
    initial_area_m2: float
    sim_time_s: float
    fires: list[FireResult]
    timeline: dict[str, list] | None = field(default=None, repr=False)
    # DFC rule 2's buffer time (baselines.dfc_rules = "oms"): formation-seconds lost to
    # re-quenching overlapped footprints; 0 for MSCIDC and without the rules
    dfc_buffer_s: float = 0.0
    # Resources (issue 14; 0 and None without [water] / [battery]): completed refills and battery
    # swaps, vehicles the autopilot's failsafe took or that went down (docked 3 or 4 at the end)
    refills: int = 0
    swaps: int = 0
    lost_to_failsafe: int = 0
    vehicles: list[dict] | None = None     # per vehicle: refills, swaps, failsafes, docked, ...
    # MSCIDC's global regulative repulsion (issue 22; None for a planner without it): repulsions
    # begun, repulsion legs flown to their waypoint, swarm-seconds spent on a repulsion leg
    repulsions: int | None = None
    repulsion_legs: int | None = None
    repulsion_time_s: float | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        if self.timeline is None:
            d.pop("timeline")
        if self.repulsions is None:         # a planner without repulsion: the dict of before
            for k in REPULSION_KEYS:
                d.pop(k)
        if self.vehicles is None:           # without resources: the dict of before issue 14
            for k in ("refills", "swaps", "lost_to_failsafe", "vehicles"):
                d.pop(k)
        return d

    @property
    def resources_on(self) -> bool:
        return self.vehicles is not None


@dataclass
class MissionSetup:
    """Everything a link needs to start one mission (shared by the in-process and SITL runs)."""
    scenario: Scenario
    physics: PhysicsParams
    planner_params: PlannerParams
    method: str
    swarm_sizes: list[int]
    seed: int
    planner: PlannerSpec                   # ``method`` resolved (``mission.planner.registry``)

    @classmethod
    def build(cls, scenario: Scenario, method: str, swarm_sizes: list[int] | None, seed: int):
        """``method``: a registered planner name or ``module:Class`` (``mission.planner.registry``);
        a bad one fails here, before any flight, with a ``ValueError`` naming it."""
        spec = resolve(method)
        physics = PhysicsParams.from_scenario(scenario)
        pp = PlannerParams.from_scenario(scenario, physics)
        fleet = scenario.section("fleet")
        if swarm_sizes is None:
            swarm_sizes = fleet.int_list("table3_swarms")
        if not spec.swarms:                 # independent UAVs, the baselines' way
            swarm_sizes = [sum(swarm_sizes)]
        baseline_start(scenario)            # a bad value fails here, before any flight
        return cls(scenario, physics, pp, method, list(swarm_sizes), int(seed), spec)

    def start(self):
        """(planner, initial positions, sensor-noise generator) for this seed."""
        rng_init, rng_plan, rng_sense = mission_streams(self.seed)
        fleet = self.scenario.section("fleet")
        margin = fleet.float("start_margin_m", lo=0.0)
        # placement: a planner flying swarms starts as MSCIDC's swarms, any other as the baselines
        placed, sizes = ("MSCIDC" if self.planner.swarms else self.method), self.swarm_sizes
        if placed != "MSCIDC" and baseline_start(self.scenario) == "swarm_sites":
            # the baselines' UAVs take off where MSCIDC's swarms would for this seed
            placed, sizes = "MSCIDC", fleet.int_list("table3_swarms")
        p0 = initial_positions(placed, sizes, self.planner_params, margin, rng_init)
        planner = build_planner(self.planner, self.planner_params, self.swarm_sizes, rng_plan)
        return planner, p0, rng_sense


BASELINE_STARTS = ("independent", "swarm_sites")


def baseline_start(scenario: Scenario) -> str:
    """``fleet.baseline_start``: "independent" (default: every baseline UAV uniform in the area)
    or "swarm_sites" (the baselines' UAVs start at the positions MSCIDC's Table III swarms get
    for the same seed: the same launch sites for every method)."""
    fleet = scenario.section("fleet")
    value = fleet.str("baseline_start", "independent")
    if value not in BASELINE_STARTS:
        raise ScenarioError(f"{scenario.path}: [fleet] baseline_start: expected one of "
                            f"{', '.join(BASELINE_STARTS)}, got {value!r}")
    return value


def run_mission(scenario: Scenario, method: str, swarm_sizes: list[int] | None = None,
                seed: int = 1, *, record: bool = False, record_every_s: float = 10.0,
                time_cap_s: float | None = None, engine: str = "compiled") -> MissionResult:
    """Fly one mission to completion (every fire out) or to the time cap.

    ``method``: a registered planner name or ``module:Class`` (``mission.planner.registry``).
    ``engine="compiled"`` runs the whole loop in ``mission.link.engine`` (the default, fast) when
    the planner has a compiled loop (its ``compiled_loop`` hook: the built-ins), else the
    per-tick loop below; ``"python"`` runs the per-tick loop (the planner's ``step`` on the
    same world, what the other links do): both give the same mission bit for bit on every
    scenario (tests/test_compiled_planner.py, tests/test_compiled_resources.py).  The world is
    the same on every engine (``vehicle_sim.world.step``).  A plug-in is the same object on every
    engine; one that fails the seam's check raises ``PlannerError``."""
    engines = ("compiled", "python")
    if engine not in engines:
        raise ValueError(f"engine must be one of {', '.join(engines)}, got {engine!r}")
    setup = MissionSetup.build(scenario, method, swarm_sizes, seed)
    physics = setup.physics
    planner, p0, rng_sense = setup.start()
    world = World(scenario, physics, p0.shape[0])
    cap_mah = None if scenario.battery is None else scenario.battery.capacity_mah
    obs = wire_observation(world.reset(p0, rng_sense), cap_mah)
    cap = physics.time_cap_s if time_cap_s is None else float(time_cap_s)
    detect = np.full(scenario.n_fires, np.nan)
    timeline = _Timeline(scenario.n_fires) if record else None
    if engine == "compiled" and getattr(planner, "compiled_loop", None) is not None:
        _fly_compiled(planner, world, obs, detect, cap, timeline, record_every_s)
        return _result(setup, world, detect, timeline, planner)
    gamma = physics.gamma
    next_rec = 0.0
    while True:
        detect_fires(obs.t, np.ascontiguousarray(obs.P, dtype=float), gamma, detect)
        if timeline is not None and obs.t >= next_rec - 1e-9:
            timeline.add(obs, world, planner, detect)
            next_rec += record_every_s
        if world.all_out or obs.t >= cap - 1e-9:
            break
        # What crosses the seam is rounded as MAVLink carries it (float32), see seam.wire_*.
        obs = wire_observation(world.step(wire_commands(planner.step(obs))), cap_mah)
    if timeline is not None:
        timeline.add(obs, world, planner, detect)
    return _result(setup, world, detect, timeline, planner)


_NO_SWARMS = swarms([0])        # the baselines fly the same loop, without swarms


def _fly_compiled(planner, world: World, obs: Observation, detect: np.ndarray, cap: float,
                  timeline, record_every_s: float) -> None:
    """The loop of ``run_mission`` in ``mission.link.engine``, back in Python only to record."""
    arrays = engine.obs_arrays(obs)
    k, t = world._k, obs.t
    next_rec = 0.0 if timeline is not None else np.inf
    loop = planner.compiled_loop
    if loop not in ("mscidc", "dfc"):
        raise ValueError(f"planner {planner.method!r}: unknown compiled loop {loop!r}")
    walk = engine.MSCIDC_LOOP if loop == "mscidc" else planner.walk_code
    records = (planner.V, getattr(planner, "S", None) or _NO_SWARMS, planner.F)
    common = (planner.rng, world._rng, planner.tp, planner.pol, planner.pp, world.wp, detect)
    while True:
        status, k, t = engine.fly(records, walk, world.state, k, arrays, t, *common, next_rec, cap)
        world._k, world.t = k, k * world.params.physics_dt_s
        if timeline is not None:
            timeline.add(observation_of(t, arrays, world), world, planner, detect)
        if status != engine.RECORD:
            return
        next_rec += record_every_s


def observation_of(t: float, arrays: tuple, world: World) -> Observation:
    """The compiled loop's observation arrays as the seam's Observation (the optional fields
    None where the world does not model them, as ``World.step`` gives them)."""
    obs = dict(zip(engine.OBS_FIELDS, (x.copy() for x in arrays)))
    absent = {"fire_theta": not world.fires.moving, "water_kg": world.water_spec is None,
              "battery_frac": world.battery_spec is None, "docked": not world.resources_on}
    obs.update({key: None for key, off in absent.items() if off})
    return Observation(t=t, **obs)


class _Timeline:
    """Samples for the figures: fire areas, swarm phases, fire counts, vehicle positions."""

    def __init__(self, n_f: int):
        self.data: dict[str, list] = {}

    def add(self, obs, world, planner, detect) -> None:
        f, seen = world.fires, ~np.isnan(detect)
        s, q = phase_counts_of(planner)          # (None, None) for a planner without the hook
        sample = {"t": float(obs.t), "fire_area_m2": f.area.tolist(), "fire_a_m": f.a.tolist(),
                  "fire_b_m": f.b.tolist(), "searching": s, "mitigating": q,
                  "fires_detected": int(np.sum(seen)),
                  "fires_under_mitigation": int(np.sum(f.burning & seen)),
                  "fires_remaining": int(np.sum(f.burning)),
                  "positions": np.round(obs.p, 1).tolist(),
                  "roles": [int(r) for r in roles_of(planner, obs.n)]}
        if f.moving:                # the wind-driven fire moves and turns (docs/wind.md)
            sample.update(fire_centre_m=f.centres.tolist(), fire_theta_rad=f.theta.tolist())
        for key, value in sample.items():
            self.data.setdefault(key, []).append(value)


def _result(setup: MissionSetup, world: World, detect: np.ndarray, timeline,
            planner) -> MissionResult:
    f = world.fires
    resources = {}
    if world.resources_on:  # the levels as the telemetry reports them (seam.wire_*: mL, mAh)
        frac = None if world.battery_spec is None else \
            wire_battery_frac(world.battery_frac, world.battery_spec.capacity_mah)
        water = None if world.water_spec is None else wire_water_kg(world.water_kg)
        resources = resource_totals(world.refills, world.swaps, world.failsafes, world.docked,
                                    water, frac)
    return mission_result(setup, f.centres, f.initial_area, detect, f.out_time, f.peak_area,
                          completed=bool(world.all_out), sim_time_s=world.t,
                          timeline=timeline.data if timeline is not None else None,
                          **planner_totals(planner), **resources)


def mission_result(setup: MissionSetup, centres, initial, detect, out_time, peak, *,
                   completed: bool, sim_time_s: float, **extra) -> MissionResult:
    """The mission's result from its per-fire arrays (``detect`` / ``out_time`` NaN: not yet)
    and ``extra`` fields; the one rule of both links (the MAVLink one's ``Reporting``)."""
    def opt(x):
        return None if np.isnan(x) else float(x)
    fires = [FireResult(j, [float(c) for c in centres[j]], float(initial[j]), opt(detect[j]),
                        opt(out_time[j]), float(peak[j])) for j in range(len(initial))]
    return MissionResult(
        method=setup.method, swarm_sizes=setup.swarm_sizes, seed=setup.seed, completed=completed,
        detection_time_s=None if np.isnan(detect).any() else float(np.max(detect)),
        mission_time_s=float(np.nanmax(out_time)) if completed else None,
        fer=fire_expansion_ratio(peak, initial),
        burnt_area_m2=float(peak.sum()), initial_area_m2=float(initial.sum()),
        sim_time_s=float(sim_time_s), fires=fires, **extra)


def planner_totals(planner) -> dict:
    """MissionResult's planner counts: DFC rule 2's buffer time and, from a planner's
    ``repulsion_counts`` (MSCIDC's), the repulsions (none for a planner without it)."""
    counts = getattr(planner, "repulsion_counts", None)
    return {"dfc_buffer_s": float(getattr(planner, "buffer_s", 0.0)),
            **({} if counts is None else dict(zip(REPULSION_KEYS, counts)))}


def resource_totals(refills, swaps, failsafes, docked, water, frac) -> dict:
    """MissionResult's resource fields from per-vehicle counts, docked codes and levels (None:
    not modelled); lost to the failsafe: docked 3 or 4 at the end."""
    lost = (docked == 3) | (docked == 4)
    vehicles = [{"vehicle": i, "refills": int(refills[i]), "swaps": int(swaps[i]),
                 "failsafes": int(failsafes[i]), "docked": int(docked[i]),
                 "lost_to_failsafe": bool(lost[i]),
                 "water_kg": None if water is None else float(water[i]),
                 "battery_frac": None if frac is None else float(frac[i])}
                for i in range(len(docked))]
    return {"refills": int(refills.sum()), "swaps": int(swaps.sum()),
            "lost_to_failsafe": int(lost.sum()), "vehicles": vehicles}
