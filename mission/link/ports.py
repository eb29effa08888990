"""Free UDP ports on the loopback interface: the project's one allocator lives in
``vehicle_sim.testing.ports`` (the testing API and the SITL stack need it, and ``vehicle_sim``
may not import ``mission``); this module re-exports it for the mission layer's callers."""
from vehicle_sim.testing.ports import ephemeral_range, free_udp_block  # noqa: F401

__all__ = ["ephemeral_range", "free_udp_block"]
