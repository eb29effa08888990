"""``swarmfire sense``: our fire world as the sensor source beside autopilots that do not speak
our dialect (docs/hil.md, "The fire world").

* pieces: the URL parser and the TCP frame splitter; the fire world at reported positions
  (waits for every vehicle, steps on the vehicles' clock, byte-identical for the same reports);
* ``swarmfire sim --no-fire-sensing`` sends none of our dialect's sensing and refuses its
  stream requests, as a stock autopilot would;
* the mission layer takes a companion's (same sysid, component 191) sensor messages as the
  autopilot's own, and nothing else from it;
* the recipe as written, for px4 (UDP 14580 + i) and ardupilot (TCP 5760 + 10 i, as ArduPilot
  SITL serves it: ``sim --tcp-base-port``): ``sim --no-fire-sensing`` + ``sense`` + ``mission``: the fire of tests/data/one_fire.toml is detected and put out; and twice with
  the same seeds: the same outcome (the times are wall-clock driven: see test_recipe_twice).
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from mission.link.mavlink import LinkConfig                              # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                  # noqa: E402
from mission.link.ports import free_udp_block                            # noqa: E402
from mission.link.runner import MissionSetup                             # noqa: E402
from vehicle_sim.companion import FireWorld, Report                      # noqa: E402
from vehicle_sim.companion.links import parse_url                         # noqa: E402
from vehicle_sim.protocol.stream import chunks, split_frames             # noqa: E402
from vehicle_sim.protocol import MSG_FIRE_REPORT, MSG_THERMAL_READING, load_dialect  # noqa: E402
from vehicle_sim.scenario import load_scenario                           # noqa: E402
from sitl_helpers import swarmfire_process, wait_line                  # noqa: E402

# the suite shares two cores with other tests: MAVSDK's 3 x 0.5 wall s per command was once
# too short through the companion's hop under load; what these tests check is the recipe's
# outcome, not the retry budget (a user on a busy host raises it the same way)
BUSY_HOST = ["--command-retries", "10"]

DATA = Path(__file__).parent / "data"
ONE_FIRE = DATA / "one_fire.toml"
SMALL = DATA / "small.toml"
CAP_S = 3000.0    # sim s, absolute: the set-up (four interpreters starting on a loaded machine) eats into it
WALL_S = 60.0


# -- pieces ---------------------------------------------------------------------------------
def test_parse_url_names_what_is_wrong():
    assert parse_url("udpout:127.0.0.1:14580") == ("udpout", "127.0.0.1", 14580)
    assert parse_url("tcp:localhost:5760") == ("tcp", "localhost", 5760)
    for bad, word in (("udp:1.2.3.4:5", "expected"), ("tcp:h:x", "not a number"),
                      ("udpin:h:70000", "1..65535"), ("tcp:h", "expected")):
        with pytest.raises(ValueError, match=word):
            parse_url(bad)


def _frames(n):
    d = load_dialect()
    out = []

    class Sink:
        def write(self, b):
            out.append(bytes(b))
    mav = d.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    for k in range(n):
        mav.heartbeat_send(2, 12, 1, k, 4)
        mav.statustext_send(6, b"x" * (k + 1))
    return out


def test_split_frames_cuts_a_stream_into_whole_frames():
    frames = _frames(3)
    stream = bytearray(b"\x00garbage" + b"".join(frames))
    for cut in range(1, len(stream)):
        head, tail = stream[:cut], stream[cut:]
        buf = bytearray(head)
        got = split_frames(buf)                 # the whole frames so far, the rest kept
        buf += tail
        got += split_frames(buf)
        assert got == frames and not buf, cut
    pieces = chunks(frames, 60)
    assert b"".join(pieces) == b"".join(frames) and all(len(p) <= 60 or p in frames for p in pieces)


def _world(n=2, seed=3):
    return FireWorld(load_scenario(SMALL), n, seed)


def _feed(fw, k, t_ms, p, v=(0.0, 0.0)):
    fw.report(k, Report(int(t_ms), tuple(p), tuple(v)))


def test_fire_world_starts_when_every_vehicle_reported_and_follows_their_clock():
    fw = _world()
    live = np.array([True, True])
    _feed(fw, 0, 5000, (600.0, 1400.0))
    assert not fw.try_start()               # vehicle 1 never reported
    _feed(fw, 1, 5100, (0.0, 0.0))
    assert fw.try_start() and fw.t0_ms == 5000 and fw.t == 0.0
    steps = 0
    while fw.due(live):
        fw.step(live)
        steps += 1
    # vehicle 0's latest report is at 5000 ms: one step (starting at 5000) and no further
    assert steps == 1 and fw.time_boot_ms() == 5100
    _feed(fw, 0, 6000, (600.0, 1400.0))
    while fw.due(live):
        fw.step(live)
    assert fw.time_boot_ms() == 5200        # vehicle 1 (5100 ms) holds the clock back ...
    while fw.due(np.array([True, False])):  # ... unless it is no longer live
        fw.step(np.array([True, False]))
    assert fw.time_boot_ms() == 6100
    assert fw.obs.P[0, 0] > fw.physics.gamma     # vehicle 0 is over fire 0: detected (eq 8)
    assert fw.obs.P[1].max() == 0.0              # not live: senses nothing


def _flight(fw, spray_from_step=30):
    """A scripted flight: vehicle 0 over fire 1's front, moving east, spraying from a step on."""
    live = np.array([True, True])
    out = []
    for k in range(80):
        t = 1000 + 100 * k
        _feed(fw, 0, t, (1470.0 + 0.5 * k, 500.0), (5.0, 0.0))
        _feed(fw, 1, t, (100.0, 100.0))
        fw.try_start()
        fw.set_spray(0, k >= spray_from_step)
        while fw.due(live):
            o = fw.step(live)
            f = fw.world.fires
            out.append(np.concatenate([o.T, o.dTdt, o.P.ravel(), f.a, f.b, [np.pi * f.a[1] * f.b[1]]]))
    return np.array(out)


def test_fire_world_is_byte_identical_for_the_same_reports_and_seed():
    a, b = _flight(_world(seed=3)), _flight(_world(seed=3))
    assert a.shape[0] == 80 and a.tobytes() == b.tobytes()
    c = _flight(_world(seed=4))
    assert c.tobytes() != a.tobytes()           # the seed's noise stream is in it
    dry = _flight(_world(seed=3), spray_from_step=10_000)
    assert a[-1, -1] < dry[-1, -1]              # spraying quenches fire 1 (its area, last column)


# -- the simulator without fire sensing -----------------------------------------------------------
def test_sim_without_fire_sensing_sends_no_dialect_sensing():
    from vehicle_sim.sitl import Sim
    scn = load_scenario(SMALL)
    d = load_dialect()
    base = free_udp_block(1)
    centre = [float(c) for c in scn.fire_centres[0]]
    with Sim(scn, 1, speedup=10, base_port=base, start_positions=np.array([centre]),
             airborne=True, fire_sensing=False):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(0.2)
        out = []

        class Sink:
            def write(self, b):
                out.append(bytes(b))
        mav = d.MAVLink(Sink(), srcSystem=200, srcComponent=190)
        mav.heartbeat_send(6, 8, 0, 0, 4)
        for mid in (MSG_FIRE_REPORT, MSG_THERMAL_READING):
            mav.command_long_send(1, 1, 511, 0, mid, 1e5, 0, 0, 0, 0, 0)
            mav.command_long_send(1, 1, 512, 0, mid, 0, 0, 0, 0, 0, 0)
        for b in out:
            s.sendto(b, ("127.0.0.1", base))
        parser = d.MAVLink(None)
        parser.robust_parsing = True
        names, acks, texts = set(), [], []
        deadline = time.monotonic() + 3.0          # 30 sim s above a fire
        while time.monotonic() < deadline:
            try:
                data = s.recv(65536)
            except socket.timeout:
                continue
            for m in parser.parse_buffer(data) or []:
                names.add(m.get_type())
                if m.get_type() == "COMMAND_ACK":
                    acks.append((m.command, m.result))
                if m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
        s.close()
    assert "LOCAL_POSITION_NED" in names and "HEARTBEAT" in names
    assert not names & {"THERMAL_READING", "FIRE_REPORT", "FIRE_OUT"}, names
    assert sorted(acks) == sorted([(511, 4), (512, 4)] * 2)         # FAILED (PX4 flavour)
    assert not [t for t in texts if t.startswith("FIRE")]


# -- the mission layer takes a companion's sensor messages ----------------------------------------
def _send(dialect, sysid, compid, port, build):
    out = []

    class Sink:
        def write(self, b):
            out.append(bytes(b))
    mav = dialect.MAVLink(Sink(), srcSystem=sysid, srcComponent=compid)
    build(mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for b in out:
            s.sendto(b, ("127.0.0.1", port))


def _poll_until(m, cond, wall_s=5.0):
    deadline = time.monotonic() + wall_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        m.fleet.poll(0.02)


def test_mission_layer_takes_a_companions_sensing_as_the_autopilots():
    setup = MissionSetup.build(load_scenario(SMALL), "MSCIDC", None, 1)
    m = MavlinkMission(setup, LinkConfig(verbose=False))
    d = load_dialect()
    try:
        m.dialect_sensors.discard(1)               # vehicle 1's autopilot refused our dialect
        link = m.fleet.links[1]
        port = link.sock.getsockname()[1]
        _send(d, link.sysid, 191, port, lambda mav: (
            mav.heartbeat_send(18, 8, 0, 0, 4),
            mav.thermal_reading_send(2000, 0, 350.0, 50.0, 1.5, 0.97, 0),
            mav.fire_report_send(2000, 0, 0, 1, 0.97, 1400.0, 600.0, 0, 0, 60.0, 40.0, 0.0, 10.0),
            mav.statustext_send(5, b"FIRE 1 OUT 12.300s peak 2827.4m2")))
        _send(d, 77, 191, port, lambda mav: mav.thermal_reading_send(2000, 0, 999.0, 699.0, 0, 0, 255))
        _poll_until(m, lambda: link.companion == 191 and link.thermal is not None and
                    link.fires and link.texts)
        assert link.last_heartbeat_wall is None and link.autopilot is None   # not the autopilot
        assert link.time_ms == 0                   # nor the vehicle's clock
        link.time_ms = 2000
        obs = m.observe()
        assert obs.T[1] == np.float32(50.0) and obs.dTdt[1] == np.float32(1.5)   # not sysid 77's
        assert obs.P[1, 0] == np.float32(0.97) and obs.fire_centre[0, 0] == 600.0
        assert m.m.out_time[1] == pytest.approx(12.3)                             # the FIRE OUT text
    finally:
        m.close()


# -- the recipe, as written in docs/hil.md ------------------------------------------------------


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.stdout.read() if proc.stdout else ""


def _recipe(tmp_path, autopilot, seed=1, companion=True):
    """The three commands of docs/hil.md's companion recipe, with free ports."""
    p0 = tmp_path / f"p0_{seed}.json"
    subprocess.run([sys.executable, "-m", "mission.cli", "mission", "--scenario", str(ONE_FIRE),
                    "--seed", str(seed), "--write-start-positions", str(p0)], check=True,
                   capture_output=True, timeout=60)
    ap, cp = free_udp_block(2), free_udp_block(2)
    # ArduCopter as ArduPilot SITL serves it: TCP base + 10 i, which the companion reads itself
    tcp = ["--tcp-base-port", str(ap - 1000)] if autopilot == "ardupilot" else []
    master = ["--autopilot-scheme", "tcp", "--autopilot-base-port", str(ap - 1000),
              "--autopilot-stride", "10"] if tcp else ["--autopilot-base-port", str(ap)]
    out, summary = tmp_path / f"m_{autopilot}_{seed}.json", tmp_path / f"s_{autopilot}_{seed}.json"
    sim = swarmfire_process("sim", "--scenario", str(ONE_FIRE), "--vehicles", "2", "--autopilot", autopilot,
                     "--speedup", "10", "--base-port", str(ap), "--start-positions", str(p0),
                     "--no-fire-sensing", "--duration", str(WALL_S + 30), *tcp)
    sense = None
    try:
        wait_line(sim, "Ctrl-C to stop.", 30.0)
        if companion:
            sense = swarmfire_process("sense", "--scenario", str(ONE_FIRE), "--seed", str(seed),
                               "--vehicles", "2", *master, "--base-port",
                               str(cp), "--summary", str(summary), "--duration", str(WALL_S + 20))
            wait_line(sense, "Ctrl-C to stop.", 30.0)
        mission = subprocess.run(
            [sys.executable, "-m", "mission.cli", "mission", "--scenario", str(ONE_FIRE), "--seed",
             str(seed), "--autopilot", autopilot, "--base-port", str(cp if companion else ap),
             "--time-cap", str(CAP_S if companion else 30.0), "--wall-timeout", str(WALL_S),
             "--out", str(out), "--quiet", *BUSY_HOST],
            capture_output=True, text=True, timeout=WALL_S + 30)
    finally:
        if sense is not None:
            _stop(sense)
        _stop(sim)
    assert out.exists(), mission.stdout + mission.stderr
    res = json.loads(out.read_text())
    return mission, res, (json.loads(summary.read_text()) if companion else None)


# Both flavours in the slow slice (CI runs it: ~30 s of three real-time processes each): the
# default suite flies the same recipe in one process, PX4's sim without fire sensing, the
# companion and the mission layer, until the fire is detected and out
# (tests/test_hil_companion_gcs.py::test_recipe_in_process_gcs_fuses_the_companion)
@pytest.mark.slow
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_recipe_the_companion_makes_a_mission_detect_and_put_out_the_fire(tmp_path, autopilot):
    mission, res, counts = _recipe(tmp_path, autopilot)
    link = res["link"]
    assert mission.returncode == 0, mission.stdout + mission.stderr   # completed
    assert set(link["autopilots"].values()) == {autopilot} and link["lost_vehicles"] == {}
    assert set(link["sensors"].values()) == {"companion"}, link["sensors"]
    assert res["completed"] and res["fires"][0]["detection_time_s"] is not None
    assert res["fires"][0]["extinction_time_s"] > res["fires"][0]["detection_time_s"]
    assert counts["fires_out"] == [0] and counts["spray_commands"] >= 1
    assert counts["forwarded_up"] > 0 and counts["forwarded_down"] > 0


@pytest.mark.slow            # ~20 s of three real-time processes: CI's slow slice
def test_recipe_without_the_companion_flies_on_standard_messages(tmp_path):
    """The same vehicles without the companion: the mission layer finds no fire sensing
    (REQUEST_MESSAGE THERMAL_READING refused), flies on standard messages and never detects,
    though vehicle 0 starts right at the fire."""
    mission, res, _ = _recipe(tmp_path, "px4", companion=False)
    assert mission.returncode == 3, mission.stdout + mission.stderr   # the time cap
    assert set(res["link"]["sensors"].values()) == {"standard"}
    assert res["fires"][0]["detection_time_s"] is None


@pytest.mark.slow            # ~35 s: CI's slow slice (make test-slow)
def test_recipe_twice_with_the_same_seeds(tmp_path):
    """Deterministic: the companion's world for the same reports (above, byte for byte) and the
    outcome.  Not deterministic: the times.  In speed-up mode the set-up's length in sim time,
    hence the vehicles' trajectories and the reports, follow the wall clock."""
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    a = _recipe(tmp_path / "a", "px4")[1]
    b = _recipe(tmp_path / "b", "px4")[1]
    for r in (a, b):
        assert r["completed"] and r["fires"][0]["detection_time_s"] is not None
    assert [f["detection_time_s"] is not None for f in a["fires"]] == \
        [f["detection_time_s"] is not None for f in b["fires"]]
