"""The ArduCopter flavour over UDP loopback, flown by stock pymavlink (``mavutil``) as ArduPilot's
autotest and companion scripts do: ``set_mode('GUIDED')``, ``arducopter_arm``,
``motors_armed_wait``, NAV_TAKEOFF, a GUIDED goto, RTL; and the refusals, GUID_TIMEOUT, the GCS
failsafe, parameters and the PX4 geofence.  Waits are bounded in sim time (the vehicle's
time_boot_ms) and wall time."""
from __future__ import annotations

import math
import os
import time

import pytest

from sitl_helpers import ACCEPTED, FAILED, Gcs, WaitTimeout, small_scenario, start_sim
from vehicle_sim.protocol import CopterMode, ned_to_geodetic, param_int_to_float

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

SPEEDUP = 4.0
GUIDED_SPEEDUP = 8.0
GUIDED, LOITER, RTL, LAND, STABILIZE = (CopterMode.GUIDED, CopterMode.LOITER, CopterMode.RTL,
                                        CopterMode.LAND, CopterMode.STABILIZE)


def wait_match(c, types, cond=lambda m: True, *, sim_s=60.0, wall_s=20.0, what=""):
    """First message of ``types`` with ``cond``; bounded in the vehicle's sim time (any
    time_boot_ms seen) and in wall time."""
    wall0, sim0, sim_now = time.monotonic(), None, None
    for _ in range(1_000_000):
        m = c.recv_match(type=types, blocking=True, timeout=0.1)
        if m is not None:
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None:
                sim_now = tb / 1000.0
                sim0 = sim_now if sim0 is None else sim0
            if cond(m):
                return m
        if time.monotonic() - wall0 > wall_s or (sim0 is not None and sim_now - sim0 > sim_s):
            break
    raise WaitTimeout(f"timed out waiting for {what or types}")


def ack(c, command, want=ACCEPTED):
    m = wait_match(c, "COMMAND_ACK", lambda m: m.command == command, wall_s=3, what=f"ACK {command}")
    assert m.result == want, f"command {command}: result {m.result}, wanted {want}"


@pytest.fixture
def sim():
    s = start_sim(small_scenario(), 1, speedup=SPEEDUP, autopilot="ardupilot")
    yield s
    s.close()


@pytest.fixture
def guided_sim():
    """x8 for the stock-pymavlink GUIDED flight: it streams no setpoints (GUIDED holds a position
    target, ArduPilot has no timeout for it), so a busy host's wall-time gaps cannot starve it,
    unlike the offboard streams PX4 needs (x4 below, x8 in test_sitl_vehicle.py)."""
    s = start_sim(small_scenario(), 1, speedup=GUIDED_SPEEDUP, autopilot="ardupilot")
    yield s
    s.close()


@pytest.fixture
def conn(guided_sim):
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{guided_sim.base_port}", source_system=255,
                                   source_component=190)
    c.mav.heartbeat_send(6, 8, 0, 0, 0)          # a GCS talks first; the vehicle answers it
    c.wait_heartbeat(timeout=5)
    yield c
    c.close()


def test_pymavlink_flies_arducopter_guided_and_rtl(conn):
    c = conn
    hb = c.messages["HEARTBEAT"]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 3, STABILIZE)
    assert hb.base_mode == 1 | 16 | 64 and c.flightmode == "STABILIZE"
    # nothing but the HEARTBEAT until asked (SRx_* = 0)
    t_end = time.monotonic() + 0.6
    while time.monotonic() < t_end:
        m = c.recv_match(blocking=True, timeout=0.1)
        assert m is None or m.get_type() in ("HEARTBEAT", "COMMAND_ACK", "STATUSTEXT"), m
    c.mav.request_data_stream_send(1, 1, 0, 10, 1)           # all streams at 10 Hz
    wait_match(c, "GLOBAL_POSITION_INT", what="streams after REQUEST_DATA_STREAM")
    # ardupilotmega's EKF_STATUS_REPORT, healthy (DroneKit's is_armable waits for flag 512)
    assert wait_match(c, "EKF_STATUS_REPORT", what="EKF_STATUS_REPORT").flags & 512
    wall0 = time.monotonic()
    c.set_mode("GUIDED")                                     # DO_SET_MODE 1, 4 (ArduPilot path)
    ack(c, 176)
    wait_match(c, "HEARTBEAT", lambda m: m.custom_mode == GUIDED and m.base_mode & 8, what="GUIDED")
    c.arducopter_arm()
    ack(c, 400)
    c.motors_armed_wait()
    t_arm = time.monotonic() - wall0
    c.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 20.0)    # takeoff to 20 m above home
    ack(c, 22)
    wait_match(c, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, what="20 m")
    t_up = time.monotonic() - wall0
    assert c.messages["HEARTBEAT"].custom_mode == GUIDED     # stays GUIDED after the takeoff
    # a GUIDED goto, position only (ArduPilot's documented mask)
    c.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 120, -60, -20, 0, 0, 0, 0, 0, 0, 0, 0)
    wait_match(c, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 120, m.y + 60) < 2, sim_s=120,
               what="the goto target (outside the area: the fence is off by default)")
    t_goto = time.monotonic() - wall0
    c.set_mode("RTL")
    ack(c, 176)
    wait_match(c, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y) < 2 and m.z > -0.3,
               sim_s=200, wall_s=60, what="home, landed")
    c.mav.param_set_send(1, 1, b"DISARM_DELAY", 1.0, 2)
    wait_match(c, "HEARTBEAT", lambda m: not m.base_mode & 128, sim_s=20, what="auto-disarm")
    print(f"\nardupilot pymavlink x{GUIDED_SPEEDUP:g}: armed {t_arm:.2f} s, 20 m {t_up:.2f} s, "
          f"target {t_goto:.2f} s wall")


def test_arducopter_refusals(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.run_cmd(176, 1, LAND)
    g.run_cmd(400, 1, want=FAILED)                              # LAND cannot arm
    g.wait_statustext("Arm: Mode not armable", seen_ok=True)
    g.run_cmd(176, 1, 99, want=FAILED)
    g.wait_statustext("No such mode 99", seen_ok=True)
    g.run_cmd(176, 1, CopterMode.AUTO, want=FAILED)              # no mission
    g.run_cmd(176, 0, GUIDED, want=2)                            # no custom-mode bit: DENIED
    g.run_cmd(176, 1, LOITER)
    g.arm()
    g.run_cmd(22, p7=20.0, want=FAILED)                          # takeoff only in GUIDED
    g.drain()
    g.mav.set_mode_send(1, 1, GUIDED)                            # SET_MODE gets an ACK (11)
    assert g.wait("COMMAND_ACK", lambda m: m.command == 11).result == ACCEPTED
    g.run_cmd(22, p7=0.0, want=FAILED)                           # not above the current altitude
    g.run_cmd(22, p7=15.0)
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 14_500, sim_s=60, what="15 m")
    g.run_cmd(400, 0, want=FAILED)                               # disarm in the air
    g.run_cmd(22, p7=30.0, want=FAILED)                          # already flying
    g.run_cmd(176, 1, STABILIZE, want=FAILED)                    # no pilot to fly it


def test_guided_velocity_target_times_out(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.run_cmd(176, 1, GUIDED)
    g.arm()
    g.run_cmd(22, p7=20.0)
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, sim_s=60, what="20 m")
    g.setpoint(vx=5.0, vy=0.0, mask=0x0DC7)                      # velocity only, sent once
    g.wait("LOCAL_POSITION_NED", lambda m: m.vx > 3.0, sim_s=3, what="moving north")
    m = g.wait("LOCAL_POSITION_NED", lambda m: abs(m.vx) < 0.05 and m.x > 5.0, sim_s=20,
               what="stopped after GUID_TIMEOUT")
    x_stop, t_stop = m.x, m.time_boot_ms
    g.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= t_stop + 5000, sim_s=10)
    assert g.last["LOCAL_POSITION_NED"].x == pytest.approx(x_stop, abs=1.0)
    # 3 s at 5 m/s and the stop: well short of where 20 s of the velocity would have taken it
    assert 10.0 < x_stop < 40.0


def test_gcs_failsafe_rtl_when_sysid_mygcs_goes_quiet(sim):
    g = Gcs(sim)                                                  # sysid 255 = SYSID_MYGCS
    g.wait_heartbeat()
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.mav.param_set_send(1, 1, b"FS_GCS_ENABLE", 1.0, 2)
    v = g.wait("PARAM_VALUE", lambda m: m.param_id == "FS_GCS_ENABLE")
    assert (v.param_value, v.param_type) == (1.0, 2)              # INT8, C-cast
    g.run_cmd(176, 1, GUIDED)
    g.arm()
    g.run_cmd(22, p7=20.0)
    beat = lambda: g.mav.heartbeat_send(6, 8, 0, 0, 4)           # noqa: E731
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, sim_s=60, every=beat,
           every_wall_s=0.2, what="20 m")
    assert sim.vehicles[0].ap_mode == GUIDED                      # heartbeats keep it away
    g.wait_statustext("GCS Failsafe", sim_s=12)                   # our heartbeats stop
    hb = g.wait("HEARTBEAT", lambda m: m.custom_mode == RTL, what="RTL")
    assert hb.system_status == 5                                  # CRITICAL


def test_arducopter_parameters_and_version(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    g.drain()
    g.mav.param_request_read_send(1, 1, b"RTL_ALT", -1)
    p = g.wait("PARAM_VALUE", lambda m: m.param_id == "RTL_ALT")
    assert (p.param_value, p.param_type) == (1500.0, 6)           # cm, INT32, C-cast
    g.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
    p = g.wait("PARAM_VALUE", lambda m: m.param_id == "WPNAV_SPEED")
    assert p.param_type == 9 and p.param_value == pytest.approx(100 * sim.physics.cruise_speed_mps)
    g.mav.param_request_read_send(1, 1, b"GUID_TIMEOUT", -1)
    assert g.wait("PARAM_VALUE", lambda m: m.param_id == "GUID_TIMEOUT").param_value == 3.0
    g.run_cmd(512, 148)
    av = g.wait("AUTOPILOT_VERSION")
    assert av.capabilities & 0x2 and av.capabilities & 0x100 and not av.capabilities & 0x10
    assert av.flight_sw_version >> 24 == 4


def test_do_reposition_and_guided_mission_item(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.run_cmd(176, 1, GUIDED)
    g.arm()
    g.run_cmd(22, p7=20.0)
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, sim_s=60, what="20 m")
    home = sim.home
    lat, lon, _ = ned_to_geodetic(200.0, 100.0, 0.0, *home)
    g.drain()                                                    # MAVProxy's `guided LAT LON ALT`
    g.mav.mission_item_int_send(1, 1, 0, 6, 16, 2, 0, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 25.0)
    assert g.wait("MISSION_ACK").type == 0
    m = g.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 200, m.y - 100) < 2, sim_s=120,
               what="the guided mission item")
    assert m.z == pytest.approx(-25.0, abs=1.0)
    g.run_cmd(176, 1, LOITER)
    lat, lon, _ = ned_to_geodetic(50.0, 50.0, 0.0, *home)
    g.run_cmd(192, -1, 0, 0, math.nan, lat, lon, home[2] + 20.0, want=2)    # not GUIDED: DENIED
    g.run_cmd(192, -1, 1, 0, math.nan, lat, lon, home[2] + 20.0)            # bit 0: to GUIDED
    g.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 50, m.y - 50) < 2, sim_s=120,
           what="the reposition target")
    assert sim.vehicles[0].ap_mode == GUIDED


def test_mixed_fleet_heartbeats():
    s = start_sim(small_scenario(), 2, speedup=SPEEDUP, autopilot="px4,ardupilot")
    try:
        seen = {}
        for i in range(2):
            g = Gcs(s, i)
            seen[i] = g.wait_heartbeat().autopilot
            g.close()
        assert seen == {0: 12, 1: 3}
    finally:
        s.close()


def test_px4_geofence_return_action():
    s = start_sim(small_scenario(), 1, speedup=8.0)
    g = Gcs(s)
    try:
        g.wait_heartbeat()
        g.set_offboard_timeout(10.0)
        g.mav.param_set_send(1, 1, b"GF_ACTION", param_int_to_float(3), 6)   # 3 = Return (bytewise)
        g.wait("PARAM_VALUE", lambda m: m.param_id == "GF_ACTION")
        g.arm()
        g.takeoff()
        send = lambda: g.setpoint(0.0, -60.0, -50.0)              # noqa: E731  60 m west
        g.wait("LOCAL_POSITION_NED", every=send, sim_s=1)
        g.run_cmd(176, 1, 6, 0)
        g.wait_statustext("Geofence violated", every=send, sim_s=60)
        g.wait("HEARTBEAT", lambda m: m.custom_mode == (4 << 16 | 5 << 24), every=send,
               what="AUTO.RTL")
    finally:
        g.close()
        s.close()


def test_pymavlink_flies_px4_offboard_and_rtl():
    """The same stock-pymavlink flow on the PX4 flavour: it streams on its own, boots in Hold;
    set_mode('OFFBOARD') takes PX4's path in mavutil (HEARTBEAT.autopilot 12)."""
    s = start_sim(small_scenario(), 1, speedup=SPEEDUP)
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{s.base_port}", source_system=255,
                                   source_component=190)
    try:
        c.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = c.wait_heartbeat(timeout=5)
        assert (hb.autopilot, c.flightmode) == (12, "LOITER")
        wall0 = time.monotonic()
        c.arducopter_arm()
        ack(c, 400)
        c.motors_armed_wait()
        t_arm = time.monotonic() - wall0
        c.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, math.nan, math.nan, 20.0)
        ack(c, 22)
        wait_match(c, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, what="20 m")
        t_up = time.monotonic() - wall0
        send = lambda: c.mav.set_position_target_local_ned_send(   # noqa: E731
            0, 1, 1, 1, 0x09F8, 120, -60, -20, 0, 0, 0, 0, 0, 0, 0, 0)
        for _ in range(5):
            send()
            c.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.2)
        c.set_mode("OFFBOARD")
        ack(c, 176)

        def streamed(m):
            send()
            return math.hypot(m.x - 120, m.y + 60) < 2
        wait_match(c, "LOCAL_POSITION_NED", streamed, sim_s=120, what="the offboard target")
        t_goto = time.monotonic() - wall0
        c.set_mode_rtl()
        ack(c, 20)
        wait_match(c, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y) < 2 and m.z > -0.3,
                   sim_s=200, wall_s=60, what="home, landed")
        print(f"\npx4 pymavlink x{SPEEDUP:g}: armed {t_arm:.2f} s, 20 m {t_up:.2f} s, "
              f"target {t_goto:.2f} s wall")
    finally:
        c.close()
        s.close()


def test_arducopter_fence_rtl_when_enabled(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.mav.param_set_send(1, 1, b"FENCE_ENABLE", 1.0, 2)
    g.wait("PARAM_VALUE", lambda m: m.param_id == "FENCE_ENABLE" and m.param_value == 1.0)
    g.run_cmd(176, 1, GUIDED)
    g.arm()
    g.run_cmd(22, p7=20.0)
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, sim_s=60, what="20 m")
    g.setpoint(0.0, -60.0, -20.0, mask=0x0DF8)               # 60 m west: out of the polygon
    g.wait_statustext("Fence Breached: Polygon", sim_s=60)
    g.wait("HEARTBEAT", lambda m: m.custom_mode == RTL, what="RTL (FENCE_ACTION 1)")


def test_two_stations_each_get_their_own_answers():
    """Streams go to every station; a PARAM_VALUE or COMMAND_ACK only to the one that asked."""
    s = start_sim(small_scenario(), 1, speedup=SPEEDUP)
    a, b = Gcs(s, sysid=255), Gcs(s, sysid=200)
    try:
        a.wait_heartbeat()
        b.wait_heartbeat()
        a.drain()
        b.drain()
        a.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
        a.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T")
        a.run_cmd(512, 148)
        a.wait("AUTOPILOT_VERSION")
        got_b = []
        for _ in range(200):                     # b keeps getting the streams, not a's answers
            got_b += b.poll()
        kinds = {m.get_type() for m in got_b}
        assert "LOCAL_POSITION_NED" in kinds or "HEARTBEAT" in kinds
        assert not kinds & {"PARAM_VALUE", "COMMAND_ACK", "AUTOPILOT_VERSION"}
        assert len(s.vehicles[0].peers) == 2
    finally:
        a.close()
        b.close()
        s.close()


def test_arducopter_mission_list_holds_home_as_item_0(sim):
    """As AP_Mission: item 0 is home (DroneKit's home_location, Mission Planner); no fence."""
    g = Gcs(sim)
    g.wait_heartbeat()
    g.drain()
    g.mav.mission_request_list_send(1, 1, 0)
    assert g.wait("MISSION_COUNT").count == 1
    g.mav.mission_request_int_send(1, 1, 0, 0)
    item = g.wait("MISSION_ITEM_INT")
    assert (item.seq, item.command, item.frame) == (0, 16, 0)
    assert (item.x, item.y) == (120000000, 770000000) and item.z == pytest.approx(sim.home[2])
    g.mav.mission_request_list_send(1, 1, 1)                     # fence: empty
    assert g.wait("MISSION_COUNT").count == 0


def test_pymavlink_over_tcp_as_sim_vehicle_py_serves_it():
    """ArduPilot SITL's TCP convention (``--tcp-base-port``: vehicle i on P + 10 i): stock
    pymavlink ``tcp:HOST:PORT`` gets the HEARTBEAT without sending first, asks for the streams,
    puts vehicle 1 in GUIDED, arms and takes off; a PX4 vehicle of the same fleet has no TCP port."""
    import random
    import socket
    for _ in range(20):
        port = random.randrange(20000, 60000 - 20)
        try:
            s = start_sim(small_scenario(), 2, speedup=SPEEDUP, autopilot=["px4", "ardupilot"],
                          tcp_base_port=port)
            break
        except (OSError, RuntimeError):
            continue
    try:
        assert [e["tcp"] for e in s.endpoints()] == [None, f"tcp:127.0.0.1:{port + 10}"]
        with socket.socket() as probe:             # vehicle 0 (PX4) listens on no TCP port
            assert probe.connect_ex(("127.0.0.1", port)) != 0
        c = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port + 10}", source_system=255,
                                       source_component=190)
        try:
            hb = c.wait_heartbeat(timeout=5)
            assert hb is not None and hb.get_srcSystem() == 2 and hb.autopilot == 3
            c.target_system, c.target_component = 2, 1
            c.mav.request_data_stream_send(2, 1, 0, 10, 1)
            wait_match(c, "GLOBAL_POSITION_INT", what="streams over TCP")
            c.set_mode("GUIDED")
            ack(c, 176)
            c.arducopter_arm()
            ack(c, 400)
            c.motors_armed_wait()
            c.mav.command_long_send(2, 1, 22, 0, 0, 0, 0, 0, 0, 0, 20.0)
            ack(c, 22)
            wait_match(c, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, what="20 m")
        finally:
            c.close()
        deadline = time.monotonic() + 3
        while s.vehicles[1].tcp_peers and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not s.vehicles[1].tcp_peers        # the closed connection is no peer any more
    finally:
        s.close()
