"""The mission layer on what a real autopilot gives it (issue 13, Must 4).

* real time on ArduCopter-flavoured vehicles: the streams are asked for (ArduPilot streams
  nothing until asked) and the planner flies on them in GUIDED;
* the standard fallback: without our dialect's THERMAL_READING / FIRE_REPORT
  (``sensors="standard"``) the mission still sets up and flies, searching, and never detects;
* a companion computer's temperature detector on NAMED_VALUE_FLOAT (SF_TEMP, SF_DTDT) reaches the
  observation; the dialect's THERMAL_READING is ignored under ``standard``.

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from mission.link.mavlink import LinkConfig, fly                       # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                  # noqa: E402
from mission.link.runner import MissionSetup                             # noqa: E402
from vehicle_sim.protocol import load_dialect                            # noqa: E402
from vehicle_sim.scenario import load_scenario                           # noqa: E402
from test_mission_sitl import SMALL, _start_sim, _stop                   # noqa: E402

WALL_S = 90.0


def _fly_real_time(tmp_path, autopilot, time_cap_s, over_fire=False, **cfg):
    """Real time (x5), airborne; with ``over_fire`` vehicle 0 starts above fire 0's centre, so
    with our dialect the fire is detected at the first planner tick."""
    scn = load_scenario(SMALL)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    positions = None
    if over_fire:
        from mission.cli.mission import start_positions
        positions = start_positions(setup)
        positions[0] = [float(c) for c in scn.fire_centres[0]]
    proc, base = _start_sim(tmp_path, setup, "--speedup", "5", "--airborne", "--autopilot", autopilot,
                            positions=positions)
    try:
        return fly(setup, LinkConfig(base_port=base, lockstep=False, wall_timeout_s=WALL_S,
                                     verbose=False, linger_s=0.0, time_cap_s=time_cap_s, **cfg))
    finally:
        _stop(proc)


def test_real_time_on_ardupilot_asks_for_streams_and_flies_guided(tmp_path):
    res = _fly_real_time(tmp_path, "ardupilot", 40.0)
    link = res["link"]
    assert link["end"] == "time cap", link
    assert set(link["autopilots"].values()) == {"ardupilot"}
    assert set(link["sensors"].values()) == {"dialect"}          # FIRE_REPORT/THERMAL at 1 Hz asked
    # the asked-for streams came: LOCAL_POSITION_NED at 10 Hz from 6 vehicles from the mission
    # start (real time: the world ran during the set-up) to the cap, at least half of it (an
    # ArduPilot vehicle sends nothing unasked but its 1 Hz HEARTBEAT and the 1 Hz sensors)
    flown = 40.0 - link["mission_start_sim_s"]
    assert link["rx_frames"] >= 6 * 5 * flown
    # and the planner flew on them (a loaded host makes the real-time layer skip planner periods)
    assert link["planner_ticks"] >= 5
    assert link["lost_vehicles"] == {} and link["offboard_resumes"] == {}


# ArduPilot in the slow slice (CI runs it: ~27 s of real-time processes); PX4 stays here
@pytest.mark.parametrize("autopilot", ["px4", pytest.param("ardupilot", marks=pytest.mark.slow)])
def test_without_our_dialect_the_mission_searches_and_never_detects(tmp_path, autopilot):
    """The standard fallback: positions from LOCAL_POSITION_NED, no temperature (no companion
    sensor on the link), no fire reports: the planner searches and no fire is detected, though
    vehicle 0 flies right above fire 0; with the dialect the same start detects it at once."""
    cap = 40.0
    res = _fly_real_time(tmp_path, autopilot, cap, over_fire=True, sensors="standard")
    link = res["link"]
    assert link["end"] == "time cap", link
    assert set(link["sensors"].values()) == {"standard"}
    assert link["planner_ticks"] >= 0.5 * (cap - link["mission_start_sim_s"])
    assert res["fires"][0]["detection_time_s"] is None and res["detection_time_s"] is None
    with_dialect = _fly_real_time(tmp_path, autopilot, cap, over_fire=True)
    assert set(with_dialect["link"]["sensors"].values()) == {"dialect"}
    assert with_dialect["fires"][0]["detection_time_s"] is not None


def _send(dialect, sysid, compid, port, build):
    """One frame from (sysid, compid) to a fleet socket on 127.0.0.1:port."""
    out = []

    class _Sink:
        def write(self, b):
            out.append(bytes(b))
    mav = dialect.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
    build(mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for b in out:
            s.sendto(b, ("127.0.0.1", port))


def _poll_until(m, cond, wall_s=5.0):
    deadline = time.monotonic() + wall_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        m.fleet.poll(0.02)


@pytest.mark.parametrize("sensors", ["auto", "standard"])
def test_companion_named_value_float_reaches_the_observation(sensors):
    """NAMED_VALUE_FLOAT SF_TEMP / SF_DTDT from the vehicle's companion (its sysid, component
    191) is the temperature of a vehicle flown on standard messages; under ``standard`` a
    THERMAL_READING from the autopilot is ignored."""
    setup = MissionSetup.build(load_scenario(SMALL), "MSCIDC", None, 1)
    m = MavlinkMission(setup, LinkConfig(verbose=False, sensors=sensors))
    d = load_dialect()
    try:
        m.dialect_sensors.discard(2)               # vehicle 2: no dialect sensors (auto mode)
        link = m.fleet.links[2]
        port = link.sock.getsockname()[1]
        _send(d, link.sysid, 191, port, lambda mav: (
            mav.named_value_float_send(1000, b"SF_TEMP", 12.5),
            mav.named_value_float_send(1000, b"SF_DTDT", -0.25)))
        _send(d, link.sysid, 1, port, lambda mav: mav.thermal_reading_send(1000, 0, 399.0, 99.0, 9.0, 0.0, 255))
        _send(d, link.sysid, 1, port, lambda mav: mav.heartbeat_send(2, 3, 1, 4, 4))
        _poll_until(m, lambda: "SF_DTDT" in link.named and link.last_heartbeat_wall is not None)
        assert link.conv.name == "ardupilot"                      # HEARTBEAT autopilot 3
        link.time_ms = 1000
        obs = m.observe()
        if sensors == "standard":
            assert link.thermal is None                           # dropped: not a standard message
        assert obs.T[2] == np.float32(12.5) and obs.dTdt[2] == np.float32(-0.25)
        assert obs.T[0] == 0.0 and obs.dTdt[0] == 0.0             # no sensor at all: zero
        # a stale value (older than report_fresh_s) is no reading
        link.time_ms = 1000 + int(m.cfg.report_fresh_s * 1000) + 500
        assert m.observe().T[2] == 0.0
    finally:
        m.close()
