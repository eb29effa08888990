"""Stock ground stations upload and fly a mission (docs/sitl.md, "Missions"):

* MAVProxy on ArduPilot: ``wp load FILE`` (a QGC WPL 110 file: home, takeoff, waypoints, RTL),
  then ``mode guided``, ``arm throttle``, ``takeoff 20``, ``mode auto``, typed into its stdin
  after it connected (as tests/test_sitl_clients.py drives it);
* MAVSDK's mission plugin (native ``mavsdk`` binding) on PX4: ``upload_mission``, ``arm``,
  ``start_mission``, until ``is_mission_finished``.

Each waits on the vehicle's own state (every item reached), bounded in wall time.
"""
from __future__ import annotations

import asyncio
import time

import pytest

from mission.bench import clients
from sitl_helpers import small_scenario, start_sim
from vehicle_sim.protocol import CopterMode, ned_to_geodetic

SQUARE = [(100.0, 0.0), (100.0, 100.0), (0.0, 100.0), (50.0, 50.0), (20.0, 20.0)]
ALT = 20.0


def _latlon(sim, x, y):
    lat, lon, _ = ned_to_geodetic(y, x, 0.0, *sim.home)
    return lat, lon


def _until(cond, wall_s, what, act=None, every_s=0.05):
    deadline = time.monotonic() + wall_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {wall_s} s wall: {what}")
        if act is not None:
            act()
        time.sleep(every_s)


def _wpl(sim) -> str:
    """A QGC WPL 110 mission file as MAVProxy's ``wp save`` writes it."""
    lat0, lon0 = _latlon(sim, 0.0, 0.0)
    rows = [(0, 1, 0, 16, 0, lat0, lon0, sim.home[2]), (1, 0, 3, 22, 0, 0.0, 0.0, ALT)]
    rows += [(i + 2, 0, 3, 16, 0, *_latlon(sim, x, y), ALT) for i, (x, y) in enumerate(SQUARE)]
    rows.append((len(rows), 0, 3, 20, 0, 0.0, 0.0, 0.0))
    lines = ["QGC WPL 110"] + [f"{s}\t{cur}\t{fr}\t{cmd}\t{p1}\t0\t0\t0\t{la:.8f}\t{lo:.8f}\t{al:.3f}\t1"
                               for s, cur, fr, cmd, p1, la, lo, al in rows]
    return "\n".join(lines) + "\n"


@pytest.mark.slow
def test_mavproxy_wp_load_and_mode_auto(tmp_path):
    sim = start_sim(small_scenario(), 1, speedup=5.0, autopilot="ardupilot")   # as test_sitl_clients
    v = sim.vehicles[0]
    path = tmp_path / "square.txt"
    path.write_text(_wpl(sim))
    try:
        with clients.mavproxy_process(sim, str(tmp_path)) as (p, lines):
            def type_(cmd):
                clients.type_into(p, cmd)
            try:
                _until(lambda: any("online system" in t for _, t in lines), 30, "MAVProxy connected")
                type_(f"wp load {path}")
                _until(lambda: len(v.mission.items) == 8, 30, "the mission uploaded")
                _until(lambda: v.ap_mode == CopterMode.GUIDED, 30, "GUIDED",
                       lambda: type_("mode guided"), every_s=1.0)
                _until(lambda: v.armed, 30, "armed", lambda: type_("arm throttle"), every_s=1.0)
                type_(f"takeoff {ALT:g}")   # at once: ArduCopter disarms after DISARM_DELAY (10 s)
                _until(lambda: v.alt_m > 5.0, 30, "climbing")
                type_("mode auto")
                _until(lambda: v.mission.reached == 7, 60, "every item reached (RTL, landed)")
                assert v.ap_mode == CopterMode.AUTO and not v.in_air
            except AssertionError as exc:
                raise AssertionError(f"{exc}; MAVProxy said:\n"
                                     + "\n".join(t for _, t in lines[-40:])) from None
    finally:
        sim.close()


@pytest.mark.slow
def test_mavsdk_mission_plugin_flies_px4():
    mavsdk = pytest.importorskip("mavsdk.asyncio", reason="mavsdk 4 native binding not installed")
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    sim = start_sim(small_scenario(), 1, speedup=10.0, autopilot="px4")
    v = sim.vehicles[0]

    async def fly():
        cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        async with mavsdk.Mavsdk(cfg) as m:
            await m.add_any_connection(f"udpout://127.0.0.1:{sim.base_port}")
            system = await m.first_autopilot(timeout_s=5.0)
            assert system is not None
            mission, action = MissionAsync(system), ActionAsync(system)
            items = [MissionItem(latitude_deg=la, longitude_deg=lo, relative_altitude_m=ALT,
                                 speed_m_s=8.0, is_fly_through=False, acceptance_radius_m=2.0)
                     for la, lo in (_latlon(sim, x, y) for x, y in SQUARE)]
            await mission.upload_mission(MissionPlan(items))
            await action.arm()
            await mission.start_mission()
            deadline = time.monotonic() + 60.0
            while not await mission.is_mission_finished():
                assert time.monotonic() < deadline, "mission not finished within 60 s wall"
                await asyncio.sleep(0.1)

    try:
        asyncio.run(asyncio.wait_for(fly(), 90))
        n = len(v.mission.items)
        assert n >= len(SQUARE) and v.mission.reached == n - 1
        last = v.mission.items[-1]
        assert abs(sim.position(v)[0] - 20.0) < 3.0 and abs(sim.position(v)[1] - 20.0) < 3.0, last
    finally:
        sim.close()
