"""Planner objects around the compiled ticks (``compiled``), with the readable planners' interface.

``step(obs) -> Commands`` runs one compiled tick, so the MAVLink mission layer and any link use
exactly the planner the in-process engine flies (``mission.link.engine`` calls the same ticks inside
its compiled loop through ``tick_args``).  ``role``, ``swarm_of`` and ``phase_counts`` mean what
they mean on ``MSCIDCPlanner`` and ``IndependentDFCPlanner``.
"""
from __future__ import annotations

import numpy as np

from mission.planner import compiled
from mission.planner import compiled_resources as cr
from mission.planner.common import SEARCH
from mission.planner.params import PlannerParams
from vehicle_sim.seam import Commands, Observation

__all__ = ["FastMSCIDCPlanner", "FastDFCPlanner", "obs_tuple"]


def obs_tuple(obs: Observation) -> tuple:
    """An observation as the compiled ticks take it (contiguous float64 / bool arrays), the
    seam's optional fields filled with what None means: orientation 0 (the paper's fires), an
    unlimited tank (inf) and battery (1.0), docked 0 (free)."""
    f = np.ascontiguousarray
    n, n_f = obs.n, obs.fire_a.shape[0]
    theta = np.zeros(n_f) if obs.fire_theta is None else f(obs.fire_theta, dtype=float)
    water = np.full(n, np.inf) if obs.water_kg is None else f(obs.water_kg, dtype=float)
    frac = np.ones(n) if obs.battery_frac is None else f(obs.battery_frac, dtype=float)
    docked = np.zeros(n, np.int8) if obs.docked is None else f(obs.docked, dtype=np.int8)
    return (float(obs.t), f(obs.p, dtype=float), f(obs.v, dtype=float), f(obs.T, dtype=float),
            f(obs.dTdt, dtype=float), f(obs.P, dtype=float), f(obs.fire_centre, dtype=float),
            f(obs.fire_a, dtype=float), f(obs.fire_b, dtype=float), f(obs.alive, dtype=bool),
            theta, water, frac, docked)


class _Fires:
    """What the planner knows of the fires, in arrays (common.FireKnowledge, one row per fire)."""

    def __init__(self, n_f: int, n: int, n_s: int):
        self.centre = np.full((n_f, 2), np.nan)
        self.a = np.full(n_f, np.nan)
        self.b = np.full(n_f, np.nan)
        self.detected_at = np.full(n_f, np.nan)
        self.out = np.zeros(n_f, dtype=bool)
        self.quen = np.zeros((n_f, n), dtype=np.int64)      # quenchers, in joining order
        self.nq = np.zeros(n_f, dtype=np.int64)
        self.fsw = np.zeros((n_f, max(n_s, 1)), dtype=np.int64)   # swarms on the fire
        self.nfs = np.zeros(n_f, dtype=np.int64)
        self.theta = np.zeros(n_f)                          # orientation (wind-driven fires)


class _FastPlanner:
    def _policy(self, params: PlannerParams, n: int) -> None:
        """The resource policy's record and state (``compiled_resources``; off without
        [resource_policy])."""
        self.pp = cr.policy_params(getattr(params, "resources", None))
        self.pol = cr.policy_state(n)

    def _commands(self, n: int):
        return np.empty((n, 2)), np.empty((n, 2)), np.empty(n, dtype=bool)

    def step(self, obs: Observation) -> Commands:
        p_ref, v_ff, spray = self._commands(obs.n)
        self._tick(obs_tuple(obs), p_ref, v_ff, spray)
        return Commands(p_ref=p_ref, v_ff=v_ff, spray=spray)

    @property
    def fires_remaining(self) -> int:
        return int(np.sum(~self.F.out))


class FastMSCIDCPlanner(_FastPlanner):
    method = "MSCIDC"

    def __init__(self, params: PlannerParams, swarm_sizes: list[int], rng: np.random.Generator):
        self.prm = params
        self.fp = compiled.float_params(params)
        self.rng = rng
        self.swarm_sizes = list(swarm_sizes)
        n = self.n = sum(swarm_sizes)
        n_s = len(swarm_sizes)
        self.bounds = np.cumsum([0] + self.swarm_sizes).astype(np.int64)
        self.swarm_of = np.repeat(np.arange(n_s), swarm_sizes).astype(np.int64)
        self.role = np.full(n, SEARCH, dtype=np.int64)
        self.fire_of = np.full(n, -1, dtype=np.int64)
        self.wp = np.full((n, 2), np.nan)
        self.theta = np.zeros(n)
        self.theta_r = np.zeros(n)
        self.mu = np.ones(n)
        self.sector = np.full(n, -1, dtype=np.int64)
        self.alive = np.ones(n, dtype=bool)
        self.swarm_fire = np.full(n_s, -1, dtype=np.int64)
        self.replan = np.ones(n_s, dtype=bool)
        self.repel_phi = np.full(n_s, np.nan)
        self.dest = np.full((n_s, 2), np.nan)            # "leader": the swarm's destination
        self.leader = np.full(n_s, -1, dtype=np.int64)   # "leader": k* at the last swarm replan
        self.repel_n = np.zeros((n_s, 3))                # repulsions begun, legs flown, seconds
        self.F = _Fires(params.n_fires, n, n_s)
        self._policy(params, n)

    def state(self) -> tuple:
        F = self.F
        return ((self.role, self.fire_of, self.wp, self.theta, self.theta_r, self.mu, self.sector,
                 self.alive),
                (self.bounds, self.swarm_of, self.swarm_fire, self.replan, self.repel_phi,
                 self.dest, self.leader, self.repel_n),
                (F.centre, F.a, F.b, F.detected_at, F.out, F.quen, F.nq, F.fsw, F.nfs, F.theta))

    def _tick(self, obs, p_ref, v_ff, spray) -> None:
        V, S, F = self.state()
        compiled.mscidc_tick(V, S, F, obs, self.rng, self.fp, self.pol, self.pp, p_ref, v_ff,
                             spray)

    @property
    def repulsion_counts(self) -> tuple[int, int, float]:
        """MSCIDCPlanner.repulsion_counts."""
        return (int(self.repel_n[:, 0].sum()), int(self.repel_n[:, 1].sum()),
                float(self.repel_n[:, 2].sum()))

    def phase_counts(self) -> tuple[int, int]:
        """(swarms searching S_s, swarms mitigating S_q), swarms with a live member only."""
        live = np.logical_or.reduceat(self.alive, self.bounds[:-1])
        q = int(np.sum(live & (self.swarm_fire >= 0)))
        return int(live.sum()) - q, q


class FastDFCPlanner(_FastPlanner):
    def __init__(self, params: PlannerParams, walk: str, n: int, rng: np.random.Generator):
        if walk not in compiled.WALK_CODES:
            raise ValueError(f"unknown baseline walk {walk!r}; expected one of "
                             f"{tuple(compiled.WALK_CODES)}")
        self.prm = params
        self.fp = compiled.float_params(params)
        self.walk = walk
        self.walk_code = compiled.WALK_CODES[walk]
        self.method = f"{walk}-DFC"
        self.n = n
        self.rng = rng
        self.role = np.full(n, SEARCH, dtype=np.int64)
        self.fire_of = np.full(n, -1, dtype=np.int64)
        self.wp = np.full((n, 2), np.nan)
        self.theta = np.zeros(n)
        self.alive = np.ones(n, dtype=bool)
        self.P_last = np.zeros(n)
        self.F = _Fires(params.n_fires, n, 0)
        self.remainder = np.zeros(params.n_fires)
        self.buffer = np.zeros(params.n_fires)
        self._policy(params, n)

    @property
    def buffer_s(self) -> float:
        """IndependentDFCPlanner.buffer_s."""
        return float(self.buffer.sum())

    def state(self) -> tuple:
        F = self.F
        return ((self.role, self.fire_of, self.wp, self.theta, self.alive, self.P_last),
                (F.centre, F.a, F.b, F.detected_at, F.out, F.quen, F.nq, self.remainder,
                 self.buffer, F.theta))

    def _tick(self, obs, p_ref, v_ff, spray) -> None:
        V, F = self.state()
        compiled.dfc_tick(V, F, obs, self.walk_code, self.rng, self.fp, self.pol, self.pp,
                          p_ref, v_ff, spray)

    def phase_counts(self) -> tuple[int, int]:
        q = int(np.sum(self.alive & (self.role != SEARCH)))
        return int(self.alive.sum()) - q, q
