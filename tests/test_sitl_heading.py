"""Heading (issue 19, item 9): continuous when the vehicle stops, in range on the wire.

The end of an RTL used to flip the reported heading by 180 degrees (246.3 -> 66.3): the heading
followed the velocity, and the velocity reverses for a moment as the vehicle settles onto home.
The simulator is stepped by hand here (no thread, no UDP): deterministic and fast.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from sitl_helpers import small_scenario
from vehicle_sim.sitl import Sim, flight, modes
from vehicle_sim.sitl.telemetry import centidegrees
from vehicle_sim.sitl.vehicle import MODE_HOLD, MODE_RTL


@settings(max_examples=300, deadline=None)
@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_centidegrees_always_in_0_to_35999(rad):
    c = centidegrees(rad)
    assert 0 <= c <= 35999
    err = (c / 100.0 - math.degrees(rad)) % 360.0
    assert min(err, 360.0 - err) <= 0.005 + 1e-9


def test_359_996_degrees_is_0_not_36000():
    assert centidegrees(math.radians(359.996)) == 0
    assert centidegrees(math.radians(-0.004)) == 0


def _sim(autopilot):
    from vehicle_sim.testing.ports import on_free_block
    return on_free_block(1, lambda base: Sim(small_scenario(), 1, airborne=True, autopilot=autopilot,
                                             start_positions=np.array([[600.0, 500.0]]),
                                             base_port=base))


def _headings_through_rtl(autopilot):
    sim = _sim(autopilot)
    try:
        v = sim.vehicles[0]
        v.home_xy = np.array([450.0, 300.0])         # home to the south-west: bearing ~216.9 deg
        modes.enter(sim, v, MODE_RTL)
        if autopilot == "ardupilot":
            v.ap_mode = 6
        out = []
        for _ in range(int(200.0 / sim.physics.physics_dt_s)):     # 200 s of sim time, bounded
            sim._physics_step()
            out.append((centidegrees(v.yaw_rad), float(np.hypot(*(sim.position(v) - v.home_xy))),
                        v.in_air))
            if not v.in_air:
                break
        return out
    finally:
        sim.close()


def test_heading_holds_through_the_end_of_rtl_on_both_flavours():
    bearing = math.degrees(math.atan2(450.0 - 600.0, 300.0 - 500.0)) % 360.0    # east, north
    for autopilot in ("px4", "ardupilot"):
        trace = _headings_through_rtl(autopilot)
        assert not trace[-1][2], f"{autopilot}: did not land within the bound"
        homeward = [h for h, d, _ in trace if d < 150.0]           # on the way home and after
        assert homeward, autopilot
        assert all(abs(h / 100.0 - bearing) < 0.5 for h in homeward), \
            (autopilot, sorted(set(homeward)))


def test_heading_faces_the_target_and_freezes_within_2_m():
    class V:
        mode, setpoint, yaw_rad = MODE_HOLD, None, 0.3
    v = V()
    flight.update_heading(v, np.array([0.0, 0.0]), np.array([10.0, 0.0]), np.zeros(2))
    assert math.isclose(v.yaw_rad, math.pi / 2)                    # target due east
    flight.update_heading(v, np.array([9.0, 0.0]), np.array([10.0, 0.5]), np.zeros(2))
    assert math.isclose(v.yaw_rad, math.pi / 2)                    # within 2 m: held
    flight.update_heading(v, np.array([9.0, 0.0]), np.array([9.5, 0.0]), np.array([0.0, -3.0]))
    assert math.isclose(abs(v.yaw_rad), math.pi)                   # a velocity command: south
