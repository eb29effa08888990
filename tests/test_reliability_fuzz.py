"""Bad input on every UDP input: vehicle endpoints, the mission layer, the GCS.

Property tests (hypothesis, strategies in tests/fuzzing.py): valid frames with random field
values, mutations of them, MAVLink 1 frames and random bytes go through each input's datagram
path; nothing raises, the vehicle's world stays finite, and a valid frame afterwards is still
served.  The default suite runs a bounded slice (``FUZZ_EXAMPLES`` each, a few seconds); the
``soak`` tests run ``SWARMFIRE_SOAK_EXAMPLES`` (default 20000) each and print how many they
tried.  UDP flood tests check the real sockets: a flood of junk and oversized datagrams is
dropped and counted, valid traffic keeps being served, and the counts are visible.
"""
from __future__ import annotations

import json
import math
import socket
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from fuzzing import DIALECT, TRIED, datagrams, soak_examples
from sitl_helpers import ACCEPTED, Gcs, small_scenario, start_sim

FUZZ_EXAMPLES = 250
SRC = ("127.0.0.1", 40999)


# -- the three inputs, each through its own datagram path ---------------------------------------
@pytest.fixture(scope="module")
def vehicle_input():
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    sim = start_sim(small_scenario(), 1, speedup=1.0)
    sim.stop()                                   # drive it by hand: datagram, then one step
    yield sim, sink
    sim.close()
    sink.close()


def _feed_vehicle(sim, sink, data):
    v = sim.vehicles[0]
    sim._datagram(v, data, sink.getsockname())
    sim._physics_step()
    assert np.all(np.isfinite(sim.world.p)) and np.all(np.isfinite(sim.world.v))
    assert math.isfinite(v.alt_m) and math.isfinite(v.alt_target_m)
    try:
        while True:
            sink.recv(65536)
    except BlockingIOError:
        pass


def _vehicle_still_serves(sim, sink):
    v = sim.vehicles[0]
    buf = []
    mav = DIALECT.MAVLink(type("W", (), {"write": lambda self, b: buf.append(bytes(b))})(), 255, 190)
    mav.command_long_send(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0)   # REQUEST_MESSAGE HEARTBEAT
    sim._datagram(v, buf[-1], sink.getsockname())
    sink.settimeout(1.0)
    p = DIALECT.MAVLink(None)
    p.robust_parsing = True
    got = []
    try:
        for _ in range(200):
            got += [m for m in (p.parse_buffer(sink.recv(65536)) or []) if m.get_type() == "COMMAND_ACK"]
            if got:
                break
    finally:
        sink.setblocking(False)
    assert got and got[-1].command == 512


@pytest.fixture(scope="module")
def mission_input():
    from mission.link.mavlink import LinkConfig
    from mission.link.mavlink.mission import MavlinkMission
    from mission.link.runner import MissionSetup
    from vehicle_sim.scenario import load_scenario
    from pathlib import Path
    scn = load_scenario(Path(__file__).parent / "data" / "small.toml")
    m = MavlinkMission(MissionSetup.build(scn, "MSCIDC", None, 1), LinkConfig(verbose=False))
    yield m
    m.close()


def _feed_mission(m, data):
    m.fleet._datagram(m.fleet.links[0], data)
    m.observe()                                  # the observation builder survives what was kept


@pytest.fixture(scope="module")
def gcs_input():
    from gcs.station import GroundStation
    from vehicle_sim.scenario import load_scenario
    from pathlib import Path
    gs = GroundStation(("127.0.0.1", 0), scenario=load_scenario(Path(__file__).parent / "data" / "small.toml"))
    yield gs
    gs.close()


def _feed_gcs(gs, data, n=[0]):
    out = []
    gs.link._datagram(data, SRC, time.time(), out)
    for r in out:
        gs.handle(r.msg, r.src, frame=r.frame, t_unix=r.t_unix_s)
    n[0] += 1
    if n[0] % 25 == 0:                           # the views survive what was accepted
        gs.check_out()
        gs.table()
        json.dumps(gs.summary())


_SET = dict(deadline=None, suppress_health_check=list(HealthCheck), database=None)


@settings(max_examples=FUZZ_EXAMPLES, **_SET)
@given(data=datagrams(target=1))
def test_fuzz_vehicle_endpoint(vehicle_input, data):
    _feed_vehicle(*vehicle_input, data)


@settings(max_examples=FUZZ_EXAMPLES, **_SET)
@given(data=datagrams(target=250, src_system=1))
def test_fuzz_mission_layer_input(mission_input, data):
    _feed_mission(mission_input, data)


@settings(max_examples=FUZZ_EXAMPLES, **_SET)
@given(data=datagrams(target=255, src_system=1))
def test_fuzz_gcs_input(gcs_input, data):
    _feed_gcs(gcs_input, data)


def test_after_fuzzing_every_input_still_serves_and_counts(vehicle_input, mission_input, gcs_input):
    sim, sink = vehicle_input
    for bad in (b"\x00garbage", b"\xfd\x09\x00", bytes(70000)):   # also when run alone
        _feed_vehicle(sim, sink, bad)
        _feed_mission(mission_input, bad)
        _feed_gcs(gcs_input, bad)
    _vehicle_still_serves(sim, sink)
    assert sim.vehicles[0].rx_bad == sim.vehicles[0].intake.bad > 0
    assert {"bad_prefix", "truncated", "oversize"} <= set(sim.bad_counts())
    link = mission_input.fleet.links[0]
    assert link.rx_bad > 0 and mission_input.fleet.bad_counts()
    gs = gcs_input
    assert gs.link.bad > 0 and gs.summary()["gcs"]["bad_by_kind"]
    print(f"fuzz inputs tried (default slice, 3 inputs): {TRIED['n']}")


# -- soak: the same properties, long, on demand (pytest -m soak -s) ------------------------------
@pytest.mark.soak
def test_soak_fuzz_every_input(vehicle_input, mission_input, gcs_input):
    n = soak_examples()
    t0, before = time.monotonic(), TRIED["n"]
    for feed, strat in ((lambda d: _feed_vehicle(*vehicle_input, d), datagrams(target=1)),
                        (lambda d: _feed_mission(mission_input, d), datagrams(target=250, src_system=1)),
                        (lambda d: _feed_gcs(gcs_input, d), datagrams(target=255, src_system=1))):
        @settings(max_examples=n, **_SET)
        @given(data=strat)
        def run(data):
            feed(data)
        run()
    _vehicle_still_serves(*vehicle_input)
    print(f"\nsoak: {TRIED['n'] - before} inputs tried over 3 inputs in "
          f"{time.monotonic() - t0:.0f} s; vehicle drops {vehicle_input[0].bad_counts()}; "
          f"mission drops {mission_input.fleet.bad_counts()}; gcs drops {gcs_input.link.bad_kinds()}")


# -- the real sockets: floods ---------------------------------------------------------------------
def _junk(i: int) -> bytes:
    rng = np.random.default_rng(i)
    if i % 50 == 0:
        return bytes(60000)                      # oversized
    return rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes()


def test_udp_flood_vehicle_keeps_answering():
    sim = start_sim(small_scenario(), 1, speedup=1.0)
    g = Gcs(sim)
    try:
        g.wait_heartbeat()
        for i in range(3000):
            g.send_raw(_junk(i))
        # a valid command is still served; the flood (3.6 MB at once) overflows the socket's receive
        # buffer, so the kernel may drop the first copy: the client retries, as MAVSDK and QGC do
        g.run_cmd(400, 1, want=ACCEPTED, attempts=3, wall_s=1.5)
        v = sim.vehicles[0]
        deadline = time.monotonic() + 5
        while v.intake.counts["oversize"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert v.rx_bad > 100 and v.intake.counts["oversize"] >= 1
    finally:
        g.close()
        sim.close()


def test_udp_flood_gcs_counts_and_keeps_its_fleet():
    from gcs.fakes import FakeVehicle
    from gcs.station import GroundStation
    gs = GroundStation(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    try:
        fv = FakeVehicle(DIALECT, 3)
        for i in range(3000):
            tx.sendto(_junk(i), gs.address)
            if i % 300 == 0:
                fv.heartbeat()
                tx.sendto(fv.out.frames[-1], gs.address)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (len(gs.fleet) == 1 and gs.link.bad > 100):
            gs.poll(0.05)
        assert [v.sysid for v in gs.fleet] == [3]
        assert gs.link.bad > 100 and "bad=" in gs.table()
        assert gs.summary()["gcs"]["bad_by_kind"].get("oversize", 0) >= 1
        assert gs.fleet_rows()[0]["rx_bad"] > 100        # attributed to the vehicle's source
    finally:
        tx.close()
        gs.close()


def test_udp_flood_mission_layer_link_keeps_parsing():
    from mission.link.mavlink.fleet import Fleet
    fleet = Fleet(1, DIALECT, 14580)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    try:
        dest = fleet.links[0].sock.getsockname()
        buf = []
        mav = DIALECT.MAVLink(type("W", (), {"write": lambda self, b: buf.append(bytes(b))})(), 1, 1)
        for i in range(2000):
            tx.sendto(_junk(i), dest)
        deadline = time.monotonic() + 10
        while fleet.links[0].last_heartbeat_wall is None and time.monotonic() < deadline:
            mav.heartbeat_send(2, 12, 1, 50593792, 4)     # a vehicle's 1 Hz heartbeat, faster
            tx.sendto(buf[-1], dest)
            fleet.poll(0.05)
        assert fleet.links[0].last_heartbeat_wall is not None
        assert fleet.links[0].rx_bad > 100 and fleet.bad_counts().get("oversize", 0) >= 1
    finally:
        tx.close()
        fleet.close()
