"""The mission layer's stops and diagnostics (issue 19): set-up waits name only the vehicles that
did not answer; the planner never silences the setpoint stream (PX4 offboard at every speed-up);
every end of a mission (SIGINT, SIGTERM, a fatal error, the time cap) turns every sprayer off,
confirmed, before Hold, so a fire under the vehicles stops shrinking.

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from mission.link.mavlink import LinkConfig, LinkError                    # noqa: E402
from mission.link.mavlink.mission import MavlinkMission                   # noqa: E402
from mission.link.runner import MissionSetup                              # noqa: E402
from vehicle_sim.protocol import load_dialect                             # noqa: E402
from vehicle_sim.protocol.intake import Intake                            # noqa: E402
from vehicle_sim.scenario import load_scenario                            # noqa: E402
from sitl_helpers import start_sim, swarmfire_process, wait_line         # noqa: E402
from test_mission_sitl import SMALL, _start_sim, _stop                    # noqa: E402

ONE_FIRE = Path(__file__).parent / "data" / "one_fire.toml"


def test_connect_timeout_names_only_the_vehicles_that_did_not_answer():
    """3 vehicles expected, 2 up: the error names vehicle 2 (its sysid and port) alone."""
    scn = load_scenario(SMALL)
    sim = start_sim(scn, n=2)
    try:
        setup = MissionSetup.build(scn, "MSCIDC", [3], 1)
        m = MavlinkMission(setup, LinkConfig(base_port=sim.base_port, connect_timeout_s=3.0,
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
def test_planner_worker_keeps_the_link_alive_during_a_slow_step():
    """The real-time loop's keep-alive (a poll of the link, which re-sends the setpoints) runs
    while a step is computed: this step finishes only once it has run 5 times."""
    from mission.link.mavlink.planning import PlannerWorker
    import threading
    polled = threading.Event()
    calls = []

    class Slow:
        def step(self, obs):
            assert polled.wait(10.0), "the loop was blocked during the step"
            return ("commands", obs)

    def keep_alive():
        calls.append(1)
        if len(calls) >= 5:
            polled.set()
    w = PlannerWorker(Slow(), threaded=True)
    try:
        assert w.step("obs", keep_alive) == ("commands", "obs")
    finally:
        w.close()
    assert len(calls) >= 5


def test_warm_up_steps_a_copy_and_leaves_the_mission_planner_untouched():
    """The warm-up (the compiled planner's load paid before the OFFBOARD switch) steps a deep
    copy: the mission's planner then gives exactly the commands of a planner never warmed."""
    from mission.link.mavlink.planning import PlannerWorker
    from vehicle_sim.seam import Observation
    scn = load_scenario(SMALL)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    planner, p0, _ = setup.start()
    fresh, _, _ = setup.start()
    n, nf = p0.shape[0], scn.n_fires
    obs = Observation(t=0.0, p=p0.copy(), v=np.zeros_like(p0), T=np.zeros(n), dTdt=np.zeros(n),
                      P=np.zeros((n, nf)), fire_centre=np.full((nf, 2), np.nan),
                      fire_a=np.full(nf, np.nan), fire_b=np.full(nf, np.nan),
                      alive=np.ones(n, dtype=bool))
    w = PlannerWorker(planner, threaded=True)
    try:
        w.warm_up(obs)
        w.wait_warm(lambda: None)
        got = w.step(obs, lambda: None)
    finally:
        w.close()
    assert w.warm_s is not None and w.warm_error is None
    want = fresh.step(obs)
    assert np.array_equal(got.p_ref, want.p_ref) and np.array_equal(got.v_ff, want.v_ff)
    assert np.array_equal(got.spray, want.spray)


@pytest.mark.slow   # needs a machine that schedules the mission layer within 1/K wall s (50 ms at 20)
@pytest.mark.parametrize("speedup", [10, 20])
def test_px4_offboard_holds_at_speedup(tmp_path, speedup):
    """Airborne PX4 vehicles (in Hold at boot) switched to OFFBOARD and flown at speed-up 10 and
    20: no vehicle hits the offboard-loss failsafe (COM_OF_LOSS_T = 1 s of sim time, 100 / 50 ms
    of wall time), so none is taken back from Hold.  In the slow slice: on this 2-core machine
    at load average 12-14 the test process itself was once not scheduled for over 50 ms and a
    vehicle failed over at 20 (the mechanism is covered in the default suite by the two tests
    above, which cannot fail by chance).  Before the fix the first planner step (the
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


# -- stopped mid-quench: sprayers off, the fire stops shrinking ------------------------------------
def test_interrupted_mid_quench_the_world_fire_stops_shrinking():
    """In-process variant (fast): the simulator in this process at speed-up 10, the mission
    interrupted (KeyboardInterrupt, what SIGINT and SIGTERM raise in ``swarmfire mission``) at
    the planner tick where the world's fire is down to 80 % of its peak; afterwards the world's
    own fire area (the truth) never falls below its value when the mission returned."""
    scn = load_scenario(ONE_FIRE)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    from mission.cli.mission import start_positions
    sim = start_sim(scn, n=2, speedup=10.0, start_positions=np.array(start_positions(setup)))
    fires = sim.world.fires
    m = MavlinkMission(setup, LinkConfig(base_port=sim.base_port, wall_timeout_s=60.0,
                                         verbose=False))
    step = m.worker.step

    def step_then_interrupt(obs, keep_alive):
        out = step(obs, keep_alive)
        if fires.burning[0] and fires.area[0] < 0.8 * fires.peak_area[0]:
            raise KeyboardInterrupt
        return out
    m.worker.step = step_then_interrupt
    try:
        try:
            res = m.run()
        finally:
            m.close()
        t_stop, area_stop = sim.t, float(fires.area[0])
        areas = []
        deadline = time.monotonic() + 30.0
        while sim.t < t_stop + 15.0 and time.monotonic() < deadline:    # 15 sim s
            areas.append(float(fires.area[0]))
            time.sleep(0.02)
        burning = bool(fires.burning[0])
    finally:
        sim.stop()
    assert res["link"]["end"] == "interrupted", res["link"]["end"]
    assert res["link"]["safe_stop"]["confirmed"] == [0, 1]
    assert burning and sim.t >= t_stop + 15.0
    assert min(areas) >= area_stop - 1e-6 and areas[-1] > area_stop, (area_stop, areas[::10])


def _fire_area(msg) -> float:
    return math.pi * float(msg.semi_axis_east) * float(msg.semi_axis_north)


def _reports(sock, intake, out: list, wall_s: float) -> None:
    """Read the simulator's --gcs-out stream for ``wall_s``: (wall time, FIRE_REPORT, text)."""
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        try:
            data = sock.recv(65536)
        except (BlockingIOError, socket.timeout):
            continue
        for m in intake.parse(data):
            if m.get_type() == "FIRE_REPORT" and m.flags & 1:
                out.append((time.monotonic(), _fire_area(m), int(m.time_boot_ms)))
            elif m.get_type() == "STATUSTEXT" and "OUT" in str(m.text):
                out.append((time.monotonic(), None, str(m.text)))


def _stop_mid_quench(tmp_path, autopilot, sig):
    """one_fire.toml (vehicle 0 starts by the fire) at speed-up 10: ``swarmfire mission`` is sent
    ``sig`` once the fire has shrunk to 80 % of its largest reported area; then the fire is
    watched for 2 wall s (20 sim s, most of what the quench had left) after the mission exits."""
    scn = load_scenario(ONE_FIRE)
    setup = MissionSetup.build(scn, "MSCIDC", None, 1)
    d = load_dialect()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    intake = Intake(d)
    proc, base = _start_sim(tmp_path, setup, "--speedup", "10", "--autopilot", autopilot,
                            "--gcs-out", f"127.0.0.1:{sock.getsockname()[1]}", scenario=ONE_FIRE)
    out = tmp_path / "mission.json"
    seen: list = []
    try:
        mission = subprocess.Popen(
            [sys.executable, "-m", "mission.cli", "mission", "--scenario", str(ONE_FIRE),
             "--autopilot", autopilot, "--base-port", str(base), "--time-cap", "600",
             "--wall-timeout", "60", "--out", str(out), "--quiet"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and mission.poll() is None:
                _reports(sock, intake, seen, 0.1)
                areas = [a for _, a, _ in seen if a is not None]
                if areas and areas[-1] < 0.8 * max(areas):
                    break
            assert mission.poll() is None, mission.stdout.read()
            areas = [a for _, a, _ in seen if a is not None]
            assert areas and areas[-1] < 0.8 * max(areas), "the quench never started"
            at_signal = areas[-1]
            mission.send_signal(sig)
            text, _ = mission.communicate(timeout=30)
            exited = time.monotonic()
        finally:
            if mission.poll() is None:
                mission.kill()
                mission.wait(5)
        _reports(sock, intake, seen, 2.0)
    finally:
        _stop(proc)
        sock.close()
    after = [(a, t) for w, a, t in seen if w > exited]
    return mission.returncode, text, json.loads(out.read_text()), at_signal, after


def _assert_fire_stopped_shrinking(rc, text, res, at_signal, after):
    assert rc == 130, text
    stop = res["link"]["safe_stop"]
    assert res["link"]["end"] == "interrupted" and stop["confirmed"] == [0, 1], stop
    assert "sprayers off, confirmed by every vehicle" in text or res["link"]["safe_stop"]
    assert not [t for a, t in after if a is None], after        # no FIRE 0 OUT after the stop
    areas = [a for a, _ in after]
    assert len(areas) >= 5, after                                # still burning, still seen
    # without spray the front only grows (eq 2): never smaller than right after the stop
    assert min(areas) >= areas[0] - 1e-3 and areas[-1] >= areas[0], areas
    assert areas[0] > 0.2 * at_signal                           # stopped soon after the signal


@pytest.mark.slow            # ~25 s, mostly three interpreters starting: the in-process variant above
def test_sigint_mid_quench_turns_the_sprayers_off_px4(tmp_path):
    _assert_fire_stopped_shrinking(*_stop_mid_quench(tmp_path, "px4", signal.SIGINT))


@pytest.mark.slow
def test_sigterm_mid_quench_turns_the_sprayers_off_ardupilot(tmp_path):
    _assert_fire_stopped_shrinking(*_stop_mid_quench(tmp_path, "ardupilot", signal.SIGTERM))


# -- swarmfire sense stopping ------------------------------------------------------------------------
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_companion_stop_turns_every_sprayer_off_and_holds(autopilot):
    """The companion's stop: the world's sprayers and each autopilot's (ours, spraying as if the
    mission layer had turned them on) off, confirmed by COMMAND_ACK, then Hold (PX4 AUTO.LOITER,
    ArduCopter LOITER); nothing of the mission layer's side is needed."""
    from vehicle_sim.companion import Companion
    from vehicle_sim.protocol import CopterMode
    from vehicle_sim.sitl.vehicle import MODE_HOLD
    from mission.link.ports import free_udp_block
    scn = load_scenario(ONE_FIRE)
    sim = start_sim(scn, n=2, speedup=5.0, airborne=True, autopilot=autopilot,
                    fire_sensing=False)
    comp = None
    try:
        comp = Companion(scn, [f"udpout:127.0.0.1:{sim.base_port + k}" for k in range(2)],
                         base_port=free_udp_block(2)).start()
        deadline = time.monotonic() + 10.0
        while any(cv.autopilot is None for cv in comp.vehicles):   # heard each autopilot
            assert time.monotonic() < deadline, "no HEARTBEAT through the companion"
            time.sleep(0.05)
        for k, v in enumerate(sim.vehicles):
            v.spray_on = True
            comp.fw.set_spray(k, True)
        if autopilot == "ardupilot":            # in GUIDED, as the mission layer flies it
            for v in sim.vehicles:
                v.ap_mode = CopterMode.GUIDED
        comp.stop()
        report = comp.safe_stop()
        spraying = [v.spray_on for v in sim.vehicles]
        world = [bool(x) for x in comp.fw.spray]
        modes = [v.ap_mode if autopilot == "ardupilot" else v.mode for v in sim.vehicles]
    finally:
        if comp is not None:
            comp.close()
        sim.stop()
    assert report["confirmed"] == [0, 1], report
    assert report["hold_ack"] == {"0": 0, "1": 0}, report
    assert spraying == [False, False] and world == [False, False]
    hold = CopterMode.LOITER if autopilot == "ardupilot" else MODE_HOLD
    assert modes == [hold, hold], modes


@pytest.mark.slow            # ~40 s: three interpreters and the set-up
def test_sitl_interrupted_stops_the_mission_first_sprayers_off(tmp_path):
    """SIGINT to ``swarmfire sitl`` (the orchestrator alone, as a terminal's Ctrl-C now reaches
    it: the children run in sessions of their own): the mission child is stopped first and its
    safe stop is confirmed by every vehicle, the simulator still answering.

    Nothing here depends on the machine's speed: in lockstep the world waits for the mission
    layer, and the plug-in ``Hover`` (tests/plugin_planners.py) never puts the fire out, so the
    mission can end only by the signal (or, were the signal lost, by the bounded wall timeout,
    which fails the test by its end reason).  It once flew MSCIDC in real time at speed-up 5,
    where the fire was out about 5 wall s after the mission's start: a test process not
    scheduled for that long saw "every fire out" instead of "interrupted"."""
    out = tmp_path / "mission.json"
    tests = str(Path(__file__).resolve().parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (tests, os.environ.get("PYTHONPATH", "")) if p)}
    proc = swarmfire_process("sitl", "--scenario", str(ONE_FIRE), "--lockstep",
                             "--method", "plugin_planners:Hover", "--time-cap", "1000000",
                             "--mission-out", str(out), "--wall-timeout", "90", "--no-gcs",
                             env=env)
    try:
        wait_line(proc, "mission start at sim t", 90)
        proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert out.exists(), f"no mission result; swarmfire sitl said:\n{text[-4000:]}"
    res = json.loads(out.read_text())
    assert res["link"]["end"] == "interrupted", res["link"]["end"]
    assert res["link"]["safe_stop"]["confirmed"] == [0, 1], res["link"]["safe_stop"]
    assert proc.returncode == 130, text


def test_signals_stop_safely_every_signal_after_the_first_is_only_noted(capsys):
    """``swarmfire mission``'s signal handling (safe_stop.signals_stop_safely), from the set-up to
    the written result: the first SIGTERM interrupts (KeyboardInterrupt: the loop ends, its result
    kept); a later one, or one during a shielded block (a safe stop, the result's writing), is
    only noted; afterwards the handlers of before are back.  Own process, no timing: Python runs
    the handler at the next bytecode after ``os.kill`` returns."""
    from mission.link.mavlink.safe_stop import shielded, signals_stop_safely
    before = signal.getsignal(signal.SIGTERM)
    with signals_stop_safely():
        with shielded():                     # e.g. the result being written: not interrupted
            os.kill(os.getpid(), signal.SIGTERM)
            noted = "still here"
        assert noted == "still here"
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):            # bounded: the handler runs at the next bytecode
                pass
        os.kill(os.getpid(), signal.SIGINT)  # a second stop request: noted, the stop goes on
        os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is before
    assert capsys.readouterr().err.count("stopping: sprayers off and Hold first") == 3


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")   # the swallowed one
def test_a_stop_whose_keyboardinterrupt_was_swallowed_is_raised_by_the_loop():
    """A SIGTERM handled inside a ctypes callback (numba compiling through llvmlite's object-cache
    callback is one) raises its KeyboardInterrupt there, and Python swallows it ("Exception
    ignored on calling ctypes callback function"): the stop is recorded all the same, and the
    mission loop's ``raise_if_interrupted`` raises it at its next iteration.  CI once lost a
    SIGTERM so: the mission flew on and its orchestrator killed it, no result written."""
    import ctypes
    from mission.link.mavlink.safe_stop import raise_if_interrupted, signals_stop_safely
    with signals_stop_safely():
        raise_if_interrupted()                               # nothing asked yet: no-op
        ctypes.CFUNCTYPE(None)(lambda: os.kill(os.getpid(), signal.SIGTERM))()
        with pytest.raises(KeyboardInterrupt):
            raise_if_interrupted()
