"""The mission protocol and missions flown, on both flavours (docs/sitl.md, "Missions").

A stock client (pymavlink's mavwp) uploads a 5-waypoint mission over real UDP and the vehicle
flies it in AUTO (ArduCopter) / Mission mode (PX4) with a MISSION_ITEM_REACHED for each item;
the protocol's state machine is driven frame by frame with the test ground station (partial
writes, out-of-order requests, legacy MISSION_REQUEST, clear, set current, a reconnect, refused
items).  Every wait is bounded in wall and sim time.
"""
from __future__ import annotations

import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil, mavwp  # noqa: E402

from sitl_helpers import Gcs, small_scenario, start_sim  # noqa: E402
from vehicle_sim.protocol import ned_to_geodetic, pymavlink_url  # noqa: E402

REL = 6          # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION_FRAME = 2
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED = 0, 1, 2, 3
INVALID_SEQUENCE, DENIED = 13, 14
SQUARE = [(100.0, 0.0), (100.0, 100.0), (0.0, 100.0), (50.0, 50.0), (20.0, 20.0)]


@pytest.fixture(params=["px4", "ardupilot"])
def sim(request):
    s = start_sim(small_scenario(), 1, speedup=20.0, autopilot=request.param)
    yield s
    s.close()


def _item(seq, cmd, lat=0, lon=0, alt=0.0, frame=REL, p=(0.0, 0.0, 0.0, 0.0)):
    return mavutil.mavlink.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, *p,
                                                            lat, lon, alt)


def _latlon(sim, x, y):
    lat, lon, _ = ned_to_geodetic(y, x, 0.0, *sim.home)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _mission(sim, *, home: bool):
    """Takeoff, the five waypoints at 20 m, RTL (ArduPilot's list starts with its home item)."""
    items = [_item(0, 16, frame=0)] if home else []
    items.append(_item(0, 22, alt=20.0))
    items += [_item(0, 16, *_latlon(sim, x, y), 20.0) for x, y in SQUARE]
    items.append(_item(0, 20, frame=MISSION_FRAME))
    for i, it in enumerate(items):
        it.seq = i
    return items


def _upload_mavwp(m, items, wall_s=10.0):
    """The upload loop of pymavlink's mavwp users: MISSION_COUNT, then answer each request."""
    wp = mavwp.MAVWPLoader(target_system=1, target_component=1)
    for it in items:
        wp.add(it)
    m.mav.mission_count_send(1, 1, wp.count())
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        msg = m.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                           blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        m.mav.send(wp.wp(msg.seq))
    raise AssertionError("upload: no MISSION_ACK")


def test_mavwp_mission_flies_with_a_reached_for_each_item(sim):
    ap = sim.autopilots[0] == "ardupilot"
    m = mavutil.mavlink_connection(pymavlink_url(0, sim.base_port), source_system=255)
    try:
        m.mav.heartbeat_send(6, 8, 0, 0, 0)
        assert m.wait_heartbeat(timeout=5) is not None
        items = _mission(sim, home=ap)
        assert _upload_mavwp(m, items) == ACCEPTED
        if ap:      # GUIDED, arm, then MISSION_START (auto_armed: there is no throttle stick)
            m.mav.command_long_send(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)
            m.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            m.mav.command_long_send(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0)
        else:       # Mission mode, then arm: PX4 takes off by itself
            m.mav.command_long_send(1, 1, 176, 0, 1, 4, 4, 0, 0, 0, 0)
            m.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        want = list(range(1 if ap else 0, len(items)))
        reached, modes = [], set()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and reached != want and sim.t < 400.0:
            msg = m.recv_match(type=["MISSION_ITEM_REACHED", "HEARTBEAT"], blocking=True,
                               timeout=0.5)
            if msg is None:
                continue
            if msg.get_type() == "HEARTBEAT":
                modes.add(msg.custom_mode)
            elif msg.seq not in reached:
                reached.append(msg.seq)
        assert reached == want
        assert (3 in modes) if ap else (px4_mission_mode() in modes)
        v = sim.vehicles[0]
        # RTL: home reached (ArduPilot lands inside AUTO; PX4 hands over to RTL mode)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and v.in_air:
            time.sleep(0.05)
        assert not v.in_air
        assert float(((sim.position(v) - v.home_xy) ** 2).sum()) ** 0.5 < 3.0
    finally:
        m.close()


def px4_mission_mode() -> int:
    return (4 << 16) | (4 << 24)


# -- the protocol, frame by frame --------------------------------------------------------------
@pytest.fixture
def gcs(sim):
    g = Gcs(sim)
    g.wait_heartbeat()
    yield g
    g.close()


def _upload(g, items, *, legacy_reply=False):
    """Answer every request with the item asked for; the final MISSION_ACK."""
    g.mav.mission_count_send(1, 1, len(items), 0)
    for _ in range(len(items) + 5):
        m = g.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], wall_s=5)
        if m.get_type() == "MISSION_ACK":
            return m
        it = items[m.seq]
        if legacy_reply:        # the float message with the float frames (PX4 refuses an _INT
            frame = {5: 0, 6: 3}.get(it.frame, it.frame)     # frame in a MISSION_ITEM)
            g.mav.mission_item_send(1, 1, it.seq, frame, it.command, 0, 1, it.param1,
                                    it.param2, it.param3, it.param4, it.x / 1e7, it.y / 1e7, it.z, 0)
        else:
            g.mav.send(it)
    raise AssertionError("no MISSION_ACK")


def _download(g, *, legacy=False):
    g.mav.mission_request_list_send(1, 1, 0)
    n = g.wait("MISSION_COUNT", wall_s=5).count
    out = []
    for seq in range(n):
        (g.mav.mission_request_send if legacy else g.mav.mission_request_int_send)(1, 1, seq, 0)
        out.append(g.wait("MISSION_ITEM" if legacy else "MISSION_ITEM_INT",
                          lambda m, s=seq: m.seq == s, wall_s=5))
    g.mav.mission_ack_send(1, 1, ACCEPTED, 0)
    return out


def test_upload_download_round_trip_and_reconnect(sim, gcs):
    ap = sim.autopilots[0] == "ardupilot"
    items = _mission(sim, home=ap)
    assert _upload(gcs, items).type == ACCEPTED
    got = _download(gcs)
    assert len(got) == len(items)
    first = 1 if ap else 0          # ArduPilot: item 0 reads back as home, whatever was sent
    for a, b in zip(items[first:], got[first:]):
        assert (a.command, a.frame, a.x, a.y, a.z) == (b.command, b.frame, b.x, b.y, b.z)
    if ap:
        home = got[0]
        assert (home.command, home.frame) == (16, 0) and home.x != 0
    # another station (a reconnect on a new socket) finds the mission on the vehicle
    g2 = Gcs(sim)
    try:
        g2.wait_heartbeat()
        again = _download(g2)
        assert [m.command for m in again] == [m.command for m in got]
    finally:
        g2.close()


def test_legacy_request_answers_mission_item(sim, gcs):
    items = _mission(sim, home=sim.autopilots[0] == "ardupilot")
    assert _upload(gcs, items, legacy_reply=True).type == ACCEPTED
    got = _download(gcs, legacy=True)
    wp = got[2]
    assert wp.get_type() == "MISSION_ITEM" and wp.frame == 3
    # float32 degrees: the legacy message loses up to ~1e-5 deg (why MISSION_ITEM_INT exists)
    assert abs(wp.x * 1e7 - items[2].x) < 150 and abs(wp.y * 1e7 - items[2].y) < 150
    if sim.autopilots[0] == "ardupilot":
        assert any("GCS should send MISSION_ITEM_INT" in t for t in gcs.texts)
        assert any("use MISSION_REQUEST_INT" in t for t in gcs.texts)


def test_refused_item_as_each_autopilot_refuses_it(sim, gcs):
    ap = sim.autopilots[0] == "ardupilot"
    items = _mission(sim, home=ap)[:3]
    # PX4 has no DO_SET_SERVO in missions, ArduPilot no DO_SET_ACTUATOR: MAV_MISSION_UNSUPPORTED
    bad = _item(2, 187 if ap else 183, frame=MISSION_FRAME, p=(1.0, 1900.0, 0.0, 0.0))
    assert _upload(gcs, items[:2] + [bad]).type == UNSUPPORTED
    frame = _item(2, 16, 0, 0, 20.0, frame=1)      # MAV_FRAME_LOCAL_NED
    assert _upload(gcs, items[:2] + [frame]).type == UNSUPPORTED_FRAME


def test_out_of_order(sim, gcs):
    """ArduPilot answers an item it did not ask for INVALID_SEQUENCE and goes on; PX4 ignores
    it.  A download request out of order: PX4 ends the transfer with ERROR."""
    ap = sim.autopilots[0] == "ardupilot"
    items = _mission(sim, home=ap)
    gcs.mav.mission_count_send(1, 1, len(items), 0)
    req = gcs.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT"], wall_s=5)
    assert req.seq == 0
    gcs.mav.send(items[3])
    if ap:
        assert gcs.wait("MISSION_ACK", wall_s=5).type == INVALID_SEQUENCE
    assert _upload(gcs, items).type == ACCEPTED      # a new MISSION_COUNT restarts it
    if not ap:
        gcs.mav.mission_request_list_send(1, 1, 0)
        gcs.wait("MISSION_COUNT", wall_s=5)
        gcs.mav.mission_request_int_send(1, 1, 4, 0)
        assert gcs.wait("MISSION_ACK", wall_s=5).type == ERROR


def test_partial_write_clear_and_set_current(sim, gcs):
    ap = sim.autopilots[0] == "ardupilot"
    items = _mission(sim, home=ap)
    assert _upload(gcs, items).type == ACCEPTED
    k = 3
    moved = _item(k, 16, *_latlon(sim, 300.0, 300.0), 25.0)
    gcs.mav.mission_write_partial_list_send(1, 1, k, k, 0)
    if ap:
        req = gcs.wait("MISSION_REQUEST", wall_s=5)
        assert req.seq == k
        gcs.mav.send(moved)
        assert gcs.wait("MISSION_ACK", wall_s=5).type == ACCEPTED
        got = _download(gcs)
        assert (got[k].x, got[k].z) == (moved.x, 25.0) and len(got) == len(items)
    else:           # PX4 does not handle MISSION_WRITE_PARTIAL_LIST: no answer, list unchanged
        assert sim.vehicles[0].mission.items[k].x == items[k].x
    gcs.mav.mission_set_current_send(1, 1, 2)
    cur = gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2, wall_s=5)
    assert cur.total == len(items)
    gcs.run_cmd(224, 4)                             # MAV_CMD_DO_SET_MISSION_CURRENT
    assert sim.vehicles[0].mission.current == 4
    gcs.mav.mission_clear_all_send(1, 1, 0)
    assert gcs.wait("MISSION_ACK", wall_s=5).type == ACCEPTED
    gcs.mav.mission_request_list_send(1, 1, 0)
    assert gcs.wait("MISSION_COUNT", wall_s=5).count == (1 if ap else 0)


def test_ardupilot_auto_needs_a_takeoff_first_on_the_ground():
    sim = start_sim(small_scenario(), 1, speedup=20.0, autopilot="ardupilot")
    g = Gcs(sim)
    try:
        g.wait_heartbeat()
        items = [it for it in _mission(sim, home=True) if it.command != 22]
        for i, it in enumerate(items):
            it.seq = i
        assert _upload(g, items).type == ACCEPTED
        g.run_cmd(176, 1, 4)                        # GUIDED
        g.arm()
        g.run_cmd(176, 1, 3, want=4)                # AUTO: FAILED
        g.wait_statustext("Auto: Missing Takeoff Cmd", seen_ok=True)
    finally:
        g.close()
        sim.close()


def _lockstep_mission(autopilot: str) -> list[tuple[int, int]]:
    """An airborne vehicle flies the five waypoints in lockstep: (item, tick reached) pairs."""
    sim = start_sim(small_scenario(), 1, lockstep=True, seed=3, airborne=True,
                    start_positions=[[10.0, 10.0]], autopilot=autopilot)
    g = Gcs(sim)
    try:
        g.wait_heartbeat()
        ap = autopilot == "ardupilot"
        items = [it for it in _mission(sim, home=ap) if it.command not in (20, 22)]
        for i, it in enumerate(items):
            it.seq = i
        assert _upload(g, items).type == ACCEPTED
        g.run_cmd(176, 1, 3) if ap else g.run_cmd(176, 1, 4, 4)     # AUTO / AUTO.MISSION
        reached, tick = [], 0
        want = len(items) - (1 if ap else 0)
        while len(reached) < want and tick < 400:
            g.mav.lockstep_tick_send(1, 1, tick)
            for _ in range(100):        # the tick's frames up to its LOCKSTEP_READY
                m = g.wait(["LOCKSTEP_READY", "MISSION_ITEM_REACHED"], wall_s=3)
                if m.get_type() == "MISSION_ITEM_REACHED" and m.seq not in dict(reached):
                    reached.append((m.seq, tick + 1))
                if m.get_type() == "LOCKSTEP_READY" and m.tick == tick + 1:
                    break
            tick += 1
        return reached
    finally:
        g.close()
        sim.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_lockstep_mission_is_flown_in_sim_time_and_deterministic(autopilot):
    a = _lockstep_mission(autopilot)
    assert [s for s, _ in a] == list(range(1 if autopilot == "ardupilot" else 0, len(SQUARE) + 1
                                           if autopilot == "ardupilot" else len(SQUARE)))
    assert all(t1 < t2 for (_, t1), (_, t2) in zip(a, a[1:]))      # one leg after another
    assert _lockstep_mission(autopilot) == a                        # same ticks, run to run


def test_ardupilot_arming_in_auto_needs_auto_options():
    """AUTO is not armable by default; AUTO_OPTIONS 3 (allow arming, take off without raising
    the throttle) arms in AUTO and the mission's takeoff flies at once."""
    sim = start_sim(small_scenario(), 1, speedup=20.0, autopilot="ardupilot")
    g = Gcs(sim)
    try:
        g.wait_heartbeat()
        assert _upload(g, _mission(sim, home=True)).type == ACCEPTED
        g.run_cmd(176, 1, 3)                        # AUTO on the ground, disarmed: taken
        g.run_cmd(400, 1, want=4)                   # not armable
        g.wait_statustext("Arm: Mode not armable", seen_ok=True)
        g.mav.param_set_send(1, 1, b"AUTO_OPTIONS", 3.0, 6)
        g.wait("PARAM_VALUE", lambda m: m.param_id == "AUTO_OPTIONS" and m.param_value == 3.0)
        g.run_cmd(400, 1)
        g.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, sim_s=120, what="the takeoff item")
        assert sim.vehicles[0].alt_m > 15.0
    finally:
        g.close()
        sim.close()


def test_upload_retries_then_times_out(sim, gcs, monkeypatch):
    """Unanswered, the vehicle asks again (PX4 after 250 ms, ArduPilot after 1 s of wall time),
    then gives up (PX4 "Operation timeout" after 5 s; ArduPilot "Mission upload timeout" and
    OPERATION_CANCELLED after 8 s: shortened here to 1.5 s so the test stays short)."""
    from vehicle_sim.sitl import missions
    from vehicle_sim.sitl.ardupilot import lists as ap_lists      # (MissionItemProtocol's timers)
    ap = sim.autopilots[0] == "ardupilot"
    monkeypatch.setattr(ap_lists if ap else missions, "TIMEOUT_S", 1.5)
    gcs.mav.mission_count_send(1, 1, 3, 0)
    kind = "MISSION_REQUEST" if ap else "MISSION_REQUEST_INT"
    first = gcs.wait(kind, wall_s=3)
    t0 = time.monotonic()
    again = gcs.wait(kind, wall_s=3)
    assert first.seq == again.seq == 0
    assert time.monotonic() - t0 >= (0.9 if ap else 0.2)
    if ap:
        assert gcs.wait("MISSION_ACK", wall_s=5).type == 15          # OPERATION_CANCELLED
        gcs.wait_statustext("Mission upload timeout", seen_ok=True)
    else:
        gcs.wait_statustext("Operation timeout", wall_s=5, seen_ok=True)
    assert sim.vehicles[0].mission.state == missions.IDLE


def _spray_speed_items(sim, ap: bool):
    """A -> (speed 2 m/s, sprayer on) -> B -> (sprayer off) -> C; ArduPilot's list after home."""
    on = _item(0, 183, frame=MISSION_FRAME, p=(9.0, 1900.0, 0.0, 0.0)) if ap else \
        _item(0, 187, frame=MISSION_FRAME, p=(1.0, 0.0, 0.0, 0.0))
    off = _item(0, 183, frame=MISSION_FRAME, p=(9.0, 1100.0, 0.0, 0.0)) if ap else \
        _item(0, 187, frame=MISSION_FRAME, p=(0.0, 0.0, 0.0, 0.0))
    items = [_item(0, 16, frame=0)] if ap else []
    items += [_item(0, 16, *_latlon(sim, 100.0, 10.0), 20.0),
              _item(0, 178, frame=MISSION_FRAME, p=(1.0, 2.0, -1.0, 0.0)), on,
              _item(0, 16, *_latlon(sim, 100.0, 110.0), 20.0), off,
              _item(0, 16, *_latlon(sim, 10.0, 110.0), 20.0)]
    for i, it in enumerate(items):
        it.seq = i
    return items


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_sprayer_and_change_speed_items_in_lockstep(autopilot):
    ap = autopilot == "ardupilot"
    sim = start_sim(small_scenario(), 1, lockstep=True, seed=3, airborne=True,
                    start_positions=[[10.0, 10.0]], autopilot=autopilot)
    g = Gcs(sim)
    v = sim.vehicles[0]
    try:
        g.wait_heartbeat()
        items = _spray_speed_items(sim, ap)
        assert _upload(g, items).type == ACCEPTED
        g.run_cmd(176, 1, 3) if ap else g.run_cmd(176, 1, 4, 4)
        wp_a, wp_b, wp_c = (k + (1 if ap else 0) for k in (0, 3, 5))
        reached, spray, tick = {}, [], 0
        while wp_c not in reached and tick < 400:
            g.mav.lockstep_tick_send(1, 1, tick)
            for _ in range(100):
                m = g.wait(["LOCKSTEP_READY", "MISSION_ITEM_REACHED"], wall_s=3)
                if m.get_type() == "MISSION_ITEM_REACHED":
                    reached.setdefault(m.seq, tick + 1)
                elif m.tick == tick + 1:
                    break
            tick += 1
            spray.append(v.spray_on)
        dt = sim.physics.planner_dt_s
        a, b, c = reached[wp_a], reached[wp_b], reached[wp_c]
        assert not any(spray[:a - 1]) and all(spray[a:b - 1]) and not any(spray[b:])
        # 100 m at 2 m/s, and the next 90 m leg still at 2 m/s (the speed is kept)
        assert 45.0 <= (b - a) * dt <= 60.0 and 40.0 <= (c - b) * dt <= 55.0
        assert a * dt < 0.6 * (b - a) * dt          # the first ~90 m leg at V0, faster
    finally:
        g.close()
        sim.close()
