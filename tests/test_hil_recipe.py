"""docs/hil.md's recipe, run as written on our own simulator, in both flavours: ``swarmfire sim``
as the vehicles, ``swarmfire gcs --vehicles N`` connecting to each vehicle's port (as a ground
station connects to an autopilot), ``swarmfire mission --autopilot F`` flying them in real time.
The mission must set up (arm, take off, OFFBOARD or GUIDED), fly the planner until the time cap,
and the ground station must see every vehicle and the mission layer's swarms."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mission.link.ports import free_udp_block
from sitl_helpers import sim_process, swarmfire_process, wait_line

# the suite shares two cores with other tests: MAVSDK's 3 x 0.5 wall s per command was once
# too short through the companion's hop under load; what these tests check is the recipe's
# outcome, not the retry budget (a user on a busy host raises it the same way)
BUSY_HOST = ["--command-retries", "10"]

SMALL = Path(__file__).parent / "data" / "small.toml"
N = 6
CAP_S = 120.0
WALL_S = 120.0




def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(2)                  # SIGINT: the summary is written on the way out
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


# Both flavours in the slow slice (CI runs it): ~20-40 s of three real-time processes each.  The
# default suite runs the same three programs as processes, the ground station agreeing with the
# mission (tests/test_mission_sitl.py::test_full_stack_three_processes_gcs_agrees), and the
# mission layer in real time on a simulator process (tests/test_mission_flavours.py)
@pytest.mark.slow
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_hil_recipe_on_our_simulator(tmp_path, autopilot):
    gport = free_udp_block(1)
    summary, out = tmp_path / "gcs.json", tmp_path / "mission.json"
    sim, base, _ = sim_process(N, "--scenario", str(SMALL), "--autopilot", autopilot, "--speedup", "10",
                               "--duration", str(WALL_S + 30), ready_wall_s=30.0)
    gcs = None
    try:
        gcs = swarmfire_process("gcs", "--scenario", str(SMALL), "--vehicles", str(N), "--base-port",
                         str(base), "--listen", f"127.0.0.1:{gport}", "--summary", str(summary),
                         "--quiet", "--duration", str(WALL_S + 20))
        wait_line(gcs, "listening on", 30.0)
        mission = subprocess.run(
            [sys.executable, "-m", "mission.cli", "mission", "--scenario", str(SMALL), "--autopilot",
             autopilot, "--base-port", str(base), "--gcs", f"127.0.0.1:{gport}", "--time-cap",
             str(CAP_S), "--wall-timeout", str(WALL_S), "--out", str(out), "--quiet", *BUSY_HOST],
            capture_output=True, text=True, timeout=WALL_S + 30)
        assert mission.returncode == 3, mission.stdout + mission.stderr     # ended at the cap
        res = json.loads(out.read_text())
        assert set(res["link"]["autopilots"].values()) == {autopilot}
        assert res["link"]["end"] == "time cap" and res["link"]["lost_vehicles"] == {}
        assert res["link"]["planner_ticks"] >= 0.5 * (CAP_S - res["link"]["mission_start_sim_s"])
    finally:
        if gcs is not None:
            _stop(gcs)
        _stop(sim)
    s = json.loads(summary.read_text())
    m = s["metrics"]
    assert m["vehicles"] == N and m["vehicles_connected"] == N
    assert m["swarms"] == 3                      # the mission layer's SF_SWARM reached the GCS
    assert all(r["autopilot"] == (3 if autopilot == "ardupilot" else 12) for r in s["fleet"])
    assert all(r["north_m"] is not None for r in s["fleet"])      # positions streamed to it
