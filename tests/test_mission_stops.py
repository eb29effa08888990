"""The mission layer's stops and diagnostics (issue 19): set-up waits name only the vehicles that
did not answer; the planner never silences the setpoint stream (PX4 offboard at every speed-up);
every end of a mission (SIGINT, SIGTERM, a fatal error, the time cap) turns every sprayer off,
confirmed, before Hold, so a fire under the vehicles stops shrinking.

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")

from mission.link.mavlink import LinkConfig, LinkError                    # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                   # noqa: E402
from mission.link.runner import MissionSetup                              # noqa: E402
from vehicle_sim.scenario import load_scenario                            # noqa: E402
from sitl_helpers import start_sim                                        # noqa: E402
from test_mission_sitl import SMALL, _start_sim, _stop                    # noqa: E402

ONE_FIRE = Path(__file__).parent / "data" / "one_fire.toml"


def test_connect_timeout_names_only_the_vehicles_that_did_not_answer():
    """3 vehicles expected, 2 up: the error names vehicle 2 (its sysid and port) alone."""
    scn = load_scenario(SMALL)
    sim = start_sim(scn, n=2)
    try:
        setup = MissionSetup.build(scn, "MSCIDC", [3], 1)
        m = MavlinkMission(setup, LinkConfig(base_port=sim.base_port, connect_timeout_s=1.5,
                                             verbose=False))
        try:
            with pytest.raises(LinkError) as err:
                m.connect()
        finally:
            m.close()
    finally:
        sim.stop()
    text = str(err.value)
    assert f"missing vehicle(s) [2 (sysid 3, udp 127.0.0.1:{sim.base_port + 2})]" in text, text
    assert "0 (sysid" not in text and "1 (sysid" not in text


# -- PX4 offboard at every speed-up ---------------------------------------------------------------
@pytest.mark.parametrize("speedup", [pytest.param(10, marks=pytest.mark.slow), 20])
def test_px4_offboard_holds_at_speedup(tmp_path, speedup):
    """Airborne PX4 vehicles (in Hold at boot) switched to OFFBOARD and flown at speed-up 10 and
    20: no vehicle hits the offboard-loss failsafe (COM_OF_LOSS_T = 1 s of sim time, 100 / 50 ms
    of wall time), so none is taken back from Hold (speed-up 10 is in the slow slice: 20 is
    the stricter of the two).  Before the fix the first planner step (the
    compiled planner's load, 2.4 wall s) put every vehicle in Hold at speed-up 10."""
    scn = load_scenario(ONE_FIRE)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    proc, base = _start_sim(tmp_path, setup, "--speedup", str(speedup), "--airborne",
                            "--autopilot", "px4", scenario=ONE_FIRE)
    m = MavlinkMission(setup, LinkConfig(base_port=base, wall_timeout_s=40.0, verbose=False,
                                         linger_s=0.0))
    set_up = m.set_up

    def set_up_then_cap():                  # 20 sim s of flight however long the set-up took
        t_start = set_up()
        m.cfg.time_cap_s = t_start + 20.0
        return t_start
    m.set_up = set_up_then_cap
    try:
        res = m.run()
        texts = [t for l in m.fleet for t in l.texts]
    finally:
        m.close()
        _stop(proc)
    link = res["link"]
    assert link["end"] in ("time cap", "every fire out"), link["end"]
    assert link["planner_ticks"] >= 15                  # it flew
    assert not [t for t in texts if "offboard lost" in t], texts
    assert link["offboard_resumes"] == {}
