"""Testing mavsdk_script.py against a simulated PX4 with the swarmfire pytest plugin
(docs/testing.md).  MAVSDK streams and times out in wall time: the vehicles run at 5 x real time."""
import asyncio
import math

import pytest
from vehicle_sim.protocol import geodetic_to_ned

pytest.importorskip("mavsdk.asyncio", reason="the native mavsdk 4 binding is not installed")
import mavsdk_script  # noqa: E402

pytestmark = [pytest.mark.swarmfire(autopilot="px4", clock="realtime", speedup=5.0,
                                    link_faults=True), pytest.mark.timeout(180)]


def test_takeoff_and_goto(swarmfire_fleet):
    lat, lon = 12.0 + 80 / 111_320.0, 77.0                 # 80 m north of home
    pos = asyncio.run(mavsdk_script.takeoff_and_goto(
        swarmfire_fleet.connection(0).mavsdk, 20.0, lat, lon, swarmfire_fleet.home[2]))
    assert pos.relative_altitude_m == pytest.approx(20.0, abs=1.0)
    north, east, _ = geodetic_to_ned(lat, lon, 0.0, *swarmfire_fleet.home)

    def off_target():
        s = swarmfire_fleet.state(0)
        return math.hypot(s.north_m - north, s.east_m - east)
    swarmfire_fleet.run_until(lambda: off_target() < 1.0, sim_timeout_s=20,
                              what="the vehicle at the script's target", value=off_target)
    assert swarmfire_fleet.state(0).mode == "AUTO.LOITER"       # PX4 holds after a reposition


def test_offboard_link_loss_falls_back_to_hold(swarmfire_fleet):
    async def cut_the_link():
        swarmfire_fleet.partition(0)           # MAVSDK's setpoints stop reaching the vehicle
        await asyncio.to_thread(
            swarmfire_fleet.run_until, lambda: swarmfire_fleet.state(0).mode == "AUTO.LOITER",
            sim_timeout_s=10, what="Hold after the offboard setpoints stopped",
            value=lambda: swarmfire_fleet.state(0).mode)
    asyncio.run(mavsdk_script.offboard_hold(swarmfire_fleet.connection(0).mavsdk,
                                            30.0, 20.0, 15.0, on_air=cut_the_link))
    s = swarmfire_fleet.state(0)
    assert s.mode == "AUTO.LOITER" and s.armed and s.altitude_m > 10.0
