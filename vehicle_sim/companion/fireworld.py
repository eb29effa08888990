"""Our fire world at real vehicles' reported positions, on the autopilots' clock.

The same ``World`` the simulator hosts (the scenario's fires, their spread, eq 8 sensing with
the seed's sensor-noise stream ``mission_streams(seed)[2]``, quench by the sprayers within
range), stepped every ``physics_dt_s`` as the simulator steps it in real time, with one
difference: the vehicles are not integrated by eqs 5-7 from setpoints, they are where their
autopilots say they are.

Clock
    The world's time is the autopilots' own ``time_boot_ms`` (of the position messages), so it
    runs at whatever speed the vehicles run: real time on hardware, ``--speedup`` on a SITL.
    It starts (t = 0, the fires at their initial size) at ``t0_ms``, the time every vehicle has
    reached once the companion has a position of each; step k covers
    ``[t0 + (k-1) dt, t0 + k dt]`` and is taken when every live vehicle has reported a position
    at or after the step's start.  The vehicles are assumed to share one clock, as the mission
    layer assumes (our simulator; SITL instances of one host; real vehicles: their GPS-synced
    clocks only if the autopilots set time_boot_ms from it, which they do not: see docs/hil.md).

Positions
    Step k places each vehicle at its latest report at or before the step's start and lets the
    world carry it over the step at its reported velocity (``p_ref`` = the report, ``v_ff`` =
    its velocity: eq 6's reference is then the velocity itself), so the end of the step is
    where the vehicle will have been.  A vehicle with no report for ``stale_wall_s`` wall
    seconds is not alive in the world (it senses and sprays nothing) until it reports again.

Determinism: given the same reports (times and values) and the same sprayer commands at the
same steps, the world is the same byte for byte (test_companion.py).  Which reports arrive by
which step is the autopilots' and the network's business: against a real-time vehicle it is not
reproducible.
"""
from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario import Scenario
from vehicle_sim.seam import Commands
from vehicle_sim.scenario.seeding import mission_streams
from vehicle_sim.world.core import World

__all__ = ["FireWorld", "Report"]

MAX_REPORTS = 256


@dataclasses.dataclass(frozen=True)
class Report:
    """One position report, in the scenario frame (x east, y north)."""
    t_ms: int
    p: tuple[float, float]
    v: tuple[float, float]


class FireWorld:
    def __init__(self, scenario: Scenario, n_vehicles: int, seed: int):
        phys = PhysicsParams.from_scenario(scenario)
        # stepped every physics step, as the simulator in real time (planner_dt_s := physics_dt_s)
        self.physics = dataclasses.replace(phys, planner_dt_s=phys.physics_dt_s)
        self.n = int(n_vehicles)
        self.seed = int(seed)
        self.world = World(scenario, self.physics, self.n)
        self.reports: list[deque] = [deque(maxlen=MAX_REPORTS) for _ in range(self.n)]
        self.spray = np.zeros(self.n, dtype=bool)
        self.t0_ms: int | None = None
        self.obs = None
        self.steps = 0

    # -- input ---------------------------------------------------------------------------
    def report(self, k: int, r: Report) -> None:
        q = self.reports[k]
        if q and r.t_ms < q[-1].t_ms:
            return                       # older than the latest (reordered datagram): dropped
        q.append(r)

    def set_spray(self, k: int, on: bool) -> None:
        self.spray[k] = bool(on)

    # -- clock -----------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        return self.t0_ms is not None

    @property
    def t(self) -> float:
        return float(self.world.t)

    def time_boot_ms(self) -> int:
        """The world's time on the autopilots' clock."""
        return int(self.t0_ms + round(self.world.t * 1000.0)) if self.started else 0

    def try_start(self) -> bool:
        """Reset the world once every vehicle has reported (t = 0 at the time all have reached)."""
        if self.started:
            return True
        if not all(self.reports):
            return False
        self.t0_ms = min(q[-1].t_ms for q in self.reports)
        p0 = np.array([self._at(k, self.t0_ms).p for k in range(self.n)], dtype=float)
        self.obs = self.world.reset(p0, mission_streams(self.seed)[2])
        return True

    def _at(self, k: int, t_ms: float) -> Report:
        """Vehicle k's latest report at or before ``t_ms`` (its oldest kept, if none is)."""
        q = self.reports[k]
        for r in reversed(q):
            if r.t_ms <= t_ms:
                return r
        return q[0]

    def due(self, live: np.ndarray) -> bool:
        """True when the next step can be taken: every live vehicle has reported at or after
        its start (and at least one vehicle is live)."""
        if not self.started or not live.any():
            return False
        start_ms = self.time_boot_ms()
        return all(self.reports[k][-1].t_ms >= start_ms for k in np.flatnonzero(live))

    def step(self, live: np.ndarray):
        """One physics step at the reported positions; the new observation."""
        start_ms = self.time_boot_ms()
        w = self.world
        p = np.empty((self.n, 2))
        v = np.empty((self.n, 2))
        for k in range(self.n):
            r = self._at(k, start_ms)
            p[k], v[k] = r.p, r.v
        w.p[:] = p
        w.v[:] = v
        w.alive[:] = live
        self.obs = w.step(Commands(p_ref=p, v_ff=v, spray=self.spray & live))
        self.steps += 1
        return self.obs
