"""Faults: the link fault injector, lost vehicles, restarted processes, clean shutdown on signals.

Default suite: the proxy's statistics and seeding, the GCS's lost-link latency, two vehicles of
six killed mid-mission (lockstep, full stack), and SIGTERM/SIGINT on every process.  ``slow``: the
small scenario under 20 % loss and 200 ms jitter (lockstep: equal to the clean run), the paper's
scenario with 3 of 15 killed, and restarting the mission layer and the GCS mid-mission (real
time).  ``soak``: the lossy run in real time x10.  Every wait is bounded.
"""
from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import os

import pytest

from mission.link.ports import free_udp_block
from sitl_helpers import small_scenario, start_sim
from vehicle_sim.sitl.faults import FaultProxy, FaultSpec

SMALL = Path(__file__).parent / "data" / "small.toml"
PY = [sys.executable, "-m", "mission.cli"]


# -- the fault injector -----------------------------------------------------------------------
def _wait_received(px, n, timeout_s=5.0):
    """Flow control for the sender: until the proxy has read ``n`` datagrams (bounded in time)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if px.stats().get("mission->vehicle", {}).get("received", 0) >= n:
            return
        time.sleep(0.001)


def test_settle_returns_once_the_proxy_has_forwarded_what_was_sent_before_it():
    """FaultProxy.settle (the lockstep driver calls it before each tick): after it returns, a
    datagram sent before it is already queued at the vehicle (a non-blocking read finds it), on
    both directions, with no sleep anywhere: the proxy thread's scheduling decides nothing."""
    vbase, fbase = free_udp_block(1), free_udp_block(1)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", vbase))
    vehicle.setblocking(False)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.setblocking(False)
    try:
        with FaultProxy(1, vbase, fbase) as px:
            for i in range(20):
                client.sendto(i.to_bytes(4, "big"), ("127.0.0.1", fbase))
                assert px.settle(wall_s=30.0)
                data, back = vehicle.recvfrom(64)            # no BlockingIOError: it is there
                assert int.from_bytes(data, "big") == i
                vehicle.sendto(data, back)                   # and the reply, the other way
                assert px.settle(wall_s=30.0)
                assert int.from_bytes(client.recv(64), "big") == i
            assert px.stats()["mission->vehicle"]["delivered"] == 20
    finally:
        vehicle.close()
        client.close()


def _through_proxy(spec, seed, n=2000):
    """n datagrams through the proxy's mission link (vehicle 0): arrival order and times."""
    vbase, fbase = free_udp_block(1), free_udp_block(1)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)   # a loaded machine: no kernel drops
    vehicle.bind(("127.0.0.1", vbase))
    vehicle.settimeout(0.5)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    got = []
    import threading

    def receive():                       # read while sending: the socket buffer stays small
        try:
            for _ in range(3 * n):
                d = vehicle.recv(64)
                got.append((int.from_bytes(d, "big"), time.monotonic()))
        except socket.timeout:
            pass
    rx = threading.Thread(target=receive)
    with FaultProxy(1, vbase, fbase, default=spec, seed=seed) as px:
        rx.start()
        sent = {}
        for i in range(n):
            sent[i] = time.monotonic()
            client.sendto(i.to_bytes(4, "big"), ("127.0.0.1", fbase))
            if i % 20 == 19:                # no kernel-side drops, only the proxy's: the sender
                _wait_received(px, i + 1)   # waits for the proxy to read what it sent (a loaded
                #                             machine once starved the proxy: 1981 of 2000 read)
        rx.join(10)
        stats = px.stats()
    vehicle.close()
    client.close()
    return got, sent, stats


def test_fault_proxy_loss_duplication_reordering_delay_and_seed():
    spec = FaultSpec(loss=0.2, delay_ms=30, jitter_ms=40, duplicate=0.05, reorder=0.05)
    got, sent, st = _through_proxy(spec, seed=3)
    ids = [i for i, _ in got]
    s = st["mission->vehicle"]
    assert s["received"] == 2000 and 0.9 * s["delivered"] <= len(got) <= s["delivered"]
    assert 0.16 < s["dropped"] / 2000 < 0.24                # 20 % loss
    assert 0.03 < s["duplicated"] / 1600 < 0.07 and len(ids) > len(set(ids))
    assert any(b < a for a, b in zip(ids, ids[1:]))         # reordered
    delays = [t - sent[i] for i, t in got]
    assert min(delays) >= 0.029 and np.median(delays) < 0.2
    # same seed: the same datagrams are lost (the draws per stream are seeded)
    _, _, st2 = _through_proxy(spec, seed=3)
    _, _, st3 = _through_proxy(spec, seed=4)
    assert st2["mission->vehicle"] == s                      # same seed, same faults
    assert st3["mission->vehicle"]["dropped"] != s["dropped"]


def test_fault_spec_validation():
    with pytest.raises(ValueError, match="loss"):
        FaultSpec(loss=1.5)
    with pytest.raises(ValueError, match="jitter_ms"):
        FaultSpec(jitter_ms=-1)
    assert FaultSpec().clean and FaultSpec(jitter_ms=200).max_delay_ms == 200


# -- lost vehicles ------------------------------------------------------------------------------
def test_gcs_flags_a_lost_link_within_3_s_of_heartbeat_loss():
    from gcs.station import GroundStation
    gs = GroundStation(("127.0.0.1", 0))
    sim = start_sim(small_scenario(), 3, speedup=1.0, gcs_out=gs.address, airborne=True)
    try:
        deadline = time.monotonic() + 5
        while len(gs.fleet) < 3 and time.monotonic() < deadline:
            gs.poll(0.05)
        assert len(gs.fleet) == 3
        t_fail = time.monotonic()
        sim.fail(1)
        v = gs.fleet.get(2) if hasattr(gs.fleet, "get") else [u for u in gs.fleet if u.sysid == 2][0]
        flagged = None
        while flagged is None and time.monotonic() < t_fail + 6:
            gs.poll(0.02)
            now = time.monotonic()
            if v.link_lost(now):
                flagged = now
        last_hb = v.last_heartbeat
        assert flagged is not None
        assert flagged - last_hb <= 3.0 + 0.1                  # within 3 s of the last heartbeat
        assert flagged - t_fail <= 4.1                          # heartbeats are 1 Hz
        assert not any(u.link_lost(flagged) for u in gs.fleet if u.sysid != 2)
        row = [r for r in gs.fleet_rows(flagged) if r["sysid"] == 2][0]
        assert row["link_lost"] is True
        print(f"lost-link latency: {flagged - t_fail:.2f} s after the failure, "
              f"{flagged - last_hb:.2f} s after the last heartbeat")
    finally:
        sim.close()
        gs.close()


def _sitl(tmp_path, *extra, timeout=120, scenario=SMALL):
    summary, out = tmp_path / "summary.json", tmp_path / "mission.json"
    cmd = PY + ["sitl", "--scenario", str(scenario), "--summary", str(summary), "--mission-out",
                str(out), "--quiet", "--wall-timeout", str(timeout), *extra]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 60)
    return run, (json.loads(out.read_text()) if out.exists() else None), \
        (json.loads(summary.read_text()) if summary.exists() else None)


@pytest.mark.slow            # ~25 s of real-time processes: CI's slow slice; the default suite
                             # loses a vehicle in test_mission_sitl (one stops answering)
def test_two_of_six_killed_mid_mission_the_rest_complete(tmp_path):
    run, res, s = _sitl(tmp_path, "--seed", "1", "--fail", "0@100", "--fail", "3@150")
    assert run.returncode == 0, run.stdout + run.stderr
    assert res["completed"] and sorted(res["link"]["lost_vehicles"]) == ["0", "3"]
    assert all(f["extinction_time_s"] is not None for f in res["fires"])
    lost = {r["sysid"]: r["link_lost"] for r in s["fleet"]}
    assert lost[1] and lost[4] and not any(lost[k] for k in (2, 3, 5, 6))
    assert s["metrics"]["completed"] is True


@pytest.mark.slow
def test_paper_scenario_three_of_fifteen_killed(tmp_path):
    paper = Path(__file__).parents[1] / "mission" / "scenarios" / "paper.toml"
    run, res, s = _sitl(tmp_path, "--seed", "1", "--fail", "2@200", "--fail", "7@300",
                        "--fail", "11@400", timeout=600, scenario=paper)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert res["completed"] and sorted(res["link"]["lost_vehicles"]) == ["11", "2", "7"]
    assert sum(r["link_lost"] for r in s["fleet"]) == 3


@pytest.mark.slow
def test_small_scenario_completes_under_20pct_loss_and_200ms_jitter(tmp_path):
    """Lockstep, 20 % loss and 200 ms jitter on both links (mission layer <-> vehicles, vehicles ->
    GCS): the mission completes and equals the clean in-process run of the same seed bit for bit
    (every tick's commands and observation travel whole in one datagram, several copies; late
    copies are dropped).  About 3-4 sim s per wall s: the jitter is wall time in lockstep."""
    from mission.link.runner import run_mission
    from vehicle_sim.scenario import load_scenario
    run, res, s = _sitl(tmp_path, "--seed", "1", "--link-loss", "0.2", "--link-jitter-ms", "200",
                        "--link-seed", "7", timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    ref = run_mission(load_scenario(SMALL), "MSCIDC", None, 1)
    assert res["completed"] and res["link"]["end"] == "every fire out"
    assert (res["detection_time_s"], res["mission_time_s"], res["fer"]) == \
        (ref.detection_time_s, ref.mission_time_s, ref.fer)
    assert [f["burnt_area_m2"] for f in res["fires"]] == [f.burnt_area_m2 for f in ref.fires]
    assert not res["link"]["lost_vehicles"]
    lf = res["link_faults"]
    for d in ("mission->vehicle", "vehicle->mission", "vehicle->gcs"):
        assert 0.15 < lf[d]["dropped"] / lf[d]["received"] < 0.25, (d, lf[d])
    assert s["metrics"]["fires_detected"] == 2
    print("lossy lockstep:", res["mission_time_s"], res["fer"], res["link"]["sim_s_per_wall_s"],
          "sim s per wall s,", res["link"]["ticks_repeated"], "repeated tick attempts")


@pytest.mark.soak
def test_small_scenario_real_time_x10_under_20pct_loss_and_200ms_jitter(tmp_path):
    """Real time x10: open on a loaded machine (docs/reliability.md): PX4's 1 s offboard-loss time
    is 100 ms of wall time at x10, and a mission layer or proxy stalled that long by the load
    (not by the link) sets off the failsafe; the mission layer brings the vehicle back."""
    run, res, s = _sitl(tmp_path, "--seed", "1", "--speedup", "10", "--link-loss", "0.2",
                        "--link-jitter-ms", "200", "--link-seed", "7", timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert res["completed"] and all(f["extinction_time_s"] is not None for f in res["fires"])
    lf = res["link_faults"]
    assert 0.15 < lf["mission->vehicle"]["dropped"] / lf["mission->vehicle"]["received"] < 0.25
    print("lossy x10:", res["mission_time_s"], res["fer"], res["link"]["offboard_resumes"])


# -- restarts (real time) -----------------------------------------------------------------------
class _Proc:
    """A child process whose output lines are collected by a reader thread (a selector on a
    buffered text pipe misses lines already read into Python's buffer)."""

    def __init__(self, argv):
        import threading
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"})   # lines as printed
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append(line)

    def wait_line(self, needle, timeout):
        deadline = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < deadline:
            lines = self.lines[seen:]
            seen += len(lines)
            if any(needle in line for line in lines):
                return True
            if self.p.poll() is not None and not self._reader.is_alive():
                return any(needle in line for line in self.lines[seen:])
            time.sleep(0.05)
        return False

    def stop(self, sig=signal.SIGTERM, timeout=15):
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(5)
        self._reader.join(5)
        return self.p.returncode


def _sim_proc(n, *args, tries=5):
    """``swarmfire sim`` as a _Proc on a free block, up to its ready line: (the _Proc, its base
    port); a new block when another worker bound a port of this one first (as
    sitl_helpers.sim_process does for a plain pipe)."""
    from sitl_helpers import PORT_CLASH
    for attempt in range(tries):
        base = free_udp_block(n)
        sim = _Proc(PY + ["sim", "--vehicles", str(n), "--base-port", str(base), *args])
        if sim.wait_line("Ctrl-C to stop.", 30):
            return sim, base
        sim.stop()
        if attempt == tries - 1 or not any(PORT_CLASH in line for line in sim.lines):
            raise AssertionError("the simulator did not start: " + "".join(sim.lines)[-2000:])


def _start_positions(tmp_path, seed):
    p0 = tmp_path / "p0.json"
    subprocess.run(PY + ["mission", "--scenario", str(SMALL), "--seed", str(seed),
                         "--write-start-positions", str(p0)], check=True, capture_output=True)
    return p0


@pytest.mark.slow
def test_restart_mission_layer_and_gcs_mid_mission(tmp_path):
    """Real time x10: the mission layer is stopped mid-mission, the vehicles fail safe to Hold,
    a new mission layer finds them airborne in Hold and flies the mission to the end; the GCS is
    restarted meanwhile and rebuilds its fleet from the stream."""
    from gcs.station import GroundStation
    gport = free_udp_block(1)
    p0 = _start_positions(tmp_path, 2)
    sim, base = _sim_proc(6, "--scenario", str(SMALL), "--seed", "2", "--speedup", "10",
                          "--start-positions", str(p0), "--gcs-out", f"127.0.0.1:{gport}",
                          "--duration", "400")
    mission_argv = PY + ["mission", "--scenario", str(SMALL), "--seed", "2", "--base-port", str(base),
                         "--wall-timeout", "250", "--setpoint-interval", "0.1"]
    procs = [sim]
    try:
        gcs1 = _Proc(PY + ["gcs", "--scenario", str(SMALL), "--listen", f"127.0.0.1:{gport}",
                           "--summary", str(tmp_path / "gcs1.json"), "--quiet"])
        procs.append(gcs1)
        assert gcs1.wait_line("listening on", 30)
        m1 = _Proc(mission_argv + ["--out", str(tmp_path / "m1.json")])
        procs.append(m1)
        assert m1.wait_line("mission start at sim t", 90), "".join(m1.lines)
        assert m1.wait_line("", 5)
        time.sleep(3.0)                                  # ~30 sim s of mission
        assert m1.stop(signal.SIGTERM) == 130, "".join(m1.lines)
        r1 = json.loads((tmp_path / "m1.json").read_text())
        assert r1["link"]["end"] == "interrupted"
        assert gcs1.stop(signal.SIGTERM) == 0
        s1 = json.loads((tmp_path / "gcs1.json").read_text())
        assert len(s1["fleet"]) == 6
        # the vehicles fail safe to Hold (setpoint timeout); a fresh GCS on the same port sees it
        gs = GroundStation(("127.0.0.1", gport))
        try:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                gs.poll(0.05)
                if len(gs.fleet) == 6 and all(v.mode == "AUTO.LOITER" for v in gs.fleet):
                    break
            assert len(gs.fleet) == 6 and all(v.mode == "AUTO.LOITER" and v.armed for v in gs.fleet)
        finally:
            gs.close()
        gcs2 = _Proc(PY + ["gcs", "--scenario", str(SMALL), "--listen", f"127.0.0.1:{gport}",
                           "--summary", str(tmp_path / "gcs2.json"), "--quiet", "--duration", "250"])
        procs.append(gcs2)
        assert gcs2.wait_line("listening on", 30)
        m2 = _Proc(mission_argv + ["--out", str(tmp_path / "m2.json"), "--gcs", f"127.0.0.1:{gport}"])
        procs.append(m2)
        m2.p.wait(260)
        assert m2.p.returncode == 0, "".join(m2.lines) + m2.p.stdout.read()
        r2 = json.loads((tmp_path / "m2.json").read_text())
        assert r2["completed"] and r2["link"]["mission_start_sim_s"] > r1["link"]["mission_start_sim_s"]
        assert gcs2.stop(signal.SIGTERM) == 0
        s2 = json.loads((tmp_path / "gcs2.json").read_text())
        assert sorted(r["sysid"] for r in s2["fleet"]) == [1, 2, 3, 4, 5, 6]
        assert all(r["mode"] == "AUTO.LOITER" or r["mode"] == "OFFBOARD" for r in s2["fleet"])
        print("restart:", r1["sim_time_s"], "->", r2["link"]["mission_start_sim_s"],
              "mission", r2["mission_time_s"], "FER", r2["fer"])
    finally:
        for p in reversed(procs):
            p.stop()


# -- clean shutdown on signals ------------------------------------------------------------------
@pytest.mark.slow
def test_every_process_stops_cleanly_on_sigterm_and_sigint(tmp_path):
    gport = free_udp_block(1)
    p0 = _start_positions(tmp_path, 1)
    sim, base = _sim_proc(6, "--scenario", str(SMALL), "--seed", "1", "--lockstep",
                          "--wait-mission-start", "--start-positions", str(p0),
                          "--gcs-out", f"127.0.0.1:{gport}", "--duration", "120")
    procs = [sim]
    try:
        gcs = _Proc(PY + ["gcs", "--scenario", str(SMALL), "--listen", f"127.0.0.1:{gport}",
                          "--summary", str(tmp_path / "gcs.json"), "--tlog", str(tmp_path / "f.tlog"),
                          "--quiet"])
        procs.append(gcs)
        assert gcs.wait_line("listening on", 30)
        # the mission can end only by the signal (or the bounded wall timeout, which fails the
        # test by its end reason): it lingers after the fires are out, and a loaded machine that
        # stalls the simulator for seconds does not lose it its vehicles
        mission = _Proc(PY + ["mission", "--scenario", str(SMALL), "--seed", "1", "--lockstep",
                              "--base-port", str(base), "--out", str(tmp_path / "m.json"),
                              "--linger", "1000000", "--lost-after-ticks", "60",
                              "--wall-timeout", "100"])
        procs.append(mission)
        assert mission.wait_line("mission start at sim t", 60), "".join(mission.lines)
        time.sleep(1.0)
        assert mission.stop(signal.SIGTERM, timeout=60) == 130, "".join(mission.lines)
        res = json.loads((tmp_path / "m.json").read_text())          # the partial result kept
        assert res["link"]["end"] == "interrupted" and res["link"]["planner_ticks"] > 0
        assert gcs.stop(signal.SIGTERM) == 0
        summary = json.loads((tmp_path / "gcs.json").read_text())
        from gcs.tlog import read_tlog
        from vehicle_sim.protocol import load_dialect
        assert len(read_tlog(tmp_path / "f.tlog", load_dialect())) == summary["gcs"]["tlog_records"] > 0
        assert "stopped" in "".join(gcs.lines)
        assert sim.stop(signal.SIGTERM) == 0
        assert "stopped (signal)" in "".join(sim.lines) and "sockets closed" in "".join(sim.lines)
        # the sockets are closed: the ports can be bound again
        for port in (base, gport):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", port))
            s.close()
    finally:
        for p in reversed(procs):
            p.stop()
    # swarmfire sitl: SIGINT stops every child and exits 130
    sitl = _Proc(PY + ["sitl", "--scenario", str(SMALL), "--seed", "1", "--quiet",
                       "--mission-out", str(tmp_path / "sitl_m.json"), "--wall-timeout", "100"])
    try:
        assert sitl.wait_line("mission  sysid", 60)
        time.sleep(2.0)
        assert sitl.stop(signal.SIGINT, timeout=30) == 130
    finally:
        sitl.stop()
