"""``vehicle_sim.testing``: simulated PX4 / ArduCopter vehicles for the integration tests of other
people's MAVLink code (ground stations, companion apps, MAVSDK / pymavlink / DroneKit / MAVProxy
scripts, swarm planners).  docs/testing.md is the guide; this is the stable, public surface:

``Fleet``          N vehicles of either flavour, in this process or a child process, on free
                   ports; ``connection(i)`` (pymavlink, MAVSDK, DroneKit, MAVProxy strings);
                   the clock (``step``, ``advance``, ``run_until``); the truth (``state``);
                   faults (``link_fault``, ``partition``, ``heal``, ``kill``, ``set_battery``);
                   ``close`` (checked: no thread, socket or process left).
``Gcs``            ``fleet.gcs(i)``: a ground station with ArduPilot-autotest helpers, every
                   wait bounded in simulated time.
``VehicleState``, ``Connection``, ``WaitTimeout``, ``LeakError``, ``ClockError``, ``FaultSpec``,
``FaultProxy`` (the link fault proxy), ``free_udp_block`` (the project's port allocator),
``DEFAULT_WORLD`` (the default scenario file).

The pytest plugin (``vehicle_sim.testing.plugin``, entry point ``pytest11: swarmfire``) gives the
``swarmfire_fleet`` and ``swarmfire_fleet_factory`` fixtures and the ``swarmfire`` marker.

Names are loaded on first use, so that importing the plugin (every pytest run of an environment
where swarmfire is installed) costs nothing until a test asks for a fleet.
"""
from __future__ import annotations

import importlib

__all__ = ["Fleet", "Gcs", "VehicleState", "Connection", "WaitTimeout", "LeakError", "ClockError",
           "FaultSpec", "FaultProxy", "free_udp_block", "DEFAULT_WORLD", "TlogWriter"]

_WHERE = {"Fleet": "fleet", "DEFAULT_WORLD": "common", "Gcs": "gcs", "VehicleState": "common",
          "Connection": "common", "WaitTimeout": "common", "LeakError": "common",
          "ClockError": "driver", "free_udp_block": "ports", "TlogWriter": "tlog",
          "FaultSpec": "faults", "FaultProxy": "faults"}


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'vehicle_sim.testing' has no attribute {name!r}")
    if where == "faults":
        module = importlib.import_module("vehicle_sim.sitl.faults")
    else:
        module = importlib.import_module(f"vehicle_sim.testing.{where}")
    return getattr(module, name)
