"""Many vehicles in one process, fire sensing on the wire, and the lockstep clock."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_helpers import OFFBOARD, Gcs, small_scenario, start_sim
from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario import load_scenario
from vehicle_sim.sitl import Sim
from vehicle_sim.testing.ports import on_free_block
from vehicle_sim.protocol import FIRE_FLAG_DETECTED, ned_to_geodetic
from vehicle_sim.seam import Commands
from vehicle_sim.scenario.seeding import mission_streams
from vehicle_sim.world.core import World


def test_many_vehicles_each_on_its_own_port_and_sysid():
    n = 40
    sim = start_sim(small_scenario(), n, speedup=5.0)
    links = []
    try:
        links = [Gcs(sim, i) for i in range(n)]
        for i, g in enumerate(links):
            hb = g.wait_heartbeat(wall_s=5)
            assert hb.get_srcSystem() == i + 1 and hb.autopilot == 12
        for i, g in enumerate(links):                    # each answers only on its own port
            g.run_cmd(400, 1)
            assert g.wait("HEARTBEAT", lambda m: m.base_mode & 128).get_srcSystem() == i + 1
        assert sum(v.armed for v in sim.vehicles) == n
        ports = {v.port for v in sim.vehicles}
        assert len(ports) == n and ports == {sim.base_port + i for i in range(n)}
    finally:
        for g in links:
            g.close()
        sim.close()


def test_fire_report_when_flying_over_a_fire():
    scn = small_scenario(fires=((400.0, 300.0, 60.0, 40.0),))
    sim = start_sim(scn, 1, speedup=8.0)
    g = Gcs(sim)
    try:
        g.wait_heartbeat()
        g.set_offboard_timeout(10.0)     # this test is about sensing, not the failsafe
        g.arm()
        g.takeoff()
        send = lambda: g.setpoint(300.0, 400.0, -50.0)      # noqa: E731  north 300, east 400
        g.wait("LOCAL_POSITION_NED", every=send, sim_s=1)
        g.change_mode(OFFBOARD)
        rep = g.wait("FIRE_REPORT", lambda m: m.flags & FIRE_FLAG_DETECTED, every=send, sim_s=150,
                     wall_s=60, what="a detected fire")   # sim-time bound; wall only a backstop
        assert rep.fire_id == 0 and rep.probability > sim.physics.gamma
        assert (rep.centre_north, rep.centre_east) == pytest.approx((300.0, 400.0), abs=0.01)
        assert rep.semi_axis_east >= 60.0 and rep.semi_axis_north >= 40.0
        lat, lon, _ = ned_to_geodetic(300.0, 400.0, 0.0, *sim.home)
        assert rep.lat == round(lat * 1e7) and rep.lon == round(lon * 1e7)
        txt = g.wait_statustext("FIRE 0", every=send, sim_s=5, seen_ok=True)
        txt = txt if isinstance(txt, str) else txt.text
        assert txt.startswith("FIRE 0 12.00") and len(txt) <= 50
        th = g.wait("THERMAL_READING", every=send)
        assert th.fire_id == 0 and th.excess_temperature > 10.0
    finally:
        g.close()
        sim.close()


def _lockstep_run(scn, seed, ticks, p0):
    """Fly ``ticks`` lockstep ticks holding position; the vehicles' THERMAL_READINGs."""
    sim = start_sim(scn, 2, lockstep=True, seed=seed, start_positions=p0, airborne=True)
    links = [Gcs(sim, i) for i in range(2)]
    temps = []
    try:
        for g in links:
            g.wait_heartbeat()
        for tick in range(ticks):
            for g in links:
                g.mav.lockstep_tick_send(g.target, 1, tick)
            row = []
            for g in links:
                th = g.wait("THERMAL_READING", lambda m: m.tick == tick + 1, wall_s=3)
                g.wait("LOCKSTEP_READY", lambda m: m.tick == tick + 1, wall_s=3)
                row.append(th.excess_temperature)
            temps.append(row)
        assert sim.t == pytest.approx(ticks * sim.physics.planner_dt_s)
    finally:
        for g in links:
            g.close()
        sim.close()
    return np.array(temps)


def test_lockstep_is_deterministic_and_matches_the_in_process_world():
    scn = small_scenario(fires=((400.0, 300.0, 60.0, 40.0),))
    p0 = [[350.0, 300.0], [900.0, 900.0]]
    a = _lockstep_run(scn, 7, 5, p0)
    b = _lockstep_run(scn, 7, 5, p0)
    assert np.array_equal(a, b)
    # the in-process world with the same seed's sensor-noise stream, holding position
    physics = PhysicsParams.from_scenario(scn)
    world = World(scn, physics, 2)
    world.reset(np.array(p0), mission_streams(7)[2])
    ref = []
    for _ in range(5):
        obs = world.step(Commands(np.array(p0), np.zeros((2, 2)), np.zeros(2, bool)))
        ref.append(obs.T)
    assert a == pytest.approx(np.array(ref, dtype=np.float32), rel=1e-6, abs=1e-5)
    c = _lockstep_run(scn, 8, 2, p0)
    assert not np.array_equal(a[:2], c)


def test_lockstep_waits_for_every_vehicle():
    sim = start_sim(small_scenario(), 2, lockstep=True)
    g0, g1 = Gcs(sim, 0), Gcs(sim, 1)
    try:
        g0.wait_heartbeat()
        g1.wait_heartbeat()
        g0.mav.lockstep_tick_send(1, 1, 0)
        g0.wait("LOCKSTEP_READY", lambda m: m.tick == 0, wall_s=3)   # repeated while waiting
        assert sim.tick == 0
        g1.mav.lockstep_tick_send(2, 1, 0)
        g1.wait("LOCKSTEP_READY", lambda m: m.tick == 1, wall_s=3)
        assert sim.tick == 1 and math.isclose(sim.t, sim.physics.planner_dt_s)
    finally:
        g0.close()
        g1.close()
        sim.close()


def test_mission_layer_sysid_is_clear_of_every_vehicle_and_the_gcs():
    """A vehicle ignores frames from its own sysid: the mission layer's must be none of 1..250."""
    from vehicle_sim.protocol import GCS_SYSID, MAX_VEHICLES, MISSION_SYSID, sysid_of
    vehicles = {sysid_of(i) for i in range(MAX_VEHICLES)}
    assert MISSION_SYSID not in vehicles and MISSION_SYSID != GCS_SYSID and MISSION_SYSID <= 255


def test_together_holds_every_vehicles_datagrams_then_sends_them_in_order():
    """Lockstep's burst: inside Sim.together() nothing leaves; at its end every held datagram
    goes out back to back, in the order sent (so one wake-up of the mission layer per tick)."""
    import socket as _socket
    from vehicle_sim.protocol import load_dialect
    sink = _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    sim = on_free_block(3, lambda base: Sim(load_scenario(), 3, base_port=base,
                                            gcs_out=sink.getsockname()))
    try:
        with sim.together():
            for v in reversed(sim.vehicles):
                v.statustext(6, f"from {v.sysid}")
            with pytest.raises(BlockingIOError):
                sink.recv(65536)                       # held: nothing has left yet
        parser = load_dialect().MAVLink(None)
        got = [parser.parse_buffer(sink.recv(65536))[0] for _ in range(3)]
        assert [m.get_srcSystem() for m in got] == [3, 2, 1]
        assert [m.text for m in got] == ["from 3", "from 2", "from 1"]
        assert all(v.mav.file.held is None for v in sim.vehicles)
    finally:
        sim.close()
        sink.close()
