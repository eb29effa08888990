"""Testing gcs_script.py against simulated ArduCopters with the swarmfire pytest plugin
(docs/testing.md).  Run: ``pytest examples/testing`` (the plugin is installed with swarmfire)."""
import pytest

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
    lat, lon = 12.0 + 100 / 111_320.0, 77.0      # 100 m north of home
    assert mission.goto(lat, lon, 20.0) <= 3.0
    assert swarmfire_fleet.state(0).north_m == pytest.approx(100.0, abs=3.0)


def test_link_loss_triggers_the_gcs_failsafe(swarmfire_fleet, mission):
    assert mission.set_param("FS_GCS_ENABLE", 1) == 1      # RTL on GCS heartbeat loss
    mission.arm_and_takeoff(15.0)
    swarmfire_fleet.partition(0)                           # the radio link goes, both ways
    swarmfire_fleet.advance(0.5)                           # (what was on its way has landed)
    assert not mission.link_alive(timeout_s=1.0)           # the script notices ...
    swarmfire_fleet.run_until(lambda: swarmfire_fleet.state(0).mode == "RTL",  # ... the vehicle too
                              sim_timeout_s=30, what="RTL after GCS heartbeat loss",
                              value=lambda: swarmfire_fleet.state(0).mode)
