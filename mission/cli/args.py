"""Argument types and the options the swarmfire subcommands share (the numeric types live in
vehicle_sim.cli.args: swarmfire sim and gcs use them too)."""
from __future__ import annotations

import argparse

from vehicle_sim.cli.args import count, positive, seed

__all__ = ["parse_swarms", "parse_method", "parse_methods", "METHOD_HELP", "add_options"]


def parse_swarms(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.replace("-", ",").split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--swarms: expected sizes like 3,2,2,2,2,2,2, got {text!r}") from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"--swarms: every swarm needs at least one UAV, got {text!r}")
    return sizes


METHOD_HELP = ("a planner: MSCIDC, OMS-DFC, Levy-DFC, Normal-DFC, Uniform-DFC, another name "
               "registered under the entry point group swarmfire.planners, or module:Class "
               "(docs/planners.md)")


def parse_method(text: str) -> str:
    """``--method``: a registered planner name or ``module:Class``, resolved (imported) now so a
    typo or a broken plug-in is refused before anything flies."""
    from mission.planner.registry import resolve
    try:
        return resolve(text.strip()).name
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_methods(text: str) -> list[str]:
    """``--methods``: comma-separated planners; ``paper`` stands for the paper's five."""
    from mission.planner.factory import METHODS
    out: list[str] = []
    for item in (x.strip() for x in text.split(",")):
        for m in (METHODS if item == "paper" else (item,) if item else ()):
            m = parse_method(m)
            if m not in out:
                out.append(m)
    if not out:
        raise argparse.ArgumentTypeError(f"--methods: expected at least one method, got {text!r}")
    return out


OPTIONS = {     # --NAME: its type and default wherever it is an option
    "method": {"default": "MSCIDC", "type": parse_method, "help": METHOD_HELP},
    "swarms": {"type": parse_swarms, "default": None, "help": "swarm sizes for MSCIDC"},
    "seed": {"type": seed, "default": 1},
    "scenario": {"default": None},
    "time-cap": {"type": positive, "default": None},
    "workers": {"type": count, "default": None},
    "quiet": {"action": "store_true", "help": "no progress bar"},
}


def add_options(p, *names: str, **helps: str) -> None:
    """``--NAME`` for each of ``names`` as ``OPTIONS`` has it; ``helps``: this subcommand's help
    of one (``time_cap="..."``)."""
    for name in names:
        kw = dict(OPTIONS[name])
        kw["help"] = helps.get(name.replace("-", "_"), kw.get("help"))
        p.add_argument(f"--{name}", **kw)
