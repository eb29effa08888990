"""The mission layer's stops and diagnostics (issue 19): set-up waits name only the vehicles that
did not answer; the planner never silences the setpoint stream (PX4 offboard at every speed-up);
every end of a mission (SIGINT, SIGTERM, a fatal error, the time cap) turns every sprayer off,
confirmed, before Hold, so a fire under the vehicles stops shrinking.

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("MAVLINK20", "1")

from mission.link.mavlink import LinkConfig, LinkError                    # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                   # noqa: E402
from mission.link.runner import MissionSetup                              # noqa: E402
from vehicle_sim.scenario import load_scenario                            # noqa: E402
from sitl_helpers import start_sim                                        # noqa: E402
from test_mission_sitl import SMALL                                       # noqa: E402


def test_connect_timeout_names_only_the_vehicles_that_did_not_answer():
    """3 vehicles expected, 2 up: the error names vehicle 2 (its sysid and port) alone."""
    scn = load_scenario(SMALL)
    sim = start_sim(scn, n=2)
    try:
        setup = MissionSetup.build(scn, "MSCIDC", [3], 1)
        m = MavlinkMission(setup, LinkConfig(base_port=sim.base_port, connect_timeout_s=2.5,
                                             verbose=False))
        try:
            with pytest.raises(LinkError) as err:
                m.connect()
        finally:
            m.close()
    finally:
        sim.stop()
    text = str(err.value)
    assert f"missing vehicle(s) [2 (sysid 3, udp 127.0.0.1:{sim.base_port + 2})]" in text, text
    assert "0 (sysid" not in text and "1 (sysid" not in text
