"""The mission layer over MAVLink against the SITL, over UDP loopback.

* lockstep parity: sim (subprocess) + mission layer (this process) give exactly the in-process
  ``run_mission`` metrics of the same seed;
* the full stack: ``swarmfire sitl`` (three processes) flies the small scenario to completion,
  and the GCS summary agrees with the mission layer's (= the world's) metrics;
* a vehicle that stops answering mid-mission is declared lost and the mission still completes.

Every wait is bounded in wall time (``LinkConfig.wall_timeout_s``, the simulator's ``--duration``,
subprocess timeouts); ports are picked free at run time.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mission.cli.mission import start_positions
from mission.link.mavlink import LinkConfig, fly
from mission.link.runner import MissionSetup, run_mission
from sitl_helpers import sim_process
from vehicle_sim.scenario import load_scenario

SMALL = Path(__file__).parent / "data" / "small.toml"
WALL_S = 60.0


def _start_sim(tmp_path, setup, *extra, scenario=SMALL, positions=None):
    n = sum(setup.swarm_sizes)
    p0 = tmp_path / "p0.json"
    p0.write_text(json.dumps(start_positions(setup) if positions is None else positions))
    proc, base, _ = sim_process(n, "--scenario", str(scenario), "--seed", str(setup.seed),
                                "--start-positions", str(p0), "--duration", str(WALL_S + 30), *extra,
                                ready_wall_s=30)
    return proc, base


def _stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    if proc.stdout is not None:         # the pipe _start_sim read the ready line from
        proc.stdout.close()


def _fly_sitl(tmp_path, method, seed, *sim_extra, scenario=SMALL, **cfg):
    scn = load_scenario(scenario)
    setup = MissionSetup.build(scn, method, None, seed)
    proc, base = _start_sim(tmp_path, setup, "--lockstep", *sim_extra, scenario=scenario)
    try:
        return fly(setup, LinkConfig(base_port=base, lockstep=True, wall_timeout_s=WALL_S,
                                     verbose=False, **{"linger_s": 0.0, **cfg}))
    finally:
        _stop(proc)


def _assert_parity(res, ref):
    assert res["link"]["end"] == "every fire out"
    assert res["completed"] is ref.completed is True
    assert res["detection_time_s"] == ref.detection_time_s
    assert res["mission_time_s"] == ref.mission_time_s
    assert res["fer"] == ref.fer
    assert res["sim_time_s"] == ref.sim_time_s
    # MSCIDC's repulsions begun, flown to their waypoints and swarm-seconds repelled (issue 22),
    # counted at the mission's end also when the link lingers after it
    for key in ("repulsions", "repulsion_legs", "repulsion_time_s"):
        assert res.get(key) == getattr(ref, key, None), key
    for f, g in zip(res["fires"], ref.fires):
        assert f["detection_time_s"] == g.detection_time_s
        assert f["extinction_time_s"] == g.extinction_time_s
        assert f["burnt_area_m2"] == g.burnt_area_m2


# seed 1 of MSCIDC in the slow slice: the default suite flies the same ground start on seed 3
# here, and MSCIDC seed 1 over MAVLink on ArduPilot, on the second reading and with a lost vehicle
@pytest.mark.parametrize("method,seed", [pytest.param("MSCIDC", 1, marks=pytest.mark.slow),
                                         ("MSCIDC", 3), ("Levy-DFC", 2)])
def test_lockstep_parity_with_the_in_process_run(tmp_path, method, seed):
    """Ground start, arm, takeoff, offboard, MISSION_START: same metrics as run_mission."""
    ref = run_mission(load_scenario(SMALL), method, None, seed)
    res = _fly_sitl(tmp_path, method, seed, "--wait-mission-start")
    assert res["link"]["mission_start_sim_s"] == 0.0
    _assert_parity(res, ref)


def _second_reading(tmp_path) -> Path:
    """small.toml with issue 12's second-reading flags (paper.toml's), as a file for the sim."""
    text = SMALL.read_text()
    for old, new in (('model = "coupled"', 'model = "paper"'),
                     ("k_phi_rad = 6.283185307179586", "k_phi_rad = 3.141592653589793"),
                     ('brownian_leg = "signed"', 'brownian_leg = "abs"'),
                     ('member_waypoints = "swarm"', 'member_waypoints = "leader"')):
        assert text.count(old) == 1
        text = text.replace(old, new)
    path = tmp_path / "small_second_reading.toml"
    path.write_text(text)
    return path


def test_lockstep_parity_on_the_second_reading(tmp_path):
    """The paper quench model runs in the simulator process too, "leader" waypoints in the
    mission layer: the lockstep SITL mission equals the in-process one."""
    scn = _second_reading(tmp_path)
    ref = run_mission(load_scenario(scn), "MSCIDC", None, 1)
    assert ref.fer != run_mission(load_scenario(SMALL), "MSCIDC", None, 1).fer   # a new mission
    _assert_parity(_fly_sitl(tmp_path, "MSCIDC", 1, "--wait-mission-start", scenario=scn), ref)


@pytest.mark.slow
@pytest.mark.parametrize("method,seed", [("MSCIDC", 2), ("Levy-DFC", 1), ("Levy-DFC", 3),
                                         ("OMS-DFC", 1), ("Uniform-DFC", 2), ("Normal-DFC", 3)])
def test_lockstep_parity_more_seeds_and_baselines(tmp_path, method, seed):
    ref = run_mission(load_scenario(SMALL), method, None, seed)
    _assert_parity(_fly_sitl(tmp_path, method, seed, "--wait-mission-start"), ref)


def test_lockstep_parity_with_the_airborne_shortcut(tmp_path):
    """--airborne (vehicles hover at altitude from boot, no takeoff) gives the same mission."""
    ref = run_mission(load_scenario(SMALL), "Levy-DFC", None, 2)
    _assert_parity(_fly_sitl(tmp_path, "Levy-DFC", 2, "--airborne"), ref)


MIXED = "ardupilot,px4,px4,ardupilot,ardupilot,px4"


@pytest.mark.parametrize("method,seed,autopilot", [("MSCIDC", 1, "ardupilot"), ("MSCIDC", 3, MIXED)])
def test_lockstep_parity_on_ardupilot_and_a_mixed_fleet(tmp_path, method, seed, autopilot):
    """ArduCopter-flavoured vehicles flown in GUIDED (GUIDED, arm, NAV_TAKEOFF above home, wait for
    the altitude), alone or beside PX4 ones in OFFBOARD: the same metrics as run_mission."""
    ref = run_mission(load_scenario(SMALL), method, None, seed)
    res = _fly_sitl(tmp_path, method, seed, "--wait-mission-start", "--autopilot", autopilot)
    names = autopilot.split(",") * (6 if "," not in autopilot else 1)
    assert res["link"]["autopilots"] == {str(k): a for k, a in enumerate(names[:6])}
    assert res["link"]["mission_start_sim_s"] == 0.0
    _assert_parity(res, ref)


def test_lockstep_parity_ardupilot_airborne(tmp_path):
    """ArduCopter vehicles hovering in LOITER from boot are switched to GUIDED (no takeoff)."""
    ref = run_mission(load_scenario(SMALL), "Levy-DFC", None, 2)
    _assert_parity(_fly_sitl(tmp_path, "Levy-DFC", 2, "--airborne", "--autopilot", "ardupilot"), ref)


@pytest.mark.slow
@pytest.mark.parametrize("method,seed", [("MSCIDC", 2), ("Levy-DFC", 3), ("OMS-DFC", 1)])
def test_lockstep_parity_ardupilot_more_seeds(tmp_path, method, seed):
    ref = run_mission(load_scenario(SMALL), method, None, seed)
    _assert_parity(_fly_sitl(tmp_path, method, seed, "--wait-mission-start", "--autopilot",
                             "ardupilot"), ref)


def test_expected_autopilot_is_checked_against_the_heartbeat(tmp_path):
    """``--autopilot px4`` against ArduPilot vehicles: a clear link error, nothing flown."""
    res = None
    with pytest.raises(Exception, match="does not match the vehicles' HEARTBEAT"):
        res = _fly_sitl(tmp_path, "MSCIDC", 1, "--wait-mission-start", "--autopilot", "ardupilot",
                        autopilots=("px4",) * 6)
    assert res is None


def test_a_vehicle_that_stops_answering_is_lost_and_the_mission_completes(tmp_path):
    t0 = time.monotonic()
    res = _fly_sitl(tmp_path, "MSCIDC", 1, "--wait-mission-start", "--fail", "0@100",
                    heartbeat_timeout_s=1.5)
    assert list(res["link"]["lost_vehicles"]) == ["0"]
    assert 99.0 <= res["link"]["lost_vehicles"]["0"] <= 102.0   # sim time when declared lost
    assert res["completed"] and res["link"]["end"] == "every fire out"
    assert time.monotonic() - t0 < WALL_S


def test_full_stack_three_processes_gcs_agrees(tmp_path):
    summary, tlog, out = tmp_path / "summary.json", tmp_path / "flight.tlog", tmp_path / "mission.json"
    cmd = [sys.executable, "-m", "mission.cli", "sitl", "--scenario", str(SMALL), "--seed", "3",
           "--summary", str(summary), "--tlog", str(tlog), "--mission-out", str(out),
           "--wall-timeout", str(WALL_S), "--quiet"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=WALL_S + 60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "sim      vehicles on udp 127.0.0.1:" in run.stdout
    res = json.loads(out.read_text())
    ref = run_mission(load_scenario(SMALL), "MSCIDC", None, 3)
    _assert_parity(res, ref)
    try:
        import gcs.cli  # noqa: F401
    except ModuleNotFoundError:
        pytest.skip("gcs package not installed: mission side checked only")
    s = json.loads(summary.read_text())
    m = s["metrics"]
    assert m["completed"] is True and m["vehicles"] == 6 and m["fires_detected"] == 2
    assert m["detection_time_s"] == pytest.approx(res["detection_time_s"], abs=1e-3)
    # the GCS sees a fire out from MAVLink alone: at its last report, within one report period
    assert res["mission_time_s"] - 1.01 <= m["mission_time_s"] <= res["mission_time_s"] + 1e-3
    assert m["fer"] == pytest.approx(res["fer"], rel=0.02)
    assert m["swarms"] == 3                        # from the mission layer's SF_SWARM
    assert tlog.stat().st_size > 0


def _hold(n):
    """n UDP sockets bound on a free block, as another process would hold them: (base, sockets)."""
    import socket
    from mission.link.ports import free_udp_block
    base = free_udp_block(n)
    socks = []
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base + i))
        socks.append(s)
    return base, socks


def test_sitl_starts_on_new_ports_when_another_process_took_one(tmp_path, monkeypatch, capsys):
    """The block ``swarmfire sitl`` picked free is bound by somebody else before its simulator
    child binds it (the first draw here is a held block): it says so and starts on new ports;
    a --base-port the user gave and another process holds is an error that names it, not tried
    again."""
    import mission.cli.sitl as sitl
    from mission.cli import main
    held, socks = _hold(6)
    draws = []

    def first_held(n, *a, **kw):
        draws.append(n)
        return held if len(draws) == 1 else free_udp_block_real(n, *a, **kw)
    free_udp_block_real = sitl.free_udp_block
    monkeypatch.setattr(sitl, "free_udp_block", first_held)
    out = tmp_path / "m.json"
    try:
        rc = main(["sitl", "--scenario", str(SMALL), "--seed", "1", "--no-gcs", "--quiet",
                   "--time-cap", "30", "--mission-out", str(out), "--wall-timeout", str(WALL_S)])
        err = capsys.readouterr().err
        assert rc == 3, err                                   # flown to the cap
        assert f"udp {held}..{held + 5}: " in err and "new ports" in err
        assert json.loads(out.read_text())["link"]["end"] == "time cap"
        rc = main(["sitl", "--scenario", str(SMALL), "--no-gcs", "--quiet", "--base-port", str(held)])
        err = capsys.readouterr().err
        assert rc == 1 and err.count("cannot open the vehicles' UDP ports") == 1, err
        assert "new ports" not in err
    finally:
        for s in socks:
            s.close()
