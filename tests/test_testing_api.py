"""vehicle_sim.testing: fleets, the test-driven clock, autotest-style waits, faults, records,
teardown without leaks (docs/testing.md).  Lockstep unless a test says otherwise: every figure
asserted here is the same on every run."""
from __future__ import annotations

import gc
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from vehicle_sim.testing import ClockError, Fleet, LeakError, WaitTimeout

pytestmark = pytest.mark.timeout(120)
MAVLOGDUMP = str(Path(sys.executable).with_name("mavlogdump.py"))


def _fds() -> int:
    # an earlier test's unreachable socket or file, if any, is closed first: otherwise the
    # garbage collector could close it between two counts and take one off the second
    gc.collect()
    return len(os.listdir("/proc/self/fd"))


def _swarmfire_threads() -> list:
    return [t for t in threading.enumerate() if t.name.startswith("swarmfire")]


def test_mixed_fleet_connections_and_a_clean_teardown():
    gc.collect()    # the baseline without an earlier test's garbage (a subprocess pipe it left)
    threads0, fds0 = _swarmfire_threads(), _fds()
    fleet = Fleet(3, "px4,ardupilot,px4", link_faults=True)
    conns = fleet.connections
    assert [c.autopilot for c in conns] == ["px4", "ardupilot", "px4"]
    assert [c.sysid for c in conns] == [1, 2, 3]
    c = conns[1]
    assert c.pymavlink == c.dronekit == c.mavproxy == f"udpout:127.0.0.1:{c.port}"
    assert c.mavsdk == f"udpout://127.0.0.1:{c.port}"
    assert c.port == fleet.front_base + 1 != fleet.base_port + 1     # through the fault proxy
    g = fleet.gcs(1)
    hb = g.wait_heartbeat()
    assert hb.autopilot == 3 and hb.get_srcSystem() == 2          # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert _fds() > fds0
    fleet.close()
    assert fleet.leaks() == []
    assert _swarmfire_threads() == threads0
    assert _fds() == fds0


def test_a_stock_pymavlink_client_sees_the_vehicle():
    from pymavlink import mavutil
    with Fleet(1) as fleet:
        m = mavutil.mavlink_connection(fleet.connection(0).pymavlink, source_system=255)
        try:
            m.mav.heartbeat_send(6, 8, 0, 0, 4)
            got = fleet.run_until(lambda: m.recv_match(type="HEARTBEAT", blocking=False),
                                  sim_timeout_s=5, what="HEARTBEAT at the pymavlink client")
            assert got.autopilot == 12                                  # MAV_AUTOPILOT_PX4
        finally:
            m.close()


def test_step_moves_the_world_by_planner_periods_only():
    with Fleet(2) as fleet:
        assert fleet.sim_time_s == 0.0
        g = fleet.gcs(0)
        g.arm()                             # answered with the world frozen ...
        t_armed = fleet.sim_time_s
        assert fleet.step(5) == pytest.approx(t_armed + 5 * fleet.tick_s)
        assert fleet.state(0).armed and not fleet.state(1).armed


def _flight(autopilot: str) -> tuple:
    with Fleet(1, autopilot) as fleet:
        g = fleet.gcs(0)
        g.wait_heartbeat()
        g.takeoff(20.0)
        t_up = fleet.sim_time_s
        g.goto(120.0, 60.0, 20.0)
        s = fleet.state(0)
        g.land()
        return t_up, s, fleet.sim_time_s, fleet.state(0)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_flight_in_lockstep_is_the_same_every_run(autopilot):
    a, b = _flight(autopilot), _flight(autopilot)
    assert a == b
    t_up, at_goal, t_end, landed = a
    assert math.hypot(at_goal.north_m - 120.0, at_goal.east_m - 60.0) <= 2.0
    assert at_goal.altitude_m == pytest.approx(20.0, abs=1.0)
    assert not landed.armed and landed.altitude_m == pytest.approx(0.0, abs=0.05)
    assert 0 < t_up < t_end


def test_vehicles_commanded_together_fly_together():
    with Fleet(2) as fleet:
        gcs = [fleet.gcs(i) for i in range(2)]
        for g in gcs:
            assert g.takeoff(12.0, wait=False).result == 0       # the ACK, no tick flown
        t0 = fleet.sim_time_s
        fleet.run_until(lambda: all(fleet.state(i).altitude_m >= 11.0 for i in range(2)),
                        sim_timeout_s=30, what="both at 11 m")
        alone = Fleet(1)
        try:
            g = alone.gcs(0)
            g.takeoff(12.0, wait=False)
            t1 = alone.sim_time_s
            alone.run_until(lambda: alone.state(0).altitude_m >= 11.0, sim_timeout_s=30)
            assert fleet.sim_time_s - t0 == alone.sim_time_s - t1    # two climbs, one climb's time
        finally:
            alone.close()


def test_a_failed_wait_names_what_it_awaited_the_last_value_and_the_sim_time():
    with Fleet(1) as fleet:
        g = fleet.gcs(0)
        g.takeoff(10.0)
        with pytest.raises(WaitTimeout) as e:
            g.wait_altitude(100.0, 101.0, sim_timeout_s=5.0)
        text = str(e.value)
        assert "altitude in [100, 101] m" in text
        assert "last value '10." in text or "last value '9." in text
        assert f"sim time {fleet.sim_time_s:.1f} s" in text
        with pytest.raises(WaitTimeout, match=r"mode AUTO.RTL; last value 'AUTO.LOITER'"):
            g.wait_mode("AUTO.RTL", sim_timeout_s=3.0)


def test_parameters_set_and_get():
    with Fleet(2, "px4,ardupilot") as fleet:
        px4, ap = fleet.gcs(0), fleet.gcs(1)
        assert px4.set_parameter("COM_OF_LOSS_T", 3.0) == 3.0
        assert px4.get_parameter("COM_OF_LOSS_T") == 3.0
        assert ap.set_parameter("FS_GCS_ENABLE", 1) == 1
        assert ap.get_parameter("FS_GCS_ENABLE") == 1


def test_statustext_and_message_waits():
    with Fleet(1) as fleet:
        g = fleet.gcs(0)
        g.arm()
        assert g.wait_statustext("Armed", check_seen=True) == "Armed"
        m = g.wait_message("LOCAL_POSITION_NED", lambda m: m.z <= 0.0)
        assert m.get_srcSystem() == 1


def test_step_needs_a_lockstep_fleet():
    with Fleet(1, clock="realtime", speedup=5.0) as fleet:
        with pytest.raises(ClockError, match="lockstep"):
            fleet.step()
        g = fleet.gcs(0)
        g.wait_heartbeat(sim_timeout_s=10)
        fleet.advance(1.0)
        assert fleet.sim_time_s >= 1.0


# -- faults ------------------------------------------------------------------------------------
def test_gcs_heartbeat_loss_makes_arducopter_return_to_launch():
    with Fleet(1, "ardupilot") as fleet:
        g = fleet.gcs(0)
        g.set_parameter("FS_GCS_ENABLE", 1)
        g.takeoff(15.0)
        g.heartbeats(False)
        g.wait_statustext("GCS Failsafe", sim_timeout_s=10)
        g.wait_mode("RTL", sim_timeout_s=5)
        assert fleet.state(0).mode == "RTL"


def test_a_partition_cuts_one_direction_and_heals():
    with Fleet(1, link_faults=True) as fleet:
        g = fleet.gcs(0)
        g.wait_heartbeat()
        fleet.partition(0, "down")
        fleet.step(1)           # what the proxy forwarded before the cut has arrived ...
        g.drain()               # ... and is forgotten
        with pytest.raises(WaitTimeout):
            g.wait_heartbeat(sim_timeout_s=3)
        g.send(g.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))   # arm, uplink open
        fleet.run_until(lambda: fleet.state(0).armed, sim_timeout_s=3, what="armed (truth)")
        fleet.heal(0)
        g.wait_armed()
        stats = fleet.proxy.stats()
        assert stats["vehicle->mission"]["dropped"] > 0
        assert stats["mission->vehicle"]["dropped"] == 0


def test_link_fault_needs_the_proxy():
    with Fleet(1) as fleet:
        with pytest.raises(ValueError, match="link_faults=True"):
            fleet.partition(0)


def test_a_killed_vehicle_leaves_the_clock_and_the_rest_fly_on():
    with Fleet(2) as fleet:
        fleet.kill(1)
        g = fleet.gcs(0)
        g.takeoff(10.0)
        assert not fleet.state(1).alive and fleet.state(0).alive
        dead = fleet.gcs(1)
        with pytest.raises(WaitTimeout, match="HEARTBEAT of system 2"):
            dead.wait_heartbeat(sim_timeout_s=2)


def test_a_battery_at_the_low_level_triggers_the_failsafe_rtl():
    with Fleet(1) as fleet:
        g = fleet.gcs(0)
        g.takeoff(20.0)
        g.goto(200.0, 0.0, 20.0)
        fleet.set_battery(0, 0.14)                  # below [battery] low_frac = 0.15
        g.wait_statustext("Failsafe: battery, returning to launch", sim_timeout_s=5)
        g.wait_mode("AUTO.RTL", sim_timeout_s=5)
        with pytest.raises(ValueError, match=r"\[0, 1\]"):
            fleet.set_battery(0, 1.5)


# -- records -----------------------------------------------------------------------------------
def test_the_tlog_is_read_by_pymavlink(tmp_path):
    from pymavlink import mavutil
    with Fleet(1, record_dir=tmp_path) as fleet:
        g = fleet.gcs(0)
        g.arm()
        fleet.step(3)
    mlog = mavutil.mavlink_connection(str(tmp_path / "vehicle0.tlog"))
    seen = {}
    for _ in range(100_000):
        m = mlog.recv_match()
        if m is None:
            break
        seen.setdefault(m.get_type(), m)
    # (pymavlink's default dialect does not know our LOCKSTEP_READY: it skips those frames)
    assert {"HEARTBEAT", "LOCAL_POSITION_NED", "COMMAND_ACK", "COMMAND_LONG"} <= set(seen)
    assert seen["COMMAND_LONG"].command == 400 and seen["COMMAND_ACK"].result == 0
    dump = subprocess.run([sys.executable, MAVLOGDUMP, "--types", "COMMAND_ACK",
                           str(tmp_path / "vehicle0.tlog")], capture_output=True, text=True,
                          timeout=60)
    assert "COMMAND_ACK {command : 400, result : 0" in dump.stdout, dump.stdout + dump.stderr


def test_a_leak_is_reported():
    fleet = Fleet(1)
    t = fleet.sim._thread
    fleet._owned_threads.append(threading.Thread(target=lambda: None))    # never started: dead
    fleet.close()
    assert not t.is_alive()
    keep = threading.Event()
    alive = threading.Thread(target=keep.wait, name="swarmfire-test-leak", daemon=True)
    alive.start()
    fleet._owned_threads.append(alive)
    try:
        assert fleet.leaks() == ["thread swarmfire-test-leak"]
        fleet._closed = False
        with pytest.raises(LeakError, match="swarmfire-test-leak"):
            fleet.close()
    finally:
        keep.set()
        alive.join()


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="clock must be one of"):
        Fleet(1, clock="fast")
    with pytest.raises(ValueError, match="process must be one of"):
        Fleet(1, process="docker")
    with pytest.raises(ValueError, match="--autopilot"):
        Fleet(2, "px4,ardupilot,px4")


def test_one_port_allocator():
    import mission.link.ports as old
    import vehicle_sim.testing.ports as new
    assert old.free_udp_block is new.free_udp_block and old.ephemeral_range is new.ephemeral_range


@pytest.mark.slow
def test_a_subprocess_fleet_flies_as_the_in_process_one():
    with Fleet(2, "px4,ardupilot", process="subprocess") as fleet:
        g = fleet.gcs(1)
        g.takeoff(15.0)
        s = fleet.state(1)
        assert s.mode == "GUIDED" and s.altitude_m == pytest.approx(15.0, abs=1.0)
        assert s.spraying is None and s.alive
        proc = fleet.proc
    assert proc.poll() is not None and fleet.leaks() == []


@pytest.mark.slow
def test_the_fork_server_stops_its_children_and_can_be_turned_off(monkeypatch):
    from vehicle_sim.testing import forkserver
    fleet = Fleet(1, process="subprocess")
    assert isinstance(fleet.proc, forkserver.Child)
    fleet.gcs(0).wait_heartbeat()
    forkserver.shutdown()                       # the end of the test process: children go too
    fleet.proc.wait(15.0)
    fleet.close(check=False)
    monkeypatch.setenv("SWARMFIRE_TESTING_FORKSERVER", "0")
    with Fleet(1, process="subprocess") as cold:
        assert isinstance(cold.proc, subprocess.Popen)
        cold.gcs(0).wait_heartbeat()


@pytest.mark.slow
@pytest.mark.parametrize("client", ["dronekit", "mavproxy"])
def test_dronekit_and_mavproxy_fly_a_fleet_vehicle_on_its_connection_string(client, tmp_path):
    """The stock-client flows of ``swarmfire bench sitl-clients`` (mission/bench/clients.py),
    on a fleet's vehicle: the string they connect to is the fleet's ``connection(0)``."""
    from mission.bench import clients
    from vehicle_sim.protocol import pymavlink_url
    with Fleet(1, "ardupilot", clock="realtime", speedup=5.0) as fleet:
        c = fleet.connection(0)
        assert getattr(c, client) == pymavlink_url(0, fleet.sim.base_port)
        ph = (clients.dronekit_flow(fleet.sim) if client == "dronekit"
              else clients.mavproxy_flow(fleet.sim, str(tmp_path)))
        assert {"connect", "arm", "takeoff", "goto", "rtl"} <= set(ph)
        assert fleet.state(0).mode == "RTL"
