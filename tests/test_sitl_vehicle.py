"""One simulated vehicle over UDP loopback, message by message, on sim time (speed-up 20)."""
from __future__ import annotations

import math
import socket
import time

import pytest

from sitl_helpers import (
    ACCEPTED, DENIED, FAILED, HOLD, NAN, OFFBOARD, UNSUPPORTED, Gcs, WaitTimeout, small_scenario,
    start_sim,
)
from vehicle_sim.protocol import param_int_to_float

ALT = 50.0


@pytest.fixture
def sim():
    # speed-up 8: clients stream setpoints in wall time, so a loaded machine (or the GIL shared
    # with the in-process simulator) must not stretch the gaps beyond PX4's offboard timeout
    s = start_sim(small_scenario(), 1, speedup=8.0)
    yield s
    s.close()


@pytest.fixture
def gcs(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    yield g
    g.close()


def fly_offboard(gcs, x=0.0, y=0.0, offboard_timeout_s=None):
    """Arm, take off, switch to offboard holding (x, y) at ALT; returns the setpoint sender.

    ``offboard_timeout_s`` relaxes COM_OF_LOSS_T for tests that are not about the failsafe."""
    if offboard_timeout_s is not None:
        gcs.set_offboard_timeout(offboard_timeout_s)
    gcs.arm()
    gcs.takeoff()
    send = lambda: gcs.setpoint(x, y, -ALT)      # noqa: E731
    send()
    gcs.wait("LOCAL_POSITION_NED", every=send, what="a few setpoints", sim_s=1)
    gcs.change_mode(OFFBOARD)
    return send


def test_heartbeat_is_px4_quadrotor_disarmed_on_ground(gcs):
    hb = gcs.wait_heartbeat()
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 12, HOLD)
    assert hb.base_mode & 1 and not hb.base_mode & 128
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    st = gcs.wait("SYS_STATUS")
    for bit in (0x1, 0x2, 0x4, 0x20):
        assert st.onboard_control_sensors_present & bit and st.onboard_control_sensors_health & bit
    # PX4's SYS_STATUS.hpp: the pre-arm bit in health only (can arm in this mode); no geofence bit
    assert st.onboard_control_sensors_health & 0x10000000
    assert not (st.onboard_control_sensors_present | st.onboard_control_sensors_health) & 0x100000
    assert gcs.wait("GPS_RAW_INT").fix_type == 3
    assert gcs.wait("EXTENDED_SYS_STATE").landed_state == 1
    gp = gcs.wait("GLOBAL_POSITION_INT")
    assert gp.lat == 120000000 and gp.lon == 770000000 and gp.relative_alt == 0


def test_arm_takeoff_land_disarm(gcs):
    gcs.run_cmd(22, p7=NAN, want=DENIED)                  # disarmed: takeoff denied
    gcs.arm()
    gcs.takeoff()
    pos = gcs.position()
    assert pos.z == pytest.approx(-ALT, abs=1.0)
    assert gcs.wait("EXTENDED_SYS_STATE").landed_state == 2
    gcs.disarm(want=DENIED)                                # in the air
    gcs.run_cmd(21)
    gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == 4, what="landing")
    gcs.wait_statustext("Landing detected", sim_s=80)
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & 128, what="auto-disarm", sim_s=10)


def test_takeoff_altitude_amsl(gcs, sim):
    gcs.arm()
    gcs.run_cmd(22, p7=sim.home[2] + 20.0)
    gcs.wait_statustext("Takeoff complete")
    assert gcs.position().z == pytest.approx(-20.0, abs=1.0)


def test_mode_changes(gcs):
    gcs.change_mode(OFFBOARD, want=DENIED)                 # no setpoints streaming
    gcs.run_cmd(176, 1, 1, 0, want=DENIED)                 # MANUAL: no RC
    gcs.run_cmd(176, 1, 4, 4, want=DENIED)                 # AUTO.MISSION: empty mission
    gcs.run_cmd(176, 0, 4, 3, want=UNSUPPORTED)            # no custom-mode flag
    gcs.run_cmd(20, want=DENIED)                           # RTL on the ground
    gcs.setpoint(0, 0, 0)
    gcs.change_mode(OFFBOARD)
    gcs.change_mode(HOLD)


def test_unknown_command_and_other_sysid(gcs):
    gcs.run_cmd(31010, want=UNSUPPORTED)
    gcs.mav.command_long_send(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)   # for system 7: ignored
    with pytest.raises(WaitTimeout):
        gcs.wait("COMMAND_ACK", wall_s=0.5, sim_s=5)
    assert not gcs.wait_heartbeat().base_mode & 128


def test_offboard_position_and_frames(gcs, sim):
    send = fly_offboard(gcs, 0.0, 0.0, offboard_timeout_s=10.0)
    # LOCAL_NED, position only (MAVSDK's 0x09F8): x north 100, y east 50
    gcs.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 100, m.y - 50) < 3,
             every=lambda: gcs.setpoint(100, 50, -ALT), sim_s=40, what="reach (100, 50)")
    # LOCAL_OFFSET_NED: an offset from where the vehicle is when the setpoint arrives
    v = sim.vehicles[0]
    p = gcs.position(every=send)
    gcs.setpoint(0, 30, 0, mask=0x0DF8, frame=7)
    gcs.wait("LOCAL_POSITION_NED", lambda m: v.setpoint.p_ref is not None
             and abs(v.setpoint.p_ref[0] - (p.y + 30)) < 2.5, sim_s=2, what="offset stored")
    assert v.setpoint.p_ref[1] == pytest.approx(p.x, abs=2.5)
    # BODY_OFFSET_NED with yaw 90 deg (east): 20 m forward = 20 m east
    gcs.wait("ATTITUDE", every=lambda: gcs.setpoint(100, 50, -ALT, yaw=math.pi / 2, mask=0x09F8),
             cond=lambda m: abs(m.yaw - math.pi / 2) < 0.01, what="yaw east")
    p = gcs.position()
    gcs.setpoint(20, 0, 0, mask=0x0DF8, frame=9)
    gcs.wait("LOCAL_POSITION_NED", lambda m: abs(v.setpoint.p_ref[0] - (p.y + 20)) < 2.5,
             sim_s=2, what="body offset stored")
    assert v.setpoint.p_ref[1] == pytest.approx(p.x, abs=2.5)
    # velocity only (0x09C7, yaw 0 used), BODY_NED: forward at yaw 0 = north at 5 m/s
    gcs.wait("LOCAL_POSITION_NED", lambda m: m.vx > 4.0 and abs(m.vy) < 1.0,
             every=lambda: gcs.setpoint(vx=5.0, yaw=0.0, mask=0x09C7, frame=8), sim_s=20,
             what="velocity north")
    # position + velocity feed-forward (0x0DC0) reaches the position
    gcs.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 150, m.y - 150) < 3,
             every=lambda: gcs.setpoint(150, 150, -ALT, 1.0, 1.0, mask=0x0DC0), sim_s=40,
             what="position + feed-forward")
    del send


def test_refused_setpoints_keep_last_valid(gcs):
    fly_offboard(gcs, 0.0, 0.0, offboard_timeout_s=10.0)
    good = lambda: gcs.setpoint(60, 40, -ALT)   # noqa: E731
    gcs.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 60, m.y - 40) < 3, every=good,
             sim_s=40, what="reach (60, 40)")
    gcs.setpoint(NAN, 0, -ALT)
    gcs.wait_statustext("not finite", every=good)
    gcs.setpoint(10, 10, 5.0)
    gcs.wait_statustext("below the ground", every=good)
    gcs.setpoint(0, 0, -ALT, frame=3)
    gcs.wait_statustext("frame 3", every=good)
    m = gcs.wait("LOCAL_POSITION_NED", every=good, sim_s=2)
    assert math.hypot(m.x - 60, m.y - 40) < 3
    assert gcs.wait("HEARTBEAT", every=good).custom_mode == OFFBOARD


def test_failsafe_on_setpoint_loss(gcs, sim):
    send = fly_offboard(gcs, 0.0, 0.0)
    sent_at = []

    def send_and_stamp():
        send()
        sent_at.append(gcs.sim_time_s)   # sim time known when sending: never after the true one
    gcs.wait("LOCAL_POSITION_NED", every=send_and_stamp, sim_s=1)
    t_stop = sent_at[-1]                 # the last setpoint (under load the wait may return late)
    txt = gcs.wait_statustext("Failsafe", sim_s=5)
    hb = gcs.wait("HEARTBEAT", lambda m: m.custom_mode == HOLD, what="Hold after failsafe")
    assert hb.base_mode & 128 and hb.system_status == 5
    assert 1.0 <= gcs.sim_time_s - t_stop <= 3.5
    assert txt.severity <= 2
    p = gcs.position()
    assert p.z == pytest.approx(-ALT, abs=1.5)


def test_params_list_read_set(gcs, sim):
    gcs.mav.param_request_list_send(1, 1)
    seen = {}
    for _ in range(100):
        m = gcs.wait("PARAM_VALUE")
        seen[m.param_id] = m
        if len(seen) == m.param_count:
            break
    assert {"MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "MPC_XY_CRUISE", "SENS_SIGMA_M"} <= set(seen)
    assert seen["MPC_XY_CRUISE"].param_value == pytest.approx(sim.physics.cruise_speed_mps)
    assert seen["MAV_SYS_ID"].param_type == 6
    assert seen["MAV_SYS_ID"].param_value == pytest.approx(param_int_to_float(1))   # byte-wise
    gcs.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T").param_value == 1.0
    gcs.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 2.5, 9)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T").param_value == 2.5
    gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", 5.0, 9)                          # read-only
    m = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE")
    assert m.param_value == pytest.approx(sim.physics.cruise_speed_mps)
    gcs.mav.param_request_read_send(1, 1, b"", 0)
    assert gcs.wait("PARAM_VALUE").param_index == 0


def test_message_interval_and_data_streams(gcs):
    gcs.run_cmd(511, 30, -1)                                   # ATTITUDE off
    t_off = gcs.sim_time_s                  # frames of the tick that handled the command may follow
    gcs.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms / 1000.0 > t_off + 0.5, sim_s=3)
    with pytest.raises(WaitTimeout):
        gcs.wait("ATTITUDE", sim_s=2, wall_s=2)
    gcs.run_cmd(511, 30, 500_000)                              # 2 Hz
    gcs.wait("ATTITUDE")
    stamps = [gcs.wait("ATTITUDE").time_boot_ms for _ in range(4)]
    assert all(b - a == 500 for a, b in zip(stamps, stamps[1:]))
    gcs.run_cmd(511, 424242, 1000, want=FAILED)                # no such message
    gcs.run_cmd(510, 30)
    assert gcs.wait("MESSAGE_INTERVAL").interval_us == 500_000
    gcs.mav.request_data_stream_send(1, 1, 6, 2, 1)            # POSITION group at 2 Hz
    gcs.wait("LOCAL_POSITION_NED", sim_s=1)
    st = [gcs.wait("LOCAL_POSITION_NED").time_boot_ms for _ in range(3)]
    assert all(b - a == 500 for a, b in zip(st, st[1:]))
    gcs.mav.request_data_stream_send(1, 1, 0, 0, 0)            # everything off
    gcs.wait("HEARTBEAT")
    with pytest.raises(WaitTimeout):
        gcs.wait(["GLOBAL_POSITION_INT", "SYS_STATUS", "VFR_HUD"], sim_s=3, wall_s=2)


def test_request_message_timesync_missions(gcs):
    gcs.run_cmd(512, 148)
    av = gcs.wait("AUTOPILOT_VERSION")
    assert av.capabilities & 0x2000 and av.capabilities & 0x80 and av.capabilities & 0x10
    assert av.capabilities & 0x4                               # MISSION_INT: missions are uploaded
    gcs.run_cmd(512, 242)
    assert gcs.wait("HOME_POSITION").latitude == 120000000
    gcs.run_cmd(512, 395, want=UNSUPPORTED)                    # COMPONENT_INFORMATION
    gcs.mav.timesync_send(0, 123456789)
    ts = gcs.wait("TIMESYNC", lambda m: m.ts1 == 123456789)
    assert ts.tc1 > 0
    for mission_type in (0, 1, 2):
        gcs.mav.mission_request_list_send(1, 1, mission_type)
        mc = gcs.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type)
        assert mc.count == 0
    gcs.mav.mission_ack_send(1, 1, 0, 2)      # the download's end (PX4 stays in SENDLIST until)
    gcs.mav.mission_count_send(1, 1, 3, 0)                     # an upload: item 0 asked for
    assert gcs.wait("MISSION_REQUEST_INT").seq == 0
    gcs.mav.mission_count_send(1, 1, 3, 1)     # a fence before item 0: PX4 asks for item 0 again,
    r = gcs.wait("MISSION_REQUEST_INT")        # of the transfer it has (one manager, one type)
    assert (r.seq, r.mission_type) == (0, 0)
    st = gcs.wait("SYSTEM_TIME")
    assert st.time_boot_ms > 0


def test_spray_commands(gcs):
    gcs.run_cmd(187, 1, NAN, NAN, NAN, NAN, NAN, 0, want=DENIED)   # on the ground
    gcs.arm()
    gcs.takeoff()
    gcs.run_cmd(187, 1, NAN, NAN, NAN, NAN, NAN, 0)
    gcs.run_cmd(187, 0, NAN, NAN, NAN, NAN, NAN, 0)
    b = gcs.wait("BATTERY_STATUS", lambda m: m.id == 1)
    assert b.battery_function == 4 and b.battery_remaining == 100


def test_garbage_datagrams_are_dropped(gcs, sim):
    for junk in (b"", b"\xfd", b"\x00" * 300, bytes(range(256)), b"\xfd\x09\x00\x00"):
        gcs.send_raw(junk)
    gcs.run_cmd(400, 1)
    assert sim.vehicles[0].rx_bad > 0


def test_command_int(gcs):
    gcs.mav.command_int_send(1, 1, 0, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    assert gcs.wait("COMMAND_ACK", lambda m: m.command == 400).result == ACCEPTED


def test_each_physics_step_streams_in_one_datagram(gcs, sim):
    """Real time: a step's streams leave in one datagram of whole frames (as PX4 fills a UDP
    packet), not one datagram per frame: every datagram holds one step, no step is split."""
    gcs.drain()
    parser = gcs.dialect.MAVLink(None)
    steps, sizes = [], []       # per datagram: its frames' time_boot_ms values, its frame count
    deadline = time.monotonic() + 5.0
    while len(steps) < 40 and time.monotonic() < deadline:
        try:
            data = gcs.sock.recv(65536)
        except socket.timeout:
            continue
        msgs = parser.parse_buffer(data) or []
        assert parser.buf_len() == 0, "a frame was split across datagrams"
        stamps = {m.time_boot_ms for m in msgs if hasattr(m, "time_boot_ms")}
        if stamps:
            steps.append(stamps)
            sizes.append(len(msgs))
    assert len(steps) == 40, "the vehicle stopped streaming"
    assert all(len(s) == 1 for s in steps), steps                 # one step per datagram
    t = [min(s) for s in steps]
    assert all(a < b for a, b in zip(t, t[1:])), t                 # no step in two datagrams
    # LOCAL_POSITION_NED every step, ATTITUDE and GLOBAL_POSITION_INT every other step, ...
    assert max(sizes) >= 3 and sum(sizes) / len(sizes) > 1.5, sizes
