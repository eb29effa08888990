"""``vehicle_sim.testing``: simulated PX4 / ArduCopter vehicles for the integration tests of other
people's MAVLink code (ground stations, companion apps, MAVSDK / pymavlink / DroneKit / MAVProxy
scripts, swarm planners).  docs/testing.md is the guide; this is the stable, public surface:

``Fleet`` (N vehicles of either flavour, in this process or a child process: their connection
strings, clock, truth, faults), ``Gcs`` (``fleet.gcs(i)``: ArduPilot-autotest helpers),
``VehicleState``, ``Connection``, ``WaitTimeout``, ``LeakError``, ``ClockError``, ``FaultSpec``,
``FaultProxy`` (the link fault proxy), ``free_udp_block`` (the project's port allocator) and
``on_free_block`` (open something on a free block, a new block while a port is taken),
``DEFAULT_WORLD`` (the default scenario file), ``TlogWriter``.

Names are loaded on first use, so that importing the pytest plugin (``testing.plugin``) costs
nothing until a test asks for a fleet.
"""
from __future__ import annotations

import importlib

# where each public name lives (relative: in this package)
_WHERE = {"Fleet": ".fleet", "Gcs": ".gcs", "VehicleState": ".common", "Connection": ".common",
          "WaitTimeout": ".common", "LeakError": ".common", "ClockError": ".driver",
          "FaultSpec": "vehicle_sim.sitl.faults", "FaultProxy": "vehicle_sim.sitl.faults",
          "free_udp_block": ".ports", "on_free_block": ".ports", "DEFAULT_WORLD": ".common", "TlogWriter": ".tlog"}
__all__ = list(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'vehicle_sim.testing' has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name], __name__), name)
