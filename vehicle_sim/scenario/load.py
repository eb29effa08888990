"""``load_scenario``: read a scenario file, parse it (``schema``) and validate every model section
(``models``) before anything runs.  Kept apart from ``schema`` so that ``models`` can read a parsed
``Scenario`` without an import circle (``load`` -> ``models`` -> ``schema``).
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario.schema import Scenario, ScenarioError, default_scenario_path, parse_scenario

__all__ = ["load_scenario"]


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario TOML file (the paper's when ``path`` is None)."""
    p = Path(path) if path is not None else default_scenario_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML ({exc})") from None
    scn = parse_scenario(data, str(p))
    # Validate every model section now, so a bad value fails before any simulation starts.
    PhysicsParams.from_scenario(scn)
    return scn
