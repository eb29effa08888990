"""``load_scenario``: read a scenario file, bring an older schema's file to the current one
(``upgrade``), parse it (``schema``) and validate every model section (``models``) before anything
runs.  Kept apart from ``schema`` so that ``models`` can read a parsed ``Scenario`` without an
import circle (``load`` -> ``models`` -> ``schema``).
"""
from __future__ import annotations

import tomllib
import warnings
from pathlib import Path

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario.schema import Scenario, ScenarioError, default_scenario_path, parse_scenario
from vehicle_sim.scenario.upgrade import ScenarioUpgradeNotice, fill_legacy

__all__ = ["load_scenario", "loads_scenario"]


def load_scenario(path: str | Path | None = None, *, notice: bool = True) -> Scenario:
    """Read and validate a scenario TOML file (the paper's when ``path`` is None).  A file of an
    older schema gives one ``ScenarioUpgradeNotice`` (``notice=False``: none, e.g. in a worker
    process that re-reads a file its parent already read)."""
    p = Path(path) if path is not None else default_scenario_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario file ({exc.strerror or exc})") from None
    return loads_scenario(text, str(p), notice=notice)


def loads_scenario(text: str, source: str, *, notice: bool = True) -> Scenario:
    """``load_scenario`` of a file's text (``source`` names it in messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    data, message = fill_legacy(data, source)
    if message and notice:
        warnings.warn(message, ScenarioUpgradeNotice, stacklevel=3)
    scn = parse_scenario(data, source)
    # Validate every model section now, so a bad value fails before any simulation starts.
    PhysicsParams.from_scenario(scn)
    return scn
