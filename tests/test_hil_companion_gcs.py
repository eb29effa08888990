"""docs/hil.md's companion recipe as the ground station sees it (issue 19): our simulator as the
real autopilots (``sim --no-fire-sensing --gcs-out G``: no fire sensing, the autopilots' own
telemetry to the GCS), the ground station on G (``gcs --listen G``), the sensing companion on the
mission layer's link with a copy of its messages to G (``sense ... --gcs-out G``), the mission
layer announcing to G (``mission ... --gcs G``).  The GCS must fuse the companion's (component
191) FIRE_REPORTs, see the fire detected and out, and its summary must complete with the mission
layer's detection time.

* ``test_recipe_in_process_...``: the same four parts in this process (fast, default suite);
* ``test_recipe_as_docs_hil_starts_it``: the four processes as docs/hil.md starts them, both
  flavours (slow slice).

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from gcs.station import GroundStation                                     # noqa: E402
from mission.cli.mission import start_positions                           # noqa: E402
from mission.link.mavlink import LinkConfig                               # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                   # noqa: E402
from mission.link.ports import free_udp_block                             # noqa: E402
from mission.link.runner import MissionSetup                              # noqa: E402
from vehicle_sim.companion import Companion                               # noqa: E402
from vehicle_sim.scenario import load_scenario                            # noqa: E402
from sitl_helpers import sim_process, start_sim, swarmfire_process, wait_line  # noqa: E402

# the suite shares two cores with other tests: MAVSDK's 3 x 0.5 wall s per command was once
# too short through the companion's hop under load; what these tests check is the recipe's
# outcome, not the retry budget (a user on a busy host raises it the same way)
BUSY_HOST = ["--command-retries", "10"]

ONE_FIRE = Path(__file__).parent / "data" / "one_fire.toml"
WALL_S = 90.0


def _assert_gcs_agrees(summary: dict, res: dict) -> None:
    assert res["completed"], res["link"]["end"]
    assert set(res["link"]["sensors"].values()) == {"companion"}, res["link"]["sensors"]
    m = summary["metrics"]
    assert m["fires_detected"] == 1 and m["completed"] is True, m
    assert summary["completed"] is True
    assert m["detection_time_s"] == pytest.approx(res["detection_time_s"], abs=1e-3), \
        (m["detection_time_s"], res["detection_time_s"])
    fire = summary["fires"][0]
    assert fire["out"] and fire["reporters"] >= 1
    # the GCS's out time (its last report) is within a report period of the world's
    assert res["mission_time_s"] - 1.01 <= m["mission_time_s"] <= res["mission_time_s"] + 1e-3


@pytest.mark.parametrize("autopilot", ["px4"])
def test_recipe_in_process_gcs_fuses_the_companion(autopilot):
    scn = load_scenario(ONE_FIRE)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    gs = GroundStation(("127.0.0.1", 0), scenario=scn)
    sim = start_sim(scn, n=2, speedup=5.0, autopilot=autopilot, fire_sensing=False, airborne=True,
                    gcs_out=gs.address, start_positions=np.array(start_positions(setup)))
    cbase = free_udp_block(2)
    comp = Companion(scn, [f"udpout:127.0.0.1:{sim.base_port + k}" for k in range(2)],
                     base_port=cbase, gcs_out=gs.address).start()
    stop = threading.Event()

    def gcs_loop():
        while not stop.is_set():
            gs.poll(0.05)
    t = threading.Thread(target=gcs_loop, daemon=True)
    t.start()
    m = MavlinkMission(setup, LinkConfig(base_port=cbase, gcs=gs.address, time_cap_s=5000.0,
                                         wall_timeout_s=WALL_S, verbose=False))
    try:
        res = m.run()
    finally:
        m.close()
        time.sleep(0.3)                     # the last reports reach the GCS
        stop.set()
        t.join(5.0)
        comp.close()
        sim.stop()
    summary = gs.summary()
    gs.close()
    _assert_gcs_agrees(summary, res)


# -- the four processes, as docs/hil.md starts them ---------------------------------------------


def _stop(proc) -> str:
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.stdout.read() if proc.stdout else ""


def run_recipe(tmp_path, autopilot, seed=1, speedup=5):
    """sim, gcs, sense, mission with free ports; (mission run, its result, the GCS summary,
    each process's output).  Speed-up 5, not 10: on a loaded 2-core machine the companion's
    world could not keep 100 steps a wall second and fell behind the vehicles."""
    p0 = tmp_path / "p0.json"
    subprocess.run([sys.executable, "-m", "mission.cli", "mission", "--scenario", str(ONE_FIRE),
                    "--seed", str(seed), "--write-start-positions", str(p0)], check=True,
                   capture_output=True, timeout=60)
    cp, gport = free_udp_block(2), free_udp_block(1)
    ardupilot = autopilot == "ardupilot"
    gcs_at = f"127.0.0.1:{gport}"
    summary, out = tmp_path / "gcs.json", tmp_path / "mission.json"
    logs = {}
    sim, ap, logs["sim"] = sim_process(
        2, "--scenario", str(ONE_FIRE), "--autopilot", autopilot, "--speedup", str(speedup),
        "--start-positions", str(p0), "--no-fire-sensing", "--gcs-out", gcs_at, "--duration",
        str(WALL_S + 30), more=lambda ap: ["--tcp-base-port", str(ap - 1000)] if ardupilot else [])
    master = ["--autopilot-scheme", "tcp", "--autopilot-base-port", str(ap - 1000),
              "--autopilot-stride", "10"] if ardupilot else ["--autopilot-base-port", str(ap)]
    gcs = sense = None
    try:
        gcs = swarmfire_process("gcs", "--scenario", str(ONE_FIRE), "--listen", gcs_at, "--summary",
                         str(summary), "--every", "5", "--duration", str(WALL_S + 20))
        logs["gcs"] = wait_line(gcs, "listening on", 60.0)
        sense = swarmfire_process("sense", "--scenario", str(ONE_FIRE), "--seed", str(seed), "--vehicles",
                           "2", *master, "--base-port", str(cp), "--gcs-out", gcs_at,
                           "--duration", str(WALL_S + 20))
        logs["sense"] = wait_line(sense, "Ctrl-C to stop.", 60.0)
        mission = subprocess.run(
            [sys.executable, "-m", "mission.cli", "mission", "--scenario", str(ONE_FIRE), "--seed",
             str(seed), "--autopilot", autopilot, "--base-port", str(cp), "--gcs", gcs_at,
             "--time-cap", "5000", "--wall-timeout", str(WALL_S), "--out", str(out), *BUSY_HOST],
            capture_output=True, text=True, timeout=WALL_S + 30)
        time.sleep(0.5)
    finally:
        for name, p in (("sense", sense), ("gcs", gcs), ("sim", sim)):
            if p is not None:
                logs[name] = logs.get(name, "") + _stop(p)
    logs["mission"] = mission.stdout + mission.stderr
    assert out.exists(), logs["mission"]
    return mission, json.loads(out.read_text()), json.loads(summary.read_text()), logs


@pytest.mark.slow            # ~30 s per flavour: four interpreters and the flight
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_recipe_as_docs_hil_starts_it(tmp_path, autopilot):
    mission, res, summary, logs = run_recipe(tmp_path, autopilot)
    assert mission.returncode == 0, logs["mission"]
    _assert_gcs_agrees(summary, res)
    assert summary["gcs"]["bad"] == 0, summary["gcs"]
    assert all(r["lost"] == 0 for r in summary["fleet"]), summary["fleet"]
