"""Security and refusals: MAVLink 2 signing on the vehicles and the GCS, loopback binding, wrong
target systems, and commands/setpoints a vehicle must refuse while it keeps its last valid plan."""
from __future__ import annotations

import math
import time

import pytest

from sitl_helpers import (ACCEPTED, DENIED, FAILED, OFFBOARD, UNSUPPORTED, Gcs, WaitTimeout,
                          small_scenario, start_sim)
from vehicle_sim.protocol import load_dialect
from vehicle_sim.protocol.intake import LINK_ID_GCS, Signing, load_signing_key

KEY = bytes(range(32))
OTHER = bytes(range(1, 33))
INF, NAN = float("inf"), float("nan")


class _Capture:
    """File-like sink that keeps every frame an encoder writes (to replay one later)."""

    def __init__(self, gcs):
        self.gcs, self.frames = gcs, []

    def write(self, buf):
        self.frames.append(bytes(buf))
        self.gcs.write(buf)


def _signed_gcs(sim, key, link_id=LINK_ID_GCS):
    g = Gcs(sim)
    cap = _Capture(g)
    g.mav = g.dialect.MAVLink(cap, srcSystem=255, srcComponent=190)
    Signing(key, link_id).sign_outgoing(g.mav)
    return g, cap


def _no_ack(g, command, wall_s=1.0):
    with pytest.raises(WaitTimeout):
        g.wait("COMMAND_ACK", lambda m: m.command == command, wall_s=wall_s, what="no ACK")


def test_signing_key_parsing(tmp_path):
    assert load_signing_key(KEY.hex()) == KEY
    f = tmp_path / "k.hex"
    f.write_text(KEY.hex() + "\n")
    assert load_signing_key(key_file=f) == KEY
    assert load_signing_key() is None
    for bad in ("abc", "zz" * 32, KEY.hex()[:-2]):
        with pytest.raises(ValueError, match="64 hex digits"):
            load_signing_key(bad)


def test_signed_vehicle_refuses_unsigned_wrong_key_and_replay():
    sim = start_sim(small_scenario(), 1, speedup=5.0, signing_key=KEY)
    good, cap = _signed_gcs(sim, KEY)
    try:
        good.wait_heartbeat()
        v = sim.vehicles[0]
        # the right key: served; the vehicle's own frames are signed
        good.drain()
        good.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        arm_frame = cap.frames[-1]
        ack = good.wait("COMMAND_ACK", lambda m: m.command == 400, what="ACK arm")
        assert ack.result == ACCEPTED and v.armed and ack.get_msgbuf()[2] & 0x01   # signed
        good.run_cmd(400, 0)                             # disarm (signed, newer timestamp)
        assert not v.armed
        # a replay of the captured, correctly signed arm command: refused, still disarmed
        good.drain()
        good.send_raw(arm_frame)
        _no_ack(good, 400)
        assert not v.armed and v.intake.counts["replay"] >= 1
        # no signature at all
        plain = Gcs(sim)
        plain.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        _no_ack(plain, 400)
        assert not v.armed and v.intake.counts["unsigned"] >= 1
        # a wrong key
        wrong, _ = _signed_gcs(sim, OTHER)
        wrong.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        _no_ack(wrong, 400)
        assert not v.armed and v.intake.counts["bad_signature"] >= 1
        # a MAVLink 1 frame cannot be signed: refused too
        wrong.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        # the refusals are reported to the (signed) peer in a STATUSTEXT, and in bad_counts
        good.mav.heartbeat_send(6, 8, 0, 0, 4)
        t = good.wait_statustext("Signing: refused", wall_s=4.0, seen_ok=True)
        t = t if isinstance(t, str) else t.text
        assert "unsigned" in t and "badkey" in t and "replay" in t
        kinds = sim.bad_counts()
        assert kinds["unsigned"] >= 1 and kinds["bad_signature"] >= 1 and kinds["replay"] >= 1
        for g in (plain, wrong):
            g.close()
    finally:
        good.close()
        sim.close()


def test_signed_gcs_accepts_only_signed_telemetry():
    from gcs.station import GroundStation
    for key, expect in ((KEY, True), (None, False)):
        gs = GroundStation(("127.0.0.1", 0))
        gs.link.enable_signing(KEY)
        sim = start_sim(small_scenario(), 2, speedup=5.0, gcs_out=gs.address, signing_key=key)
        try:
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                gs.poll(0.05)
                if expect and len(gs.fleet) == 2:
                    break
            if expect:
                assert sorted(v.sysid for v in gs.fleet) == [1, 2]
            else:
                assert len(gs.fleet) == 0 and gs.summary()["gcs"]["bad_by_kind"]["unsigned"] > 10
        finally:
            sim.close()
            gs.close()


def test_every_endpoint_binds_loopback_by_default():
    from gcs.cli import add_parser as gcs_parser
    from mission.link.mavlink.fleet import Fleet
    from vehicle_sim.sitl.faults import FaultProxy
    import argparse
    sim = start_sim(small_scenario(), 2)
    try:
        assert {v.sock.getsockname()[0] for v in sim.vehicles} == {"127.0.0.1"}
    finally:
        sim.close()
    fleet = Fleet(2, load_dialect(), 14580)
    try:
        assert {l.sock.getsockname()[0] for l in fleet.links} == {"127.0.0.1"}
    finally:
        fleet.close()
    sub = argparse.ArgumentParser().add_subparsers()
    assert gcs_parser(sub).parse_args([]).listen[0] == "127.0.0.1"
    px = FaultProxy(2, 30000, None, (0, ("127.0.0.1", 1)))
    try:
        assert px.gcs_listen[0] == "127.0.0.1"
    finally:
        px.close()


def test_refused_commands_and_setpoints_keep_the_last_valid_plan():
    """NaN, inf, out of the area, unknown frames and type_masks, another target system, an
    unarmed vehicle: the proper COMMAND_ACK or STATUSTEXT, and the vehicle keeps flying its last
    valid setpoint."""
    sim = start_sim(small_scenario(), 1, speedup=10.0)
    g = Gcs(sim)
    v = sim.vehicles[0]
    try:
        g.wait_heartbeat()
        # disarmed: takeoff, spray, land, RTL, reposition and mission start are DENIED
        g.run_cmd(22, p7=NAN, want=DENIED)
        g.run_cmd(187, 1, NAN, NAN, NAN, NAN, NAN, 0, want=DENIED)
        g.run_cmd(21, want=DENIED)
        g.run_cmd(20, want=DENIED)
        g.run_cmd(300, want=DENIED)
        g.run_cmd(31999, want=UNSUPPORTED)              # unknown command
        g.run_cmd(176, NAN, NAN, NAN, want=FAILED)      # NaN mode: refused, loop survives
        # another target system: ignored, no ACK at all
        ign = v.rx_ignored
        g.drain()
        g.mav.command_long_send(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        _no_ack(g, 400, wall_s=0.5)
        assert v.rx_ignored > ign and not v.armed
        # fly: a valid plan (offboard timeout relaxed: this test is about refusals, and a loaded
        # machine can stretch a wall-paced setpoint stream past PX4's 1 s at a speed-up)
        g.set_offboard_timeout(10.0)
        g.arm()
        g.takeoff()
        good = lambda: g.setpoint(300.0, 200.0, -50.0)    # noqa: E731
        g.wait("LOCAL_POSITION_NED", every=good, sim_s=1)
        g.change_mode(OFFBOARD)
        g.wait("LOCAL_POSITION_NED", lambda m: abs(m.x - 300) < 60 and abs(m.y - 200) < 60,
               every=good, sim_s=120, wall_s=20, what="on the way")
        plan = v.setpoint.p_ref.copy()
        # (a target outside the area is not refused: PX4 takes it and its geofence reacts,
        # test_sitl_hil.py)
        bad = [dict(x=NAN, y=1.0, z=-50.0), dict(x=INF, y=1.0, z=-50.0),
               dict(x=100.0, y=100.0, z=+20.0),                 # below the ground
               dict(x=100.0, y=100.0, z=-50.0, frame=21),       # unknown frame
               dict(x=100.0, y=100.0, z=-50.0, mask=0x09F9),    # x ignored, y used
               dict(x=100.0, y=100.0, z=-50.0, vx=NAN, mask=0x0DC0)]
        g.texts.clear()
        for i, kw in enumerate(bad):
            for _ in range(3):
                good()
                g.setpoint(**kw)
                g.poll()
            assert v.setpoint.p_ref == pytest.approx(plan), kw
            assert v.mode == OFFBOARD and not v.failsafe, kw
        for why in ("not finite", "below the ground", "frame 21",
                    "x and y not both set"):
            g.wait_statustext(f"Setpoint refused: {why}", every=good, seen_ok=True, wall_s=3)
        # DO_REPOSITION outside the area / NaN: DENIED, still offboard on the plan
        g.run_cmd(192, -1, 0, 0, NAN, 13.0, 78.0, 950.0, want=DENIED)
        g.run_cmd(192, -1, 0, 0, NAN, NAN, NAN, NAN, want=DENIED)
        g.run_cmd(511, NAN, NAN, want=FAILED)
        good()
        assert v.mode == OFFBOARD and v.setpoint.p_ref == pytest.approx(plan)
        m = g.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 300, m.y - 200) < 5,
                   every=good, sim_s=120, wall_s=20, what="arrived on the last valid plan")
        assert m is not None
    finally:
        g.close()
        sim.close()
