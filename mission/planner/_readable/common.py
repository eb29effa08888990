"""Pieces both MSCIDC and the baselines use: roles, fire knowledge, approach and join."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehicle_sim.world.ellipse import front_point, signed_distance_to_front
from vehicle_sim.seam import Commands, Observation

__all__ = ["SEARCH", "APPROACH", "QUENCH", "FireKnowledge", "empty_commands", "approach_targets",
           "heading_of"]

SEARCH, APPROACH, QUENCH = 0, 1, 2


@dataclass
class FireKnowledge:
    """What the planner knows of one fire (from its own vehicles' thermal imagers)."""

    centre: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    a: float = np.nan
    b: float = np.nan
    theta: float = 0.0                # orientation of semi-axis a (Observation.fire_theta)
    detected_at: float = np.nan       # first time a vehicle saw it with P > gamma
    out: bool = False                 # declared out by the planner
    quenchers: list[int] = field(default_factory=list)   # vehicle ids, in joining order

    @property
    def known(self) -> bool:
        return bool(np.isfinite(self.a))

    @property
    def area(self) -> float:
        return float(np.pi * self.a * self.b) if self.known else 0.0

    def update(self, obs: Observation, j: int) -> None:
        if np.isfinite(obs.fire_a[j]):
            self.centre = obs.fire_centre[j].copy()
            self.a = float(obs.fire_a[j])
            self.b = float(obs.fire_b[j])
            if obs.fire_theta is not None:
                self.theta = float(obs.fire_theta[j])


def empty_commands(obs: Observation) -> Commands:
    return Commands(p_ref=obs.p.copy(), v_ff=np.zeros_like(obs.p), spray=np.zeros(obs.n, dtype=bool))


def approach_targets(p: np.ndarray, fk: FireKnowledge) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest front points of the known profile for vehicles at ``p`` (m, 2).

    Returns (targets, distance to front, parametric angle of the nearest point in the fire's
    frame).  On a rotated fire (theta != 0) the query is rotated into the fire's frame and the
    target back (``vehicle_sim.world.ellipse``); theta = 0 computes exactly the paper's axis-aligned
    form."""
    dx = p[:, 0] - fk.centre[0]
    dy = p[:, 1] - fk.centre[1]
    d, t = signed_distance_to_front(dx, dy, fk.a, fk.b, fk.theta)
    if fk.theta == 0.0:
        tgt = np.stack([fk.centre[0] + fk.a * np.cos(t), fk.centre[1] + fk.b * np.sin(t)], axis=1)
    else:
        tgt = np.stack(front_point(fk.centre[0], fk.centre[1], fk.a, fk.b, t, fk.theta), axis=1)
    return tgt, d, t


def heading_of(v: np.ndarray, fallback: float) -> float:
    """Direction of a velocity vector, or ``fallback`` when the vehicle is (nearly) still."""
    if v[0] * v[0] + v[1] * v[1] < 1.0:
        return fallback
    return math.atan2(v[1], v[0])     # libm, as the compiled planner
