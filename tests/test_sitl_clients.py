"""Stock clients fly the flavour they support (issue 13, Must 3), in the default suite.

* MAVProxy (installed by ``make setup`` with ``--no-deps``, see the Makefile) on ArduPilot:
  ``mode guided``, ``arm throttle``, ``takeoff 20``, ``guided LAT LON ALT``, ``rtl`` typed into
  its stdin after it connected;
* DroneKit (``dronekit2``) on ArduPilot: ``connect``, ``simple_takeoff``, ``simple_goto``,
  ``mode = VehicleMode("RTL")``;
* MAVSDK (native binding) on PX4: arm, takeoff, offboard goto, RTL (both packagings' offboard
  flights are in tests/test_sitl_mavsdk.py).

A client missing from the environment fails the test rather than skipping it: the project
installs every one of them.  No time is asserted (bench ``sitl-clients`` measures them); every
phase is bounded in wall time (mission/bench/clients.py).  Why MAVProxy and DroneKit do not fly
PX4 (OFFBOARD needs a setpoint stream neither sends) is in docs/sitl.md.
"""
from __future__ import annotations

import pytest

from mission.bench import clients
from sitl_helpers import small_scenario, start_sim

SPEEDUP = 5.0
PHASES = ("connect", "arm", "takeoff", "goto", "rtl")


def _check(ph):
    for k in PHASES:
        assert k in ph, ph
        assert ph[k]["wall_s"] >= 0.0 and ph[k]["sim_s"] >= 0.0


def test_mavproxy_flies_ardupilot(tmp_path):
    assert clients.mavproxy_executable() is not None, \
        "MAVProxy missing: make setup installs it (pip install --no-deps MAVProxy)"
    sim = start_sim(small_scenario(), 1, speedup=SPEEDUP, autopilot="ardupilot")
    try:
        ph = clients.mavproxy_flow(sim, str(tmp_path))
    finally:
        sim.close()
    _check(ph)
    # the climb and the 100-m leg take sim time the vehicle's speeds allow, not zero
    assert ph["takeoff"]["sim_s"] > 1.0 and ph["goto"]["sim_s"] > 5.0


def test_dronekit_flies_ardupilot():
    sim = start_sim(small_scenario(), 1, speedup=SPEEDUP, autopilot="ardupilot")
    try:
        ph = clients.dronekit_flow(sim)
    finally:
        sim.close()
    _check(ph)
    assert ph["client_view"] == {"mode": "RTL", "armed": True}
    assert ph["takeoff"]["sim_s"] > 1.0 and ph["goto"]["sim_s"] > 5.0


def test_mavsdk_flies_px4_arm_takeoff_offboard_goto_rtl():
    sim = start_sim(small_scenario(), 1, speedup=SPEEDUP)
    try:
        ph = clients.mavsdk_flow(sim)
    finally:
        sim.close()
    _check(ph)
    assert ph["takeoff"]["sim_s"] > 1.0 and ph["goto"]["sim_s"] > 5.0


# -- stock scripts without MAVLINK20 (issue 19): MAVLink 1 as the autopilots take it ---------
STOCK_SPEEDUP = 10.0


def _returned_home(sim):
    v = sim.vehicles[0]
    return abs(sim.position(v)[0] - v.home_xy[0]) < 3.0 and abs(sim.position(v)[1] - v.home_xy[1]) < 3.0


def test_stock_dronekit_without_mavlink20_flies_ardupilot():
    """examples/stock_dronekit.py in a process without MAVLINK20: it speaks MAVLink 1 first,
    the ArduCopter-flavoured vehicle takes it and answers in MAVLink 2 (SERIALn_PROTOCOL 2),
    pymavlink switches to 2; it takes off, flies to the point and returns."""
    sim = start_sim(small_scenario(), 1, speedup=STOCK_SPEEDUP, autopilot="ardupilot")
    try:
        ph = clients.stock_script_flow(sim, "dronekit")
        v = sim.vehicles[0]
        assert v.rx_mavlink1 >= 1                   # it did start in MAVLink 1
        assert _returned_home(sim) and v.alt_m > 1.0
    finally:
        sim.close()
    _check(ph)
    assert ph["client_view"] == {"mode": "RTL", "armed": True, "wire": "2.0"}
    assert ph["takeoff"]["sim_s"] > 1.0 and ph["goto"]["sim_s"] > 5.0


@pytest.mark.parametrize("mavlink20", [False, True], ids=["MAVLINK20-unset", "MAVLINK20-set"])
def test_stock_pymavlink_script_flies_px4(mavlink20):
    """examples/stock_pymavlink_px4.py: without MAVLINK20 the PX4-flavoured vehicle answers in
    MAVLink 1 (MAV_PROTO_VER 0) and the whole flight is MAVLink 1; with it, MAVLink 2."""
    sim = start_sim(small_scenario(), 1, speedup=STOCK_SPEEDUP)
    try:
        ph = clients.stock_script_flow(sim, "pymavlink", mavlink20=mavlink20)
        v = sim.vehicles[0]
        (peer,) = v.peers.values()
        assert peer.mavlink1 is (not mavlink20)
        assert (v.rx_mavlink1 > 0) is (not mavlink20)
        assert _returned_home(sim)
    finally:
        sim.close()
    _check(ph)
    assert ph["client_view"] == {"wire": "2.0" if mavlink20 else "1.0"}
    assert ph["takeoff"]["sim_s"] > 1.0 and ph["goto"]["sim_s"] > 5.0
