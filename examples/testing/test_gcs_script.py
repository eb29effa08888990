"""Testing gcs_script.py against simulated ArduCopters with the swarmfire pytest plugin
(docs/testing.md).  Run: ``pytest examples/testing`` (the plugin is installed with swarmfire)."""
import math

import pytest
from vehicle_sim.protocol import geodetic_to_ned

from gcs_script import Mission

# the script runs in wall time, so the vehicles do too: 10 x real time
pytestmark = pytest.mark.swarmfire(autopilot="ardupilot", clock="realtime", speedup=10.0,
                                   link_faults=True)


@pytest.fixture
def mission(swarmfire_fleet):
    m = Mission(swarmfire_fleet.connection(0).pymavlink)
    m.connect()
    yield m
    m.close()


def test_arm_takeoff_goto(swarmfire_fleet, mission):
    assert mission.arm_and_takeoff(20.0) >= 19.0
    state = swarmfire_fleet.state(0)             # the simulator's truth, not the telemetry
    assert state.armed and state.mode == "GUIDED"
    lat, lon = 12.0 + 100 / 111_320.0, 77.0      # about 100 m north of home
    assert mission.goto(lat, lon, 20.0) <= 3.0   # the script saw it arrive ...
    north, east, _ = geodetic_to_ned(lat, lon, 0.0, *swarmfire_fleet.home)

    def off_target():
        s = swarmfire_fleet.state(0)
        return math.hypot(s.north_m - north, s.east_m - east)
    swarmfire_fleet.run_until(lambda: off_target() < 1.0, sim_timeout_s=20,   # ... and it is there
                              what="the vehicle at the script's target", value=off_target)


def test_link_loss_triggers_the_gcs_failsafe(swarmfire_fleet, mission):
    assert mission.set_param("FS_GCS_ENABLE", 1) == 1      # RTL on GCS heartbeat loss
    mission.arm_and_takeoff(15.0)
    swarmfire_fleet.partition(0)                           # the radio link goes, both ways
    swarmfire_fleet.advance(0.5)                           # (what was on its way has landed)
    assert not mission.link_alive(timeout_s=1.0)           # the script notices ...
    swarmfire_fleet.run_until(lambda: swarmfire_fleet.state(0).mode == "RTL",  # ... the vehicle too
                              sim_timeout_s=30, what="RTL after GCS heartbeat loss",
                              value=lambda: swarmfire_fleet.state(0).mode)
