"""The testing API's reboot and GPS-loss faults, against what each autopilot's own code does
(vehicle_sim.sitl.reboot, vehicle_sim.sitl.gps, docs/testing.md).  Lockstep, in process: every
figure asserted is the same on every run."""
from __future__ import annotations

import time

import pytest

from vehicle_sim.sitl import gps as sitl_gps
from vehicle_sim.sitl import reboot as sitl_reboot
from vehicle_sim.sitl import telemetry
from vehicle_sim.testing import Fleet

pytestmark = pytest.mark.timeout(120)

REBOOT = sitl_reboot.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
BOOT_MODE = {"px4": "AUTO.LOITER", "ardupilot": "STABILIZE"}
KEPT_PARAM = {"px4": "MIS_TAKEOFF_ALT", "ardupilot": "FS_GCS_TIMEOUT"}


def _answer(g, send, msg_type):
    g.drain()                       # (not a streamed copy from before)
    return g._answer(lambda k: send(), msg_type, lambda m: True, msg_type, 3)


def _next_of(g, types, wall_s: float = 5.0):
    """The next frame of one of ``types`` from the vehicle (an answer: no sim time passes)."""
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        g._read()
        while g.queue:
            m = g.queue.popleft()
            if m.get_type() in types:
                return m
        time.sleep(0.001)
    raise AssertionError(f"none of {types} within {wall_s} s wall")


def _upload_two_waypoints(g, fleet):
    """MISSION_COUNT 2, then the item each MISSION_REQUEST(_INT) asks for (ArduPilot's item 0
    is home); the MISSION_ACK."""
    lat, lon, _ = fleet.home
    g.drain()
    g.send(g.mav.mission_count_encode(g.target, 1, 2, 0))
    for _ in range(4):
        m = _next_of(g, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
        if m.get_type() == "MISSION_ACK":
            return m
        g.send(g.mav.mission_item_int_encode(g.target, 1, m.seq, 6, 16, 0, 1, 0, 0, 0, 0,
                                             int(lat * 1e7) + 1000 * m.seq, int(lon * 1e7),
                                             20.0, 0))
    raise AssertionError("no MISSION_ACK")


def _mission_count(g) -> int:
    g.drain()
    return _answer(g, lambda: g.send(g.mav.mission_request_list_encode(g.target, 1, 0)),
                   "MISSION_COUNT").count


def _frames_this_tick(g) -> list[str]:
    g.poll()
    names = [m.get_type() for m in g.queue if m.get_srcSystem() == g.target]
    g.queue.clear()
    return names


@pytest.mark.parametrize("ap", ["px4", "ardupilot"])
def test_reboot_acks_first_is_silent_then_boots_with_parameters_and_mission_kept(ap):
    with Fleet(1, ap) as fleet:
        g = fleet.gcs(0)
        g.wait_heartbeat()
        g.set_parameter(KEPT_PARAM[ap], 7.0)
        assert _upload_two_waypoints(g, fleet).type == 0         # MAV_MISSION_ACCEPTED
        assert _mission_count(g) == 2
        fleet.advance(10.0)
        before = _answer(g, lambda: g._ask_time(), "SYSTEM_TIME").time_boot_ms
        assert before >= 10_000
        g.run_cmd(REBOOT, 1)                         # the COMMAND_ACK first: ACCEPTED
        silent = 0
        for _ in range(10):
            fleet.step(1)
            names = _frames_this_tick(g)
            if not names:
                silent += 1
            elif silent:
                break                               # back
        # not one frame to the GCS for the boot time (3 s of sim time: 3 ticks of 1 s), and the
        # tick of the boot itself: the new boot knows no ground station until this one's next
        # HEARTBEAT (sent before each tick, while the vehicle was still booting)
        assert silent == round(fleet.sim.reboot_boot_s / fleet.tick_s) + 1
        hb = g.wait_heartbeat()
        assert not hb.base_mode & 128                                   # disarmed
        assert g.mode_of(hb) == BOOT_MODE[ap]
        after = _answer(g, lambda: g._ask_time(), "SYSTEM_TIME").time_boot_ms
        assert after <= 4_000 and before >= 10_000                      # the clock restarted
        assert g.get_parameter(KEPT_PARAM[ap]) == 7.0                   # parameters kept
        assert _mission_count(g) == 2                                   # the mission kept
        g.takeoff(10.0)                                                 # and it flies again


def test_reboot_refused_armed_and_param1_as_each_autopilot_answers():
    with Fleet(2, "px4,ardupilot") as fleet:
        px4, ardu = fleet.gcs(0), fleet.gcs(1)
        for g in (px4, ardu):
            g.wait_heartbeat()
        # param1 0: PX4 "do nothing" ACCEPTED, ArduPilot UNSUPPORTED; 2 (shutdown): both refuse
        assert px4.run_cmd(REBOOT, 0, want_result=None).result == ACCEPTED
        assert ardu.run_cmd(REBOOT, 0, want_result=None).result == UNSUPPORTED
        assert px4.run_cmd(REBOOT, 2, want_result=None).result == DENIED
        assert ardu.run_cmd(REBOOT, 2, want_result=None).result == UNSUPPORTED
        for g in (px4, ardu):
            g.takeoff(10.0)
        # armed: PX4 DENIED, ArduPilot FAILED ("refuse reboot when armed"); it flies on
        assert fleet.reboot(0, want_result=None).result == DENIED
        assert fleet.reboot(1, want_result=None).result == FAILED
        fleet.step(5)
        assert all(fleet.state(i).armed and fleet.state(i).altitude_m > 9.0 for i in range(2))
        assert all(v.booting_until_s is None and v.reboot_at_s is None for v in fleet.sim.vehicles)


def test_fleet_reboot_waits_until_the_vehicle_is_back():
    with Fleet(1, "ardupilot") as fleet:
        g = fleet.gcs(0)
        g.wait_heartbeat()
        fleet.advance(5.0)
        t0 = fleet.sim_time_s
        assert fleet.reboot(0).result == ACCEPTED
        v = fleet.sim.vehicles[0]
        assert v.booting_until_s is None and v.boot_t_s > t0
        assert fleet.sim_time_s - t0 >= fleet.sim.reboot_boot_s
        assert g.wait_heartbeat().custom_mode == 0                      # STABILIZE


def _fly_north(fleet, g, alt=20.0):
    g.takeoff(alt)
    g.goto(100.0, 0.0, alt, wait=False)      # still on its way at the loss, there soon after
    fleet.advance(2.0)
    for mid in (24, 1):             # GPS_RAW_INT, SYS_STATUS at 1 Hz (ArduCopter: asked for)
        g.run_cmd(511, mid, 1e6)


@pytest.mark.parametrize("ap, dead_reckon_s, reaction_s, text, descend_mode", [
    ("px4", 5.0, 5.0, "Failsafe: no position estimate, descending", "AUTO.LAND"),
    ("ardupilot", 7.0, 8.0, "EKF Failsafe: changed to LAND Mode", "LAND"),
])
def test_gps_loss_degrades_the_reported_position_then_the_failsafe_descends(
        ap, dead_reckon_s, reaction_s, text, descend_mode):
    with Fleet(1, ap) as fleet:
        g = fleet.gcs(0)
        g.wait_heartbeat()
        _fly_north(fleet, g)
        v = fleet.sim.vehicles[0]
        fleet.gps_loss(0)
        t_loss = fleet.sim_time_s
        g.drain()
        raw = g.wait_message("GPS_RAW_INT", sim_timeout_s=2)
        assert (raw.fix_type, raw.satellites_visible, raw.eph) == (1, 0, 65535)
        status = g.wait_message("SYS_STATUS", sim_timeout_s=2)
        assert status.onboard_control_sensors_present & 0x20
        assert not status.onboard_control_sensors_health & 0x20        # GPS unhealthy
        # dead reckoning: the estimate runs on at the velocity of the loss, the vehicle stops
        # at its target: they part
        fleet.run_until(lambda: fleet.sim_time_s - t_loss >= dead_reckon_s - 1, 10)
        assert fleet.state(0).mode not in ("AUTO.LAND", "LAND")
        g.drain()
        lp = g.wait_message("LOCAL_POSITION_NED", sim_timeout_s=2)
        assert abs(lp.x - fleet.state(0).north_m) > 10.0
        # the position given up, then the autopilot's reaction, at its own time
        fleet.run_until(lambda: fleet.state(0).mode == descend_mode, 15, what=descend_mode)
        assert fleet.sim_time_s - t_loss == pytest.approx(reaction_s, abs=fleet.tick_s + 1e-6)
        g.poll()
        assert text in g.texts
        if ap == "ardupilot":
            assert "EKF variance" in g.texts
            flags = telemetry.STREAMS[193][1](fleet.sim, v)[0].flags
        else:
            flags = telemetry.STREAMS[230][1](fleet.sim, v)[0].flags
        assert flags == sitl_gps.ESTIMATOR_NO_POSITION                  # no horizontal position
        g.drain()
        frozen = g.wait_message("LOCAL_POSITION_NED", sim_timeout_s=2)
        fleet.step(3)
        g.drain()
        again = g.wait_message("LOCAL_POSITION_NED", sim_timeout_s=2)
        assert (again.x, again.y) == (frozen.x, frozen.y)               # constant position
        assert again.z > frozen.z                                       # descending (NED)
        s = fleet.state(0)
        assert abs(s.vn_mps) < 1.0 and abs(s.ve_mps) < 1.0              # no position control
        g.wait_disarmed(sim_timeout_s=60)                               # landed where it was


def test_gps_back_ardupilot_clears_its_failsafe_and_stays_in_land_px4_resumes():
    with Fleet(2, "px4,ardupilot") as fleet:
        gs = [fleet.gcs(i) for i in range(2)]
        for g in gs:
            g.wait_heartbeat()
            _fly_north(fleet, g, alt=40.0)
        for i in range(2):
            fleet.gps_loss(i)
        fleet.run_until(lambda: fleet.state(0).mode == "AUTO.LAND"
                        and fleet.state(1).mode == "LAND", 15, what="both descending")
        # no position: ArduCopter refuses a position mode
        gs[1].run_cmd(176, 1, 4, want_result=FAILED)                    # DO_SET_MODE GUIDED
        assert "Mode change to GUIDED failed: requires position" in gs[1].texts
        for i in range(2):
            fleet.gps_loss(i, on=False)
        fleet.step(1)
        assert fleet.state(0).mode == "AUTO.LOITER"                     # PX4: Hold again
        assert "EKF Failsafe Cleared" not in gs[1].texts                # the checks count down
        fleet.step(1)
        gs[1].poll()
        assert "EKF Failsafe Cleared" in gs[1].texts
        assert fleet.state(1).mode == "LAND"                            # ArduCopter: stays
        gs[1].run_cmd(176, 1, 4)                                        # GUIDED: allowed again


def test_gps_loss_disarmed_takes_no_action():
    with Fleet(2, "px4,ardupilot") as fleet:
        gs = [fleet.gcs(i) for i in range(2)]
        for i, g in enumerate(gs):
            g.wait_heartbeat()
            fleet.gps_loss(i)
        fleet.step(12)
        gs[1].poll()
        assert "EKF variance" in gs[1].texts
        assert not any("Failsafe" in t for t in gs[0].texts + gs[1].texts)
        assert [fleet.state(i).mode for i in range(2)] == ["AUTO.LOITER", "STABILIZE"]


@pytest.mark.slow
def test_reboot_of_a_subprocess_fleet():
    """Over MAVLink only (the vehicles in another process): the ACK, then the vehicle back with
    its clock restarted, disarmed, in its boot mode."""
    with Fleet(2, "px4,ardupilot", process="subprocess") as fleet:
        for i, mode in enumerate(("AUTO.LOITER", "STABILIZE")):
            g = fleet.gcs(i)
            g.wait_heartbeat()
            fleet.advance(5.0)
            assert fleet.reboot(i).result == ACCEPTED       # waits for the restarted clock
            hb = g.wait_heartbeat()
            assert g.mode_of(hb) == mode and not hb.base_mode & 128
