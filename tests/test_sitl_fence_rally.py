"""Fence and rally lists (mission_type 1, 2) on both flavours: the transfers as PX4's one
mission manager and ArduPilot's per-type protocol objects run them, the geofence they set up
(inside every inclusion area, outside every exclusion area) and the RTL to a rally point
(docs/sitl.md, "Fence and rally lists").  Waits are bounded in sim and wall time."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, strategies as st

from sitl_helpers import ACCEPTED, Gcs, small_scenario, start_sim
from vehicle_sim.protocol import ned_to_geodetic, param_int_to_float
from vehicle_sim.sitl import fence_areas as fa
from vehicle_sim.sitl.ardupilot.lists import fence_problem
from vehicle_sim.sitl.mission_items import Item

FENCE, RALLY = 1, 2
ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE, INVALID_PARAM5_X = 1, 2, 3, 4, 10
GLOBAL, REL_ALT, GLOBAL_INT, REL_ALT_INT = 0, 3, 5, 6
SQUARE = [(-50.0, -50.0), (300.0, -50.0), (300.0, 300.0), (-50.0, 300.0)]   # around home (0, 0)
SPEEDUP = 8.0
GUIDED, AP_RTL = 4, 6                         # ArduCopter custom modes
PX4_RTL = 4 << 16 | 5 << 24                   # AUTO.RTL


@pytest.fixture(params=["px4", "ardupilot"])
def link(request):
    s = start_sim(small_scenario(), 1, speedup=SPEEDUP, autopilot=request.param)
    g = Gcs(s)
    g.autopilot = request.param
    g.wait_heartbeat()
    yield s, g
    g.close()
    s.close()


def _latlon(sim, x_east: float, y_north: float) -> tuple[int, int]:
    lat, lon, _ = ned_to_geodetic(y_north, x_east, 0.0, *sim.home)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _item(g, sim, seq, mt, command, frame, p1, x, y, z=0.0):
    lat, lon = _latlon(sim, x, y)
    g.mav.mission_item_int_send(1, 1, seq, frame, command, 0, 1, p1, 0, 0, 0, lat, lon, z, mt)


def upload(g, sim, mt, items):
    """MISSION_COUNT, each item as it is asked for; the final MISSION_ACK."""
    g.mav.mission_count_send(1, 1, len(items), mt)
    for _ in range(len(items)):
        req = g.wait(("MISSION_REQUEST", "MISSION_REQUEST_INT"), lambda m: m.mission_type == mt)
        _item(g, sim, req.seq, mt, *items[req.seq])
    return g.wait("MISSION_ACK", lambda m: m.mission_type == mt)


def download(g, mt):
    g.mav.mission_request_list_send(1, 1, mt)
    n = g.wait("MISSION_COUNT", lambda m: m.mission_type == mt).count
    out = []
    for seq in range(n):
        g.mav.mission_request_int_send(1, 1, seq, mt)
        out.append(g.wait("MISSION_ITEM_INT", lambda m: m.mission_type == mt and m.seq == seq))
    g.mav.mission_ack_send(1, 1, ACCEPTED, mt)
    return out


def polygon(command, points, frame=GLOBAL_INT):
    return [(command, frame, float(len(points)), x, y) for x, y in points]


# -- the transfers ---------------------------------------------------------------------------------
def test_fence_and_rally_round_trip_and_clear(link):
    sim, g = link
    fence = polygon(fa.POLYGON_INCLUSION, SQUARE) + [(fa.CIRCLE_EXCLUSION, GLOBAL_INT, 20.0, 100.0, 100.0)]
    assert upload(g, sim, FENCE, fence).type == ACCEPTED
    assert upload(g, sim, RALLY, [(fa.RALLY_POINT, REL_ALT_INT, 0.0, 150.0, 0.0, 30.0)]).type == ACCEPTED
    got = download(g, FENCE)
    assert [(m.command, m.param1) for m in got] == [(5001, 4.0)] * 4 + [(5004, 20.0)]
    assert [(m.x, m.y) for m in got[:4]] == [_latlon(sim, x, y) for x, y in SQUARE]
    # read back as each stores it: PX4 GLOBAL_INT (built afresh), ArduPilot GLOBAL with z 0
    assert {m.frame for m in got} == {GLOBAL_INT if g.autopilot == "px4" else GLOBAL}
    rally = download(g, RALLY)
    assert [(r.command, r.z) for r in rally] == [(5100, 30.0)] and rally[0].frame in (REL_ALT, REL_ALT_INT)
    assert len(download(g, 0)) == (0 if g.autopilot == "px4" else 1)     # (ArduPilot: home)
    areas = sim.vehicles[0].mission.areas
    assert len(areas.inclusion) == 1 and len(areas.exclusion_circles) == 1
    g.mav.mission_clear_all_send(1, 1, FENCE)
    assert g.wait("MISSION_ACK", lambda m: m.mission_type == FENCE).type == ACCEPTED
    assert download(g, FENCE) == [] and sim.vehicles[0].mission.areas is None
    assert len(download(g, RALLY)) == 1                              # the other list is kept


def test_limits_and_refusals(link):
    sim, g = link
    px4 = g.autopilot == "px4"
    limit = 64 if px4 else 84               # DM_KEY_FENCE_POINTS_MAX; AC_PolyFence_loader
    g.mav.mission_count_send(1, 1, limit + 1, FENCE)
    assert g.wait("MISSION_ACK", lambda m: m.mission_type == FENCE).type == NO_SPACE
    if not px4:
        g.wait_statustext(f"Only {limit} items are supported", seen_ok=True)
    g.mav.mission_count_send(1, 1, 1, RALLY)          # a rally point in a global (AMSL) frame
    req = g.wait(("MISSION_REQUEST", "MISSION_REQUEST_INT"), lambda m: m.mission_type == RALLY)
    _item(g, sim, req.seq, RALLY, fa.RALLY_POINT, 2, 0.0, 10.0, 10.0)       # MAV_FRAME_MISSION
    ack = g.wait("MISSION_ACK", lambda m: m.mission_type == RALLY).type
    assert ack == (UNSUPPORTED if px4 else UNSUPPORTED_FRAME)
    g.mav.mission_count_send(1, 1, 1, FENCE)          # a legacy item with a NaN position (ours)
    g.wait(("MISSION_REQUEST", "MISSION_REQUEST_INT"), lambda m: m.mission_type == FENCE)
    g.mav.mission_item_send(1, 1, 0, GLOBAL, fa.CIRCLE_INCLUSION, 0, 1, 50.0, 0, 0, 0,
                            math.nan, 77.0, 0.0, FENCE)
    assert g.wait("MISSION_ACK", lambda m: m.mission_type == FENCE).type == INVALID_PARAM5_X
    assert sim.vehicles[0].mission.areas is None
    g.mav.mission_clear_all_send(1, 1, 255)           # MAV_MISSION_TYPE_ALL
    assert g.wait("MISSION_ACK", lambda m: m.mission_type == 255).type == (ACCEPTED if px4 else UNSUPPORTED)


def test_px4_polygon_of_two_vertices_and_a_fence_without_home(link):
    sim, g = link
    if g.autopilot != "px4":
        pytest.skip("PX4's checks")
    g.mav.mission_count_send(1, 1, 2, FENCE)
    g.wait("MISSION_REQUEST_INT", lambda m: m.mission_type == FENCE)
    _item(g, sim, 0, FENCE, fa.POLYGON_INCLUSION, GLOBAL_INT, 2.0, 0.0, 0.0)
    assert g.wait("MISSION_ACK", lambda m: m.mission_type == FENCE).type == ERROR
    g.wait_statustext("IGN MISSION_ITEM: Invalid item", seen_ok=True)
    far = [(500.0, 500.0), (600.0, 500.0), (600.0, 600.0)]          # home (0, 0) left out
    assert upload(g, sim, FENCE, polygon(fa.POLYGON_INCLUSION, far)).type == ACCEPTED
    g.wait_statustext("Geofence invalid, doesn't contain Home position", seen_ok=True)
    assert len(download(g, FENCE)) == 3 and sim.vehicles[0].mission.areas is None


def test_px4_ignores_a_fence_that_leaves_the_flying_vehicle_out():
    """Home inside, the vehicle (airborne, GF_ACTION 1) outside: navigator's geofence keeps the
    fence but does not enforce it."""
    s = start_sim(small_scenario(), 1, speedup=SPEEDUP, airborne=True,
                  start_positions=np.array([[600.0, 500.0]]))
    g = Gcs(s)
    try:
        g.wait_heartbeat()
        s.vehicles[0].home_xy[:] = (0.0, 0.0)          # home in the square, the vehicle not
        assert upload(g, s, FENCE, polygon(fa.POLYGON_INCLUSION, SQUARE)).type == ACCEPTED
        g.wait_statustext("Geofence invalid, doesn't contain current vehicle", seen_ok=True)  # 2 chunks
        assert s.vehicles[0].mission.areas is None and len(download(g, FENCE)) == 4
    finally:
        g.close()
        s.close()


def test_ardupilot_validates_the_whole_fence_and_keeps_the_old_one(link):
    sim, g = link
    if g.autopilot != "ardupilot":
        pytest.skip("ArduPilot's checks")
    assert upload(g, sim, FENCE, polygon(fa.POLYGON_INCLUSION, SQUARE)).type == ACCEPTED
    bad = polygon(fa.POLYGON_INCLUSION, SQUARE[:3])
    bad[2] = (fa.POLYGON_EXCLUSION, GLOBAL_INT, 3.0, *SQUARE[2])
    assert upload(g, sim, FENCE, bad).type == ERROR
    g.wait_statustext("Received incorrect vertex type", seen_ok=True)   # (51 characters: 2 chunks)
    g.wait_statustext("Fence validation failed", seen_ok=True)
    assert len(download(g, FENCE)) == 4                              # the old fence stands
    # a fence upload while a mission upload is under way: another protocol object
    g.mav.mission_count_send(1, 1, 2, 0)
    g.wait("MISSION_REQUEST", lambda m: m.mission_type == 0)
    assert upload(g, sim, FENCE, polygon(fa.POLYGON_INCLUSION, SQUARE)).type == ACCEPTED


# -- what they do in flight ------------------------------------------------------------------------
def _fly_to(g, x_east, y_north, what):
    """Airborne at 20 m in OFFBOARD / GUIDED, then a position target (scenario frame)."""
    if g.autopilot == "px4":
        g.set_offboard_timeout(10.0)
        g.arm()
        g.takeoff()
        send = lambda: g.setpoint(y_north, x_east, -20.0)     # noqa: E731
        g.wait("LOCAL_POSITION_NED", every=send, sim_s=1)
        g.run_cmd(176, 1, 6, 0)
        return send
    g.mav.request_data_stream_send(1, 1, 0, 10, 1)
    g.run_cmd(176, 1, GUIDED)
    g.arm()
    g.run_cmd(22, p7=20.0)
    g.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 19_500, sim_s=60, what="20 m")
    g.setpoint(y_north, x_east, -20.0, mask=0x0DF8)
    return None


def test_an_uploaded_fence_is_enforced_in_place_of_the_area(link):
    """Inside the scenario's area but outside the uploaded square: a breach, then RTL (PX4
    GF_ACTION 3, ArduCopter FENCE_ENABLE 1 with its default FENCE_ACTION 1)."""
    sim, g = link
    # within ArduCopter's FENCE_RADIUS 300 m circle, so that the polygon is what is breached
    small = [(-50.0, -50.0), (150.0, -50.0), (150.0, 150.0), (-50.0, 150.0)]
    assert upload(g, sim, FENCE, polygon(fa.POLYGON_INCLUSION, small)).type == ACCEPTED
    if g.autopilot == "px4":
        g.mav.param_set_send(1, 1, b"GF_ACTION", param_int_to_float(3), 6)
        g.wait("PARAM_VALUE", lambda m: m.param_id == "GF_ACTION")
    else:
        g.mav.param_set_send(1, 1, b"FENCE_ENABLE", 1.0, 2)
        g.wait("PARAM_VALUE", lambda m: m.param_id == "FENCE_ENABLE" and m.param_value == 1.0)
    send = _fly_to(g, 250.0, 50.0, "out of the square")
    text = "Geofence violated: outside the uploaded fence" if g.autopilot == "px4" \
        else "Fence Breached: Polygon"
    g.wait_statustext(text, every=send, sim_s=200, wall_s=60)
    rtl = PX4_RTL if g.autopilot == "px4" else AP_RTL
    g.wait("HEARTBEAT", lambda m: m.custom_mode == rtl, every=send, what="RTL")
    x, y = sim.position(sim.vehicles[0])
    assert 0.0 <= x <= 2000.0 and 0.0 <= y <= 2000.0       # the area alone would not have fired


def test_rtl_lands_at_the_nearest_rally_point(link):
    """A rally point 50 m from the vehicle, 200 m from home: the RTL lands there (PX4 RTL_TYPE 0,
    ArduCopter within RALLY_LIMIT_KM 0.3 and nearer than home)."""
    sim, g = link
    assert upload(g, sim, RALLY, [(fa.RALLY_POINT, REL_ALT_INT, 0.0, 150.0, 0.0, 20.0)]).type == ACCEPTED
    send = _fly_to(g, 200.0, 0.0, "east")
    g.wait("LOCAL_POSITION_NED", lambda m: abs(m.y - 200.0) < 3.0, every=send, sim_s=120,
           wall_s=60, what="200 m east")
    if g.autopilot == "px4":
        g.run_cmd(176, 1, 4, 5)                                     # AUTO.RTL
    else:
        g.run_cmd(176, 1, AP_RTL)
    g.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y - 150.0) < 2.0 and m.z > -0.5,
           sim_s=200, wall_s=60, what="landed at the rally point")


def test_arducopter_rtl_goes_home_past_rally_limit_km(link):
    sim, g = link
    if g.autopilot != "ardupilot":
        pytest.skip("ArduPilot's RALLY_LIMIT_KM")
    assert upload(g, sim, RALLY, [(fa.RALLY_POINT, REL_ALT_INT, 0.0, 560.0, 0.0, 20.0)]).type == ACCEPTED
    v = sim.vehicles[0]
    rally = np.array(fa.rally_points(sim, v.mission.other[RALLY].items)[0])
    for x, want in ((250.0, v.home_xy), (300.0, rally)):    # 310 m from it; 260 m, nearer than home
        here = SimpleNamespace(home=sim.home, position=lambda _v, x=x: np.array([x, 0.0]))
        np.testing.assert_allclose(fa.rtl_destination(here, v), want)


# -- the geometry ----------------------------------------------------------------------------------
coord = st.floats(-1000.0, 1000.0, allow_nan=False)


@given(coord, coord, st.floats(1.0, 500.0), st.floats(1.0, 500.0), coord, coord)
def test_a_rectangle_contains_what_its_bounds_do(x0, y0, w, h, x, y):
    poly = np.array([(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)])
    inside = x0 < x < x0 + w and y0 < y < y0 + h
    on_edge = min(abs(x - x0), abs(x - x0 - w), abs(y - y0), abs(y - y0 - h)) < 1e-9
    if not on_edge:
        assert fa.Areas(inclusion=[poly]).breached(x, y) == (not inside)
        assert fa.Areas(exclusion=[poly]).breached(x, y) == inside


def test_every_inclusion_and_no_exclusion():
    a = np.array([(0, 0), (10, 0), (10, 10), (0, 10)], float)
    b = np.array([(5, 0), (15, 0), (15, 10), (5, 10)], float)
    both = fa.Areas(inclusion=[a, b])
    assert not both.breached(7, 5) and both.breached(2, 5) and both.breached(12, 5)
    holed = fa.Areas(inclusion=[a], exclusion_circles=[(5.0, 5.0, 2.0)])
    assert holed.breached(5, 5) and not holed.breached(1, 1)
    assert not fa.Areas().breached(1e6, -1e6)                    # no fence: no breach


def _it(command, p1, x=0.0, y=0.0):
    return Item(0, 5, command, 0, 1, (p1, 0.0, 0.0, 0.0), x, y, 0.0, 1)


def test_fence_problem_names_what_the_loader_refuses():
    tri = [_it(5001, 3)] * 3
    assert fence_problem(tri) is None
    assert fence_problem(tri[:2]) == "Incorrect item count"
    assert fence_problem([_it(5001, 2)] * 2) == "Invalid vertex count (2)"
    assert fence_problem([_it(5001, 3), _it(5001, 4), _it(5001, 3)]) == \
        "Unexpected vertex count want=3 got=4"
    assert fence_problem([_it(5003, 0.0)]) == "Non-positive circle radius"
    assert fence_problem([_it(5000, 0)] * 2) == "Multiple return points"
    assert fence_problem([_it(5003, 5.0, x=91e7)]) == "Bad lat or lon"


# -- a stock client ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_mavproxy_fence_and_rally_load_then_list(tmp_path):
    """MAVProxy's ``fence load`` (its legacy point file: return point, vertices, closing point)
    and ``rally load`` (a RALLY line) on ArduPilot, then ``fence list`` downloads what it sent."""
    import time

    from mission.bench.clients import mavproxy_process, type_into
    sim = start_sim(small_scenario(), 1, speedup=5.0, autopilot="ardupilot")
    v = sim.vehicles[0]
    deg = [ned_to_geodetic(y, x, 0.0, *sim.home)[:2] for x, y in [(0.0, 0.0), *SQUARE, SQUARE[0]]]
    (tmp_path / "fence.txt").write_text("".join(f"{la:.7f} {lo:.7f}\n" for la, lo in deg))
    la, lo = deg[2]
    (tmp_path / "rally.txt").write_text(f"RALLY {la:.7f} {lo:.7f} 30 0 0 0\n")
    try:
        # (MAVLINK20 is set in this process, as MAVProxy's fence and rally modules need)
        with mavproxy_process(sim, str(tmp_path)) as (p, lines):
            def until(cond, what, wall_s=30.0):
                deadline = time.monotonic() + wall_s
                while not cond():
                    assert time.monotonic() < deadline, \
                        f"{what}; MAVProxy said:\n" + "\n".join(t for _, t in lines[-30:])
                    time.sleep(0.05)
            until(lambda: any("online system" in t for _, t in lines), "MAVProxy connected")
            type_into(p, "fence load fence.txt")
            until(lambda: len(v.mission.other[FENCE].items) == 5, "the fence uploaded")
            assert [it.command for it in v.mission.other[FENCE].items] == [5000] + [5001] * 4
            assert v.mission.areas is not None and len(v.mission.areas.inclusion) == 1
            type_into(p, "rally load rally.txt")
            until(lambda: len(v.mission.other[RALLY].items) == 1, "the rally point uploaded")
            n = len(lines)
            type_into(p, "fence list")
            until(lambda: any("5001" in t or "FENCE_POLYGON_VERTEX_INCLUSION" in t
                              for _, t in lines[n:]), "the fence listed")
    finally:
        sim.close()
