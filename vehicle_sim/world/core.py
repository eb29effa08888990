"""The simulated world as an object, Gymnasium style: ``reset(positions, rng)`` returns the first
observation, ``step(commands)`` holds the commands for one planner period and returns the next.

A thin stateful wrapper over ``vehicle_sim.world.step`` (the one implementation of the physics):
it owns a ``WorldState`` (``state``), its ``WorldParams`` (``wp``), the step count and the noise
generator, and calls ``step.world_step`` unrounded (the in-process link rounds what crosses the
seam itself, the SITL gets float32 from MAVLink).  Its attributes are the record's arrays, stepped
in place, so the SITL and the tests read and set them; the resource arrays (issue 14, the rules in
``supply``) are inf / free without ``[water]`` / ``[battery]``.
"""
from __future__ import annotations

from operator import attrgetter

import numpy as np

from vehicle_sim.scenario import Scenario
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.seam import Observation
from vehicle_sim.world import resources as res
from vehicle_sim.world import step as S
from vehicle_sim.world.fire import fire_expansion_ratio, make_fire_field

__all__ = ["World"]


def _alias(path: str, doc: str):
    """A read-only attribute: the array ``state.<path>`` (stepped in place)."""
    return property(attrgetter("state." + path), doc=doc)


class World:
    p = _alias("p", "(n, 2) positions, m")
    v = _alias("v", "(n, 2) velocities, m/s")
    alive = _alias("alive", "(n,) vehicles not lost")
    spraying = _alias("spraying", "(n,) who sprayed in the last physics step")
    water_used_kg = _alias("water_used", "(n,) water sprayed, kg")
    water_kg = _alias("RS.water", "(n,) kg in the tank (inf without [water])")
    battery_j = _alias("RS.battery", "(n,) J in the battery (inf without [battery])")
    docked = _alias("RS.docked", "(n,) int8 resources.FREE ... DOWN")
    refills = _alias("RS.refills", "(n,) completed refills")
    swaps = _alias("RS.swaps", "(n,) battery swaps")
    failsafes = _alias("RS.failsafes", "(n,) failsafes that took the vehicle")
    fs_level = _alias("RS.fs_level", "(n,) highest failsafe level reached (0, 1, 2)")
    fs_action = _alias("RS.fs_action", "(n,) resources.ACTION_* while FAILSAFE")
    _dock_steps = _alias("RS.dock_steps", "(n,) steps left of a swap / a landing")
    home = _alias("RS.home", "(n, 2) where an RTL returns")
    hold = _alias("RS.hold", "(n, 2) where a failsafe landing holds")
    motors_on = _alias("RS.motors_on", "(n,) the battery drains (SITL: off on the ground)")

    def __init__(self, scenario: Scenario, params: PhysicsParams, n_vehicles: int):
        self.scenario = scenario
        self.params = params
        self.n = int(n_vehicles)
        self.water_spec = scenario.water
        self.battery_spec = scenario.battery
        self.resources_on = self.water_spec is not None or self.battery_spec is not None
        self.wp = S.world_params(scenario, params, params.fire_model == "wind_ellipse")
        self._start(np.zeros((self.n, 2)), None)

    def _start(self, positions, rng: np.random.Generator | None) -> None:
        """A fresh world at t = 0 with the vehicles at ``positions``."""
        self.fires = make_fire_field(self.scenario, self.params)
        self.state = S.init_state(self.scenario, self.params, self.fires,
                                  np.asarray(positions, dtype=float).reshape(self.n, 2),
                                  self.wp.res)
        self.t = 0.0
        self._k = 0
        self._rng = rng

    # -- Gymnasium-style API -------------------------------------------------------------------
    def reset(self, positions: np.ndarray, rng: np.random.Generator) -> Observation:
        self._start(positions, rng)
        obs = self._obs_arrays()
        S.sense(self.state, rng, self.wp, True, False, obs)
        return self._observation(obs)

    def step(self, cmd) -> Observation:
        """One planner period under ``cmd`` (a ``seam.Commands``)."""
        obs = self._obs_arrays()
        p_ref = np.array(cmd.p_ref, dtype=float)
        v_ff = np.array(cmd.v_ff, dtype=float)
        spray = np.ascontiguousarray(cmd.spray, dtype=bool)
        self._k = S.world_step(self.state, self._k, p_ref, v_ff, spray, self._rng, self.wp, obs,
                               False)
        self.t = self._k * self.params.physics_dt_s    # counted in steps: no drift
        return self._observation(obs)

    def _obs_arrays(self) -> tuple:
        """Fresh observation arrays (``step.OBS_FIELDS``) for the step to write."""
        n, nf = self.n, self.fires.n
        return (np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n), np.empty((n, nf)),
                np.empty((nf, 2)), np.empty(nf), np.empty(nf), np.empty(n, dtype=bool),
                np.empty(nf), np.full(n, np.inf), np.ones(n), np.zeros(n, dtype=np.int8))

    def _observation(self, arrays: tuple) -> Observation:
        """The arrays as the seam's Observation, None where the world does not model a field."""
        obs = dict(zip(S.OBS_FIELDS, arrays))
        if not self.fires.moving:
            obs["fire_theta"] = None
        if self.water_spec is None:
            obs["water_kg"] = None
        if self.battery_spec is None:
            obs["battery_frac"] = None
        if not self.resources_on:
            obs["docked"] = None
        return Observation(t=self.t, **obs)

    # -- resources (issue 14) -------------------------------------------------------------------
    @property
    def battery_frac(self) -> np.ndarray:
        """(n,) state of charge, 0..1 (1.0 without a [battery] table)."""
        if self.battery_spec is None:
            return np.ones(self.n)
        return self.battery_j / self.battery_spec.capacity_j

    @property
    def land_steps(self) -> int:
        """Physics steps of a failsafe landing: flight altitude / land speed."""
        return self.wp.res.land_steps

    def set_home(self, i: int, xy) -> None:
        """Vehicle i's home (where an RTL returns): the SITL sets it where the vehicle arms."""
        self.home[i] = np.asarray(xy, dtype=float)

    def release(self, i: int) -> None:
        """A client took vehicle i back from the failsafe (PX4 user takeover, ArduPilot mode
        change; the SITL calls this): free again, the level already reached does not re-trigger."""
        if self.docked[i] == res.FAILSAFE and self._dock_steps[i] <= 0:
            self.docked[i] = res.FREE
            self.fs_action[i] = res.ACTION_NONE

    # -- metrics ---------------------------------------------------------------------------------
    @property
    def all_out(self) -> bool:
        return not self.fires.burning.any()

    def fer(self) -> float:
        """Fire expansion ratio: (total burnt area - total initial area) / total initial area."""
        return fire_expansion_ratio(self.fires.peak_area, self.fires.initial_area)
