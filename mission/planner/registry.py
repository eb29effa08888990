"""Planners by name: the entry point group ``swarmfire.planners`` or a ``module:Class`` string.

    resolve("MSCIDC")                          a registered name (built-in or a plug-in package)
    resolve("examples.lawnmower:Lawnmower")    any importable factory, no registration needed
    available()                                every registered name and its target

A ``module:Class`` string imports ``module`` as Python finds it, with the current directory on
the path as a last resort (the console script's path does not hold it; uvicorn does the same for
its ``module:app``), so a planner beside the user's scenario works from a checkout.
"""
from __future__ import annotations

import functools
import importlib
import os
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Callable

from mission.planner.builtin import BUILTINS

__all__ = ["GROUP", "PlannerSpec", "resolve", "available"]

GROUP = "swarmfire.planners"


@dataclass(frozen=True)
class PlannerSpec:
    """A resolved method: ``name`` as the user wrote it (the ``method`` of runs.csv and of every
    result), the ``module:attr`` it names, the factory, and whether it is one of the paper's."""
    name: str
    target: str
    factory: Callable
    builtin: bool

    @property
    def swarms(self) -> bool:
        """The ``swarms`` hook: fly the scenario's swarm split (else one group of n UAVs)."""
        return bool(getattr(self.factory, "swarms", False))


@functools.lru_cache(maxsize=1)
def _registered() -> dict[str, str]:
    """name -> target of every installed entry point of ``GROUP``, the built-ins first."""
    found = dict(BUILTINS)
    for ep in entry_points(group=GROUP):
        if ep.name in BUILTINS and ep.value != BUILTINS[ep.name]:
            continue       # a built-in name is the paper's method; a plug-in cannot replace it
        found.setdefault(ep.name, ep.value)
    return found


def available() -> dict[str, str]:
    """Every registered planner name and its ``module:attr`` target."""
    return dict(_registered())


def resolve(method: str) -> PlannerSpec:
    """The planner ``method`` names, or a ``ValueError`` saying what is wrong with it."""
    if not isinstance(method, str) or not method.strip():
        raise ValueError(f"method must be a planner name or module:Class, got {method!r}")
    registered = _registered()
    if method in registered:
        target = registered[method]
    elif ":" in method:
        target = method
    else:
        raise ValueError(f"unknown method {method!r}: expected a registered planner "
                         f"({', '.join(registered)}) or a module:Class string")
    factory = _load(method, target)
    if not callable(factory):
        raise ValueError(f"method {method!r}: {target} is a {type(factory).__name__}, not a "
                         f"planner class or factory")
    return PlannerSpec(method, target, factory, method in BUILTINS)


def _load(method: str, target: str):
    module, _, attr = target.partition(":")
    if not module or not attr:
        raise ValueError(f"method {method!r}: expected module:Class, got {target!r}")
    try:
        obj = _import(module)
    except ImportError as exc:
        raise ValueError(f"method {method!r}: cannot import module {module!r} ({exc})") from exc
    try:
        return functools.reduce(getattr, attr.split("."), obj)
    except AttributeError:
        raise ValueError(f"method {method!r}: module {module!r} has no attribute {attr!r}") \
            from None


def _import(module: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        cwd = os.getcwd()
        top = module.partition(".")[0]
        if exc.name not in (top, module) or cwd in sys.path or "" in sys.path:
            raise
        sys.path.append(cwd)
        return importlib.import_module(module)
