"""Our fire world at real vehicles' reported positions, on the autopilots' clock (docs/hil.md,
"The sensing companion": its clock, its positions, what is deterministic and what is not).

The same ``World`` the simulator hosts (the scenario's fires, their spread, eq 8 sensing with
the seed's sensor-noise stream ``mission_streams(seed)[2]``, quench by the sprayers within
range), stepped every ``physics_dt_s``, with one difference: the vehicles are not integrated by
eqs 5-7 from setpoints, they are where their autopilots say they are.

Clock: the autopilots' own ``time_boot_ms`` (of the position messages).  The world starts (t = 0)
at ``t0_ms``, the time every vehicle has reached once each has reported; step k covers
``[t0 + (k-1) dt, t0 + k dt]`` and is taken when every live vehicle has reported a position at or
after its start.  Positions: step k places each vehicle at its latest report at or before the
step's start and carries it over the step at its reported velocity (``p_ref`` = the report,
``v_ff`` = its velocity: eq 6's reference is then the velocity itself).  Given the same reports
and sprayer commands at the same steps, the world is the same byte for byte (test_companion.py).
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
        if not q or r.t_ms >= q[-1].t_ms:    # older than the latest (reordered datagram): dropped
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
        return next((r for r in reversed(q) if r.t_ms <= t_ms), q[0])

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
        reports = [self._at(k, start_ms) for k in range(self.n)]
        p = np.array([r.p for r in reports], dtype=float)
        v = np.array([r.v for r in reports], dtype=float)
        w.p[:] = p
        w.v[:] = v
        w.alive[:] = live
        self.obs = w.step(Commands(p_ref=p, v_ff=v, spray=self.spray & live))
        self.steps += 1
        return self.obs
