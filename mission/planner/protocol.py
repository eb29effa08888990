"""What a planner is: the written protocol every link and every figure relies on.

A planner is anything with the seam's ``step(Observation) -> Commands`` (``vehicle_sim.seam``),
built by ``factory(params, swarm_sizes, rng)``.  Everything else is an optional hook (``swarms``,
``role``, ``swarm_of``, ``phase_counts()``, ``compiled_loop``), read with ``getattr`` by the code
that needs it; a planner without a hook gets the default docs/planners.md's table gives, never a
made-up value.

The generator ``rng`` is the mission's planner stream (``vehicle_sim.scenario.seeding``): a planner
draws every random number from it and from nothing else, so a seed fixes the mission on every link.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from vehicle_sim.seam import Commands, Observation

__all__ = ["Planner", "PlannerError", "CheckedPlanner", "command_problem",
           "roles_of", "phase_counts_of", "NO_ROLE"]

NO_ROLE = -1       # a planner without a ``role`` hook: the UAV's role is not reported


@runtime_checkable
class Planner(Protocol):
    """The one required method: the commands for the next planner period (``planner_dt_s``)."""

    def step(self, obs: Observation) -> Commands: ...


class PlannerError(RuntimeError):
    """A planner failed the protocol: it raised, or returned commands a link cannot fly."""


def command_problem(cmd, n: int) -> str | None:
    """What is wrong with ``cmd`` as commands for ``n`` vehicles, or None when it is flyable.

    Flyable: a ``Commands`` whose ``p_ref`` and ``v_ff`` are finite float arrays of shape (n, 2)
    and whose ``spray`` is a bool array of shape (n,).  A few array checks: cheap once per tick."""
    if not isinstance(cmd, Commands):
        return f"a {type(cmd).__name__}, not vehicle_sim.seam.Commands"
    for field, shape in (("p_ref", (n, 2)), ("v_ff", (n, 2)), ("spray", (n,))):
        a = getattr(cmd, field)
        if not isinstance(a, np.ndarray):
            return f"{field} is a {type(a).__name__}, expected a numpy array of shape {shape}"
        if a.shape != shape:
            return f"{field} has shape {a.shape}, expected {shape} for {n} vehicles"
        if field == "spray":
            if a.dtype != np.bool_:
                return f"spray has dtype {a.dtype}, expected bool"
        elif a.dtype.kind != "f":
            return f"{field} has dtype {a.dtype}, expected a float dtype"
        elif not np.isfinite(a).all():
            k = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            return f"{field}[{k}] is {a[k].tolist()} (not finite)"
    return None


class CheckedPlanner:
    """A plug-in behind the seam's boundary check: every ``step`` is checked once (it may not
    raise, its commands must pass ``command_problem``), and a failure is a ``PlannerError``
    naming the plug-in, the time and the problem.  Every other attribute is the plug-in's."""

    compiled_loop = None       # a plug-in flies the per-tick loop, whatever it claims

    def __init__(self, inner: Planner, name: str):
        self.inner = inner
        self.name = name

    def step(self, obs: Observation) -> Commands:
        try:
            cmd = self.inner.step(obs)
        except Exception as exc:
            raise PlannerError(f"planner {self.name!r}: step at t = {obs.t:g} s raised "
                               f"{type(exc).__name__}: {exc}") from exc
        problem = command_problem(cmd, obs.n)
        if problem is not None:
            raise PlannerError(f"planner {self.name!r}: step at t = {obs.t:g} s returned {problem}")
        return cmd

    def __getattr__(self, attr):
        if attr == "inner":            # not set yet (copy, unpickling): no recursion
            raise AttributeError(attr)
        return getattr(self.inner, attr)


def roles_of(planner, n: int) -> np.ndarray:
    """The ``role`` hook as (n,) ints, or ``NO_ROLE`` for every UAV when the planner has none."""
    role = getattr(planner, "role", None)
    if role is None:
        return np.full(n, NO_ROLE, dtype=np.int64)
    out = np.asarray(role)
    if out.shape != (n,) or out.dtype.kind not in "iu":
        raise PlannerError(f"planner {getattr(planner, 'name', type(planner).__name__)!r}: role "
                           f"must be an int array of shape ({n},), got {out.dtype} {out.shape}")
    return out


def phase_counts_of(planner) -> tuple[int | None, int | None]:
    """The ``phase_counts`` hook, or (None, None) when the planner has none."""
    hook = getattr(planner, "phase_counts", None)
    if hook is None:
        return None, None
    s, q = hook()
    return int(s), int(q)
