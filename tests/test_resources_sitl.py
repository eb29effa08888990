"""Issue 14 over MAVLink: the SITL vehicles' tanks, batteries and failsafes, and lockstep parity.

* lockstep parity: a scripted plug-in (tests/resource_planners.py) that refills, swaps and runs
  into the failsafe gives, over MAVLink with the mission layer reading only standard telemetry,
  exactly the in-process mission (per flavour and on a mixed fleet);
* one SITL vehicle in real time (speed-up): the firmware's parameters, BATTERY_STATUS fields,
  refill / swap / failsafe STATUSTEXTs, the RTL mode and the landing.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from mission.link.runner import run_mission
from sitl_helpers import OFFBOARD, Gcs, start_sim
from test_mission_sitl import _fly_sitl
from vehicle_sim.world import resources as res
from vehicle_sim.scenario import load_scenario

RSC = Path(__file__).parent / "data" / "resources_small.toml"
SHUTTLE = "resource_planners:Shuttle"
CAP_S = 600.0
PX4_RTL, PX4_LAND = 84148224, 100925440     # AUTO.RTL, AUTO.LAND custom modes


def _assert_resource_parity(res_d: dict, ref) -> None:
    assert res_d["link"]["end"] == "time cap"
    r = ref.to_dict()
    for k in ("completed", "detection_time_s", "sim_time_s", "refills", "swaps",
              "lost_to_failsafe", "vehicles"):
        assert res_d[k] == r[k], k
    for f, g in zip(res_d["fires"], r["fires"]):
        assert f["detection_time_s"] == g["detection_time_s"]
    # (the FER of a mission cut by the time cap is not compared: over MAVLink a burning fire's
    # peak is bounded from the reports, mission/link/mavlink/mission.py _result)


@pytest.fixture(scope="module")
def shuttle_ref():
    ref = run_mission(load_scenario(RSC), SHUTTLE, None, 1, time_cap_s=CAP_S)
    # the fixture drives every mechanism: refills, swaps, failsafes to the end
    assert ref.refills >= 4 and ref.swaps == 4 and ref.lost_to_failsafe == 4
    assert all(v["docked"] == res.DOWN for v in ref.vehicles)
    return ref


# PX4 alone in the slow slice: the default suite's mixed fleet flies the same mission with two
# PX4 vehicles beside two ArduPilot ones
@pytest.mark.parametrize("autopilot", [pytest.param("px4", marks=pytest.mark.slow),
                                       "ardupilot,px4,px4,ardupilot"])
def test_lockstep_resource_mission_equals_in_process(tmp_path, shuttle_ref, autopilot):
    out = _fly_sitl(tmp_path, SHUTTLE, 1, "--wait-mission-start", "--autopilot", autopilot,
                    scenario=RSC, time_cap_s=CAP_S)
    _assert_resource_parity(out, shuttle_ref)


def test_lockstep_without_policy_runs_dry_like_in_process(tmp_path):
    """No resource policy (MSCIDC ignores resources): the tanks run dry and every battery hits
    the failsafe, over MAVLink as in-process (ArduPilot's BATT_FS_LOW_ACT / BATT_FS_CRT_ACT)."""
    ref = run_mission(load_scenario(RSC), "MSCIDC", None, 1, time_cap_s=300.0)
    assert ref.lost_to_failsafe == 4
    out = _fly_sitl(tmp_path, "MSCIDC", 1, "--wait-mission-start", "--autopilot", "ardupilot",
                    scenario=RSC, time_cap_s=300.0)
    _assert_resource_parity(out, ref)


# -- one vehicle in real time --------------------------------------------------------------------
@pytest.fixture
def rsim():
    # vehicle 0 boots at the water source, vehicle 1 100 m south of the battery base (a vehicle
    # taking off inside a base's radius would be swapped during the climb: the world is planar)
    s = start_sim(load_scenario(RSC), 2, speedup=8.0,
                  start_positions=[[400.0, 400.0], [1600.0, 300.0]])
    yield s
    s.close()


def _offboard_at(gcs, north, east):
    gcs.set_offboard_timeout(30.0)
    gcs.arm()
    gcs.takeoff()
    send = lambda: gcs.setpoint(north, east, -50.0)      # noqa: E731
    send()
    gcs.wait("LOCAL_POSITION_NED", every=send, what="setpoints", sim_s=1)
    gcs.change_mode(OFFBOARD)
    return send


def _param(gcs, name):
    gcs.drain()
    gcs.mav.param_request_read_send(gcs.target, 1, name.encode(), -1)
    return gcs.wait("PARAM_VALUE", lambda m: m.param_id == name, what=name).param_value


def test_px4_battery_parameters_mirror_the_scenario(rsim):
    gcs = Gcs(rsim, 0)
    gcs.wait_heartbeat()
    bs = rsim.scenario.battery
    # ("rtl" at 0.30, "land" at 0.15) is COM_LOW_BAT_ACT = 3 with CRIT = 0.30, EMERGEN = 0.15
    import struct
    raw = _param(gcs, "COM_LOW_BAT_ACT")          # INT32, byte-wise in the float
    assert struct.unpack("<i", struct.pack("<f", raw))[0] == 3
    assert _param(gcs, "BAT_CRIT_THR") == pytest.approx(0.30)
    assert _param(gcs, "BAT_EMERGEN_THR") == pytest.approx(0.15)
    assert _param(gcs, "BAT1_CAPACITY") == bs.capacity_mah
    gcs.drain()
    gcs.mav.param_request_read_send(gcs.target, 1, b"BAT_ENDUR_S", -1)   # replaced by [battery]
    with pytest.raises(AssertionError):
        gcs.wait("PARAM_VALUE", lambda m: m.param_id == "BAT_ENDUR_S", wall_s=1.0)
    gcs.close()


def test_refill_is_seen_in_statustext_and_battery_status(rsim):
    gcs = Gcs(rsim, 0)
    gcs.wait_heartbeat()
    send = _offboard_at(gcs, 400.0, 400.0)
    rsim.world.water_kg[0] = 5.0            # a tank three quarters empty, holding at the source
    gcs.wait_statustext("Refill started", every=send, every_wall_s=0.1, sim_s=30)
    tank = gcs.wait("BATTERY_STATUS", lambda m: m.id == 1 and m.charge_state == 7, every=send,
                    every_wall_s=0.1, what="tank CHARGING")
    assert tank.battery_function == 4 and 0 < tank.current_consumed < 15000   # mL used
    gcs.wait_statustext("Refill complete", every=send, every_wall_s=0.1, sim_s=30)
    full = gcs.wait("BATTERY_STATUS", lambda m: m.id == 1 and m.charge_state == 1, every=send,
                    every_wall_s=0.1, what="tank full")
    assert full.current_consumed == 0 and full.battery_remaining == 100
    pack = gcs.wait("BATTERY_STATUS", lambda m: m.id == 0, every=send, every_wall_s=0.1)
    bs = rsim.scenario.battery
    volt = pack.voltages[0] / 1000.0
    assert bs.cells * bs.cell_empty_v < volt < bs.cells * bs.cell_full_v
    assert pack.current_battery > 0 and pack.current_consumed > 0 and pack.type == 1
    assert pack.energy_consumed == -1                      # PX4 sends no energy
    st = gcs.wait("SYS_STATUS", every=send, every_wall_s=0.1)
    assert st.voltage_battery > 0 and st.battery_remaining >= pack.battery_remaining
    gcs.close()


def test_swap_then_low_battery_rtl_lands_at_home(rsim):
    gcs = Gcs(rsim, 1)
    gcs.wait_heartbeat()
    send = _offboard_at(gcs, 400.0, 1600.0)               # hold over the base (NED: north, east)
    cap = rsim.scenario.battery.capacity_j
    rsim.world.battery_j[1] = 0.5 * cap
    gcs.wait_statustext("Battery swap started", every=send, every_wall_s=0.1, sim_s=40)
    hot = gcs.wait("BATTERY_STATUS", lambda m: m.id == 0 and m.mode == 2, every=send,
                   every_wall_s=0.1, what="HOT_SWAP")
    assert hot.id == 0
    gcs.wait_statustext("Battery swap complete", every=send, every_wall_s=0.1, sim_s=40)
    # then the low-battery failsafe: fly 100 m north, the battery just above 30 %
    send = lambda: gcs.setpoint(500.0, 1600.0, -50.0)      # noqa: E731
    # (holding at the base with a battery not quite full may start another swap first)
    gcs.wait("LOCAL_POSITION_NED", lambda m: m.x > 450.0, every=send, every_wall_s=0.1, sim_s=90,
             wall_s=30)
    rsim.world.battery_j[1] = 0.3005 * cap
    gcs.wait_statustext("Critical battery level", every=send, every_wall_s=0.1, sim_s=30)
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_RTL, every=send, every_wall_s=0.1,
             what="RTL")
    gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == 1, every=send, every_wall_s=0.1,
             sim_s=120, wall_s=30, what="landed")
    p = gcs.position()
    assert abs(p.x - 300.0) < 3.0 and abs(p.y - 1600.0) < 3.0     # home: where it armed
    assert rsim.world.docked[1] == res.DOWN
    gcs.close()


def test_ardupilot_parameters_and_tank_as_a_fuel_monitor():
    s = start_sim(load_scenario(RSC), 1, speedup=8.0, autopilot="ardupilot")
    try:
        gcs = Gcs(s, 0)
        gcs.wait_heartbeat()
        bs = s.scenario.battery
        assert _param(gcs, "BATT_FS_LOW_ACT") == 2 and _param(gcs, "BATT_FS_CRT_ACT") == 1
        assert _param(gcs, "BATT_LOW_MAH") == round(0.30 * bs.capacity_mah)
        assert _param(gcs, "BATT2_CAPACITY") == 20000         # the tank, in mL
        gcs.run_cmd(512, 147)                                  # REQUEST_MESSAGE BATTERY_STATUS
        pack = gcs.wait("BATTERY_STATUS", lambda m: m.id == 0)  # both instances, in id order
        tank = gcs.wait("BATTERY_STATUS", lambda m: m.id == 1)
        assert (tank.battery_function, tank.type, tank.current_consumed) == (0, 0, 0)
        assert pack.energy_consumed >= 0 and pack.battery_remaining == 100
        gcs.close()
    finally:
        s.close()


@pytest.mark.slow          # ~9 s each (three processes); the in-process lockstep parity tests above stay in the default suite
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_swarmfire_sitl_lockstep_equals_run_and_the_tlog_shows_it(tmp_path, shuttle_ref, autopilot):
    """``swarmfire sitl --lockstep`` (sim, GCS and mission layer as three processes) on the
    resource scenario: the mission layer's result is the in-process one, and the GCS's tlog
    holds the refills, swaps and failsafes (STATUSTEXT, BATTERY_STATUS)."""
    import json
    import os
    import subprocess
    import sys
    tlog, out = tmp_path / "flight.tlog", tmp_path / "mission.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).parent)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    cmd = [sys.executable, "-m", "mission.cli", "sitl", "--lockstep", "--scenario", str(RSC),
           "--method", SHUTTLE, "--seed", "1", "--time-cap", str(CAP_S), "--autopilot", autopilot,
           "--tlog", str(tlog), "--mission-out", str(out), "--wall-timeout", "90", "--quiet"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env)
    assert run.returncode in (0, 3), run.stdout + run.stderr     # 3: the fire outlives the cap
    _assert_resource_parity(json.loads(out.read_text()), shuttle_ref)
    try:
        from gcs.tlog import read_tlog
    except ModuleNotFoundError:
        pytest.skip("gcs package not installed: mission side checked only")
    from vehicle_sim.protocol import load_dialect
    recs = [m for _, m in read_tlog(tlog, load_dialect())]
    texts = [m.text for m in recs if m.get_type() == "STATUSTEXT"]
    for t in ("Refill started", "Refill complete", "Battery swap started", "Battery swap complete"):
        assert sum(t == x for x in texts) >= 4 if "swap" in t else sum(t == x for x in texts) >= 1
    assert any("attery" in x and ("ailsafe" in x) for x in texts)
    batt = [m for m in recs if m.get_type() == "BATTERY_STATUS"]
    assert any(m.id == 1 and m.charge_state == 7 for m in batt)       # a tank refilling
    assert any(m.id == 0 and m.mode == 2 for m in batt)               # a pack being swapped


def test_a_client_takes_a_vehicle_back_from_the_battery_rtl(rsim):
    """PX4 lets the user take over from a battery RTL (OFFBOARD again): the world frees the
    vehicle, and the level it passed does not trigger again."""
    gcs = Gcs(rsim, 0)
    gcs.wait_heartbeat()
    send = _offboard_at(gcs, 600.0, 400.0)
    gcs.wait("LOCAL_POSITION_NED", lambda m: m.x > 550.0, every=send, every_wall_s=0.1, sim_s=30)
    rsim.world.battery_j[0] = 0.3005 * rsim.scenario.battery.capacity_j
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_RTL, every=send, every_wall_s=0.1,
             sim_s=30, what="RTL")
    assert rsim.world.docked[0] == res.FAILSAFE
    gcs.run_cmd(176, 1 | 128, 6, 0)                        # DO_SET_MODE OFFBOARD
    gcs.wait_statustext("Failsafe: control taken back", every=send, every_wall_s=0.1, sim_s=10)
    for _ in range(20):
        gcs.wait("HEARTBEAT", every=send, every_wall_s=0.1)
        assert rsim.world.docked[0] == res.FREE and rsim.world.fs_level[0] == 1
    gcs.close()


def test_lockstep_battery_only_mission_completes_bit_for_bit(tmp_path):
    """[battery] without [water] (unlimited water, the paper's sprayer): the mission puts the
    fire out, and every metric, the FER included, is the in-process one; the old tank model
    (SPR_TANK_KG) stays on BATTERY_STATUS id 1."""
    from test_mission_sitl import _assert_parity
    text = RSC.read_text()
    start, end = text.index("[water]"), text.index("[battery]")
    scn = tmp_path / "battery_only.toml"
    scn.write_text(text[:start] + text[end:])
    ref = run_mission(load_scenario(scn), "Levy-DFC", None, 2, time_cap_s=300.0)
    assert ref.completed and ref.vehicles[0]["water_kg"] is None
    out = _fly_sitl(tmp_path, "Levy-DFC", 2, "--wait-mission-start", scenario=scn, time_cap_s=300.0)
    _assert_parity(out, ref)
    assert out["vehicles"] == ref.to_dict()["vehicles"]


@pytest.mark.slow          # ~32 s each in real time; the lockstep tests above cover the same logic
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_real_time_mission_reads_tanks_and_batteries(tmp_path, autopilot):
    """Real time (x5, airborne): the mission layer gets the pack and the tank from BATTERY_STATUS
    (ArduPilot: asked for in EXTRA3), so the Shuttle fixture refills (timing differs from the
    in-process run, so only the mechanisms are checked)."""
    from mission.link.mavlink import LinkConfig, fly
    from mission.link.runner import MissionSetup
    from test_mission_sitl import _start_sim, _stop
    setup = MissionSetup.build(load_scenario(RSC), SHUTTLE, None, 1)
    proc, base = _start_sim(tmp_path, setup, "--speedup", "5", "--airborne", "--autopilot",
                            autopilot, scenario=RSC)
    try:
        out = fly(setup, LinkConfig(base_port=base, lockstep=False, wall_timeout_s=90.0,
                                    verbose=False, linger_s=0.0, time_cap_s=150.0))
    finally:
        _stop(proc)
    assert out["link"]["end"] == "time cap"
    assert out["refills"] >= 1
    assert all(v["battery_frac"] < 0.9 for v in out["vehicles"])


@pytest.mark.parametrize("method,autopilot", [("MSCIDC", "px4"), ("OMS-DFC", "ardupilot")])
def test_lockstep_with_the_resource_policy_equals_in_process(tmp_path, method, autopilot):
    """The resource policy (mission/planner/resources.py) over MAVLink: the readable planner with
    the policy, fed only what standard telemetry carries (tank and pack in BATTERY_STATUS, the
    docked state from modes and battery states), gives the in-process mission bit for bit: the
    same refills and swaps, and no vehicle lost to a failsafe (without the policy all four are,
    ``test_lockstep_without_policy_runs_dry_like_in_process``)."""
    scn = tmp_path / "resources_policy.toml"
    scn.write_text(RSC.read_text() + "\n[resource_policy]\nbattery_reserve_frac = 0.05\n"
                   "call_in_below_frac = 0.5\n")
    ref = run_mission(load_scenario(scn), method, None, 1, time_cap_s=CAP_S)
    assert ref.refills >= 2 and ref.swaps >= 4 and ref.lost_to_failsafe == 0
    out = _fly_sitl(tmp_path, method, 1, "--wait-mission-start", "--autopilot", autopilot,
                    scenario=scn, time_cap_s=CAP_S)
    _assert_resource_parity(out, ref)


def test_lockstep_resources_on_the_wind_driven_ellipse(tmp_path):
    """Both halves of issue 14 at once over MAVLink (resources and the wind's moving, rotating
    fire): the lockstep mission equals the in-process one."""
    import tomllib
    text = RSC.read_text()
    wind = tomllib.loads((RSC.parent / "wind_small.toml").read_text())
    extra = "\n[fire_model]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"')
                                         for k, v in wind["fire_model"].items())
    extra += f"\n[wind]\nschedule = {wind['wind']['schedule']!r}\n"
    scn = tmp_path / "resources_wind.toml"
    scn.write_text(text + extra)
    ref = run_mission(load_scenario(scn), SHUTTLE, None, 1, time_cap_s=400.0)
    assert ref.refills > 0
    out = _fly_sitl(tmp_path, SHUTTLE, 1, "--wait-mission-start", scenario=scn, time_cap_s=400.0)
    _assert_resource_parity(out, ref)
