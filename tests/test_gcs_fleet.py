"""Fleet table: sequence-gap loss (wrap at 255), heartbeat age, mode decoding, phases."""
import pytest
from hypothesis import given, settings, strategies as st

from gcs.fakes import HOLD, OFFBOARD, FakeVehicle, decoded
from gcs.fleet import Fleet, SeqCounter, decode_mode, infer_phase
from gcs.station import GroundStation
from vehicle_sim.protocol import ned_to_geodetic, load_dialect


@pytest.fixture(scope="module")
def dialect():
    return load_dialect()


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def feed(gs_or_fleet, dialect, fv, now=None):
    msgs = decoded(dialect, fv.out.frames)
    fv.out.frames.clear()
    for m in msgs:
        if isinstance(gs_or_fleet, Fleet):
            gs_or_fleet.update(m, now)
        else:
            gs_or_fleet.handle(m, now=now)
    return msgs


# -- loss counting -------------------------------------------------------------------------
def test_seq_in_order_and_wrap():
    s = SeqCounter()
    for i in range(600):            # wraps 255 -> 0 twice
        s.update(i & 0xFF)
    assert (s.received, s.lost, s.duplicates) == (600, 0, 0)


def test_seq_gap_across_wrap():
    s = SeqCounter()
    for seq in (250, 251, 252, 3, 4):   # lost 253, 254, 255, 0, 1, 2
        s.update(seq)
    assert s.lost == 6


def test_seq_duplicate_and_reordered():
    s = SeqCounter()
    for seq in (10, 11, 11, 13, 12, 14):   # 11 twice; 12 late
        s.update(seq)
    assert s.duplicates == 1
    assert s.reordered == 1
    assert s.lost == 0                     # 12 counted lost at 13, un-counted when it came


@settings(max_examples=200, deadline=None)
@given(start=st.integers(0, 255),
       keep=st.lists(st.booleans(), min_size=1, max_size=2000),
       burst=st.integers(0, 200))
def test_seq_loss_property(start, keep, burst):
    """Drop any subset of a stream (and one burst of up to 200): lost == frames dropped
    between the first and the last frame received."""
    flags = [True] + keep[: len(keep) // 2] + [False] * burst + keep[len(keep) // 2:] + [True]
    s = SeqCounter()
    sent = [(start + i) & 0xFF for i in range(len(flags))]
    # runs of drops of 224 or more would look like reordering: break them up
    run = 0
    for i, f in enumerate(flags):
        run = 0 if f else run + 1
        if run >= SeqCounter.REORDER_WINDOW:
            flags[i], run = True, 0
    for seq, f in zip(sent, flags):
        if f:
            s.update(seq)
    assert s.lost == flags.count(False)
    assert s.received == flags.count(True)


def test_loss_counted_per_component_from_real_frames(dialect):
    fleet = Fleet()
    fv = FakeVehicle(dialect, 7)
    companion = FakeVehicle(dialect, 7, compid=191)
    fv.heartbeat()
    for i in range(300):
        if i in (50, 51, 52, 200):
            fv.skip(1)
        fv.local_position(i * 100, 1.0, 2.0)
        companion.named_int(i * 100, "SF_PHASE", 1)   # its own seq counter: no false loss
    feed(fleet, dialect, fv, 0.0)
    feed(fleet, dialect, companion, 0.0)
    v = fleet.get(7)
    assert v.lost == 4
    assert v.rx_packets == 1 + 296 + 300
    assert v.streams[(191, None)].lost == 0


# -- heartbeat age, modes, positions -------------------------------------------------------
def test_heartbeat_age_and_link_lost(dialect):
    clock = Clock()
    gs = GroundStation(None, clock=clock, dialect=dialect)
    fv = FakeVehicle(dialect, 3)
    fv.heartbeat(HOLD, armed=False)
    feed(gs, dialect, fv, clock.t)
    v = gs.fleet.get(3)
    assert v.heartbeat_age(clock.t) == 0.0
    clock.t += 2.5
    assert v.heartbeat_age(clock.t) == pytest.approx(2.5)
    assert not v.link_lost(clock.t)
    clock.t += 1.0
    assert v.link_lost(clock.t)
    assert gs.fleet_rows()[0]["phase"] == "lost"
    fv.heartbeat(OFFBOARD)
    feed(gs, dialect, fv, clock.t)
    assert not v.link_lost(clock.t)


@pytest.mark.parametrize("autopilot, base, custom, name", [
    (12, 1 | 16 | 8 | 4 | 128, 393216, "OFFBOARD"),
    (12, 1 | 16 | 8 | 4, 50593792, "AUTO.LOITER"),
    (12, 1, (4 << 16) | (2 << 24), "AUTO.TAKEOFF"),
    (12, 1, (4 << 16) | (5 << 24), "AUTO.RTL"),
    (12, 1, 3 << 16, "POSCTL"),
    (3, 1 | 128, 4, "GUIDED"),
    (3, 1, 6, "RTL"),
    (12, 16, 393216, "BASE16"),      # custom-mode bit clear: custom_mode not decoded
])
def test_mode_decoding(autopilot, base, custom, name):
    assert decode_mode(autopilot, base, custom) == name


def test_fleet_row_from_standard_messages(dialect):
    fleet = Fleet()
    fv = FakeVehicle(dialect, 42)
    fv.local_position(0, 1.0, 1.0)          # before any HEARTBEAT: no vehicle yet (as QGC)
    feed(fleet, dialect, fv, 0.0)
    assert fleet.get(42) is None
    fv.telemetry(12_500, north=300.0, east=-20.0, battery_pct=77, water_pct=64)
    feed(fleet, dialect, fv, 1.0)
    v = fleet.get(42)
    assert v.armed and v.mode == "OFFBOARD" and v.autopilot == 12
    assert (v.north_m, v.east_m, v.down_m) == pytest.approx((300.0, -20.0, -50.0))
    lat, _, _ = ned_to_geodetic(300.0, -20.0, 0.0, 12.0, 77.0, 0.0)   # the fake's GLOBAL_POSITION_INT
    assert v.lat_deg == pytest.approx(lat, abs=1e-6)
    assert v.battery_pct == 77 and v.water_pct == 64
    assert v.sim_time_s == pytest.approx(12.5)
    gcs_hb = FakeVehicle(dialect, 255, compid=190)
    gcs_hb.mav.send(gcs_hb.mav.heartbeat_encode(6, 8, 0, 0, 4))
    feed(fleet, dialect, gcs_hb, 1.0)
    assert len(fleet) == 1                   # a GCS is not a vehicle


# -- phases --------------------------------------------------------------------------------
def test_phase_inferred_from_fire_reports_and_water(dialect):
    clock = Clock()
    gs = GroundStation(None, clock=clock, dialect=dialect)
    fv = FakeVehicle(dialect, 5)
    fv.telemetry(1000, 0.0, 0.0)
    feed(gs, dialect, fv, clock.t)
    v = gs.fleet.get(5)
    assert v.phase(clock.t) == "searching"
    fv.fire_report(2000, 0, 100.0, 100.0, 20.0, 20.0, distance=50.0)
    fv.local_position(2000, 0.0, 0.0)
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "approaching"
    fv.fire_report(3000, 0, 100.0, 100.0, 20.0, 20.0, distance=5.0)
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "quenching"
    fv.local_position(20_000, 0.0, 0.0)      # 17 s later without reports: searching again
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "searching"
    fv.battery(90, 99)                        # water falling: spraying
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "quenching"
    fv.heartbeat(HOLD, armed=False)
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "idle"


def test_phase_announced_by_mission_layer(dialect):
    clock = Clock()
    gs = GroundStation(None, clock=clock, dialect=dialect)
    fv = FakeVehicle(dialect, 9)
    companion = FakeVehicle(dialect, 9, compid=191)
    fv.telemetry(1000, 0.0, 0.0)
    companion.named_int(1000, "SF_PHASE", 3)
    companion.named_int(1000, "SF_SWARM", 2)
    feed(gs, dialect, fv, clock.t)
    feed(gs, dialect, companion, clock.t)
    v = gs.fleet.get(9)
    assert v.phase(clock.t) == "quenching" and v.swarm == 2
    m = gs.metrics()
    assert (m["swarms"], m["swarms_quenching"], m["swarms_searching"]) == (1, 1, 0)
    clock.t += 6.0                             # announcement stale, heartbeat too
    fv.heartbeat()
    feed(gs, dialect, fv, clock.t)
    assert v.phase(clock.t) == "searching"
    fv.statustext("PHASE approaching")
    feed(gs, dialect, fv, clock.t)
    assert infer_phase(v, clock.t) == "approaching"


# -- fire out in sim time --------------------------------------------------------------------
def test_fire_out_seen_within_one_poll_of_many_sim_seconds(dialect):
    """A quencher reports a fire, stays silent near it for more than miss_s sim seconds and then
    flies away, all within one read of the link: the fire is out (the rule runs on sim time at
    every reported position, not only at the station's wall-clock check)."""
    clock = Clock()
    gs = GroundStation(None, clock=clock, dialect=dialect)
    fv = FakeVehicle(dialect, 3)
    fv.telemetry(1000, 100.0, 100.0)
    fv.fire_report(1000, 0, 100.0, 100.0, 20.0, 20.0, distance=5.0)
    for t_ms in range(2000, 7000, 1000):          # near the fire and silent for 4 s (> miss_s)
        fv.local_position(t_ms, 100.0, 100.0)
    for t_ms in range(7000, 40000, 1000):         # then far away (> 0.9 R_sen)
        fv.local_position(t_ms, 100.0 + 20.0 * (t_ms - 5000) / 1000.0 + 600.0, 100.0)
    feed(gs, dialect, fv, clock.t)                # one batch; the wall clock has not moved
    gs.check_out(clock.t)                         # the periodic check, after the vehicle left
    rows = {r["index"]: r for r in gs.fire_rows()}
    assert rows[0]["out"] is True, rows[0]
    assert gs.metrics(clock.t)["fires_out"] == 1
