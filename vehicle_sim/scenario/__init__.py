"""The scenario contract: the TOML file (``schema``), its loader and validation (``load``), the
physics parameters it gives the world (``models``), start positions (``placement``) and the seeding
convention (``seeding``).  Modules inside this package import each other directly, never through
this ``__init__``, so no import circle exists.
"""
from vehicle_sim.scenario.load import load_scenario
from vehicle_sim.scenario.schema import (Scenario, ScenarioError, Section, default_scenario_path,
                                         parse_scenario, parse_wind)

__all__ = ["ScenarioError", "Section", "Scenario", "load_scenario", "default_scenario_path",
           "parse_scenario", "parse_wind"]
