"""A small MAVSDK-Python (native ``mavsdk`` 4 binding) script for a PX4 vehicle, to be tested
against simulated vehicles (docs/testing.md): arm, take off, go to a point, then fly offboard.
It knows nothing of swarmfire: it takes a MAVSDK connection string."""
from __future__ import annotations

import asyncio

import mavsdk.asyncio as mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def _until(get, ok, timeout_s: float):
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while True:
        value = await get()
        if ok(value):
            return value
        if loop.time() > end:
            raise TimeoutError(f"not done within {timeout_s:g} s (last {value!r})")
        await asyncio.sleep(0.02)


async def connect(m, url: str):
    await m.add_any_connection(url)
    system = await m.first_autopilot(timeout_s=10.0)
    if system is None:
        raise TimeoutError("no autopilot")
    tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
    await _until(tel.health_all_ok, bool, 20.0)
    return tel, act, off


async def takeoff_and_goto(url: str, alt_m: float, lat: float, lon: float, home_amsl_m: float):
    """Arm, take off to ``alt_m``, reposition to (lat, lon); the position reached."""
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(cfg) as m:
        tel, act, _ = await connect(m, url)
        await act.arm()
        await act.set_takeoff_altitude(alt_m)
        await act.takeoff()
        await _until(tel.position, lambda p: p.relative_altitude_m >= alt_m - 1.0, 30.0)
        await act.goto_location(lat, lon, home_amsl_m + alt_m, 0.0)
        return await _until(tel.position, lambda p: abs(p.latitude_deg - lat) < 2e-5
                            and abs(p.longitude_deg - lon) < 2e-5, 60.0)


async def offboard_hold(url: str, north_m: float, east_m: float, alt_m: float, on_air=None):
    """Arm, fly offboard to a NED point; ``await on_air()`` while still streaming setpoints."""
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(cfg) as m:
        tel, act, off = await connect(m, url)
        await off.set_position_ned(PositionNedYaw(0.0, 0.0, -alt_m, 0.0))
        await act.arm()
        await off.start()
        await off.set_position_ned(PositionNedYaw(north_m, east_m, -alt_m, 0.0))
        await _until(tel.position_velocity_ned, lambda p: abs(p.position.north_m - north_m) < 2.0
                     and abs(p.position.east_m - east_m) < 2.0, 60.0)
        if on_air is not None:
            await on_air()
