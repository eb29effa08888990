"""The GCS against the real simulator (vehicle_sim.sitl.Sim, what ``swarmfire sim`` runs).

* 30 vehicles streaming to the GCS (``gcs_out``) and 30 reached by knocking (no ``gcs_out``):
  every one connected and shown, fleet table equal to the simulator's state.
* 250 vehicles in-process: all connected and shown within seconds.
* A fire quenched under the GCS's eyes: fused estimate, detection and out times and FER
  against the world's own metrics.
* (slow) 250 vehicles of a ``swarmfire sim`` subprocess and ``swarmfire gcs`` subprocess.
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs.station import GroundStation
from sitl_helpers import small_scenario, start_sim
from vehicle_sim.protocol import load_dialect, ned_to_geodetic


@pytest.fixture(scope="module")
def dialect():
    return load_dialect()


def shown(v) -> bool:
    """A row is shown complete: heartbeat, mode, both positions, battery and water."""
    return (v.last_heartbeat is not None and v.north_m is not None and v.lat_deg is not None
            and v.battery_pct is not None and v.water_pct is not None)


def wait_all(gs, n, wall_s):
    t0 = time.monotonic()
    while time.monotonic() - t0 < wall_s:
        gs.poll(0.02)
        if len(gs.fleet) == n and all(shown(v) for v in gs.fleet):
            return time.monotonic() - t0
    missing = n - sum(1 for v in gs.fleet if shown(v))
    raise AssertionError(f"{missing} of {n} vehicles not shown after {wall_s} s")


def check_table(gs, sim):
    rows = {r["sysid"]: r for r in gs.fleet_rows()}
    assert sorted(rows) == [v.sysid for v in sim.vehicles]
    h = sim.home
    for v in sim.vehicles:
        r = rows[v.sysid]
        x, y = sim.world.p[v.instance]
        assert r["mode"] == "AUTO.LOITER" and r["armed"]
        assert r["north_m"] == pytest.approx(y, abs=0.5) and r["east_m"] == pytest.approx(x, abs=0.5)
        assert r["down_m"] == pytest.approx(-50.0, abs=0.5)
        lat, lon, _ = ned_to_geodetic(y, x, -50.0, *h)
        assert r["lat_deg"] == pytest.approx(lat, abs=1e-5)
        assert r["lon_deg"] == pytest.approx(lon, abs=1e-5)
        assert r["battery_pct"] >= 99 and r["water_pct"] == 100
        assert r["lost"] == 0 and r["rx_bad"] == 0 and not r["link_lost"]
        assert r["phase"] == "searching"


@pytest.mark.parametrize("mode", ["listen", "connect"])
def test_30_vehicles_connected_and_table_correct(dialect, mode):
    n = 30
    gs = GroundStation(("127.0.0.1", 0), dialect=dialect)
    sim = None
    try:
        if mode == "listen":
            sim = start_sim(None, n, gcs_out=gs.address, airborne=True, dialect=dialect)
        else:
            sim = start_sim(None, n, airborne=True, dialect=dialect)
            gs.link.targets = [("127.0.0.1", sim.base_port + i) for i in range(n)]
        took = wait_all(gs, n, 10.0)
        assert took < 5.0
        t_end = time.monotonic() + 1.5                 # a little more traffic, then compare
        while time.monotonic() < t_end:
            gs.poll(0.02)
        check_table(gs, sim)
    finally:
        if sim is not None:
            sim.close()
        gs.close()


def test_250_vehicles_connected_within_seconds(dialect):
    n = 250
    gs = GroundStation(("127.0.0.1", 0), dialect=dialect)
    sim = start_sim(None, n, gcs_out=gs.address, airborne=True, dialect=dialect)
    try:
        took = wait_all(gs, n, 15.0)
        assert took < 5.0, took
        m = gs.metrics()
        assert m["vehicles"] == m["vehicles_connected"] == n
        assert "250 more" not in gs.table()
    finally:
        sim.close()
        gs.close()


def _command(sock, mav, port, target, command, *params):
    mav.file.dest = ("127.0.0.1", port)
    mav.command_long_send(target, 1, command, 0, *params)


class _To:
    def __init__(self, sock):
        self.sock, self.dest = sock, None

    def write(self, buf):
        self.sock.sendto(buf, self.dest)


def test_quenched_fire_matches_world_metrics(dialect):
    """Six vehicles hover on the front of one small fire and spray; the GCS sees it detected,
    fused, and out, and its numbers agree with the world's."""
    scn = small_scenario(fires=((300.0, 300.0, 40.0, 40.0),))
    n = 6
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    start = np.stack([300 + 20 * np.cos(ang), 300 + 20 * np.sin(ang)], axis=1)   # inside, in spray range
    gs = GroundStation(("127.0.0.1", 0), dialect=dialect, scenario=scn)
    sim = start_sim(scn, n, gcs_out=gs.address, airborne=True, speedup=4.0,
                    start_positions=start, dialect=dialect)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    mav = dialect.MAVLink(_To(sock), srcSystem=254, srcComponent=190)
    try:
        wait_all(gs, n, 10.0)
        for v in sim.vehicles:                       # sprayer on (DO_SET_ACTUATOR 187, p1 = 1)
            _command(sock, mav, v.port, v.sysid, 187, 1.0, 0, 0, 0, 0, 0, 0)
        t_end = time.monotonic() + 40.0
        while time.monotonic() < t_end and not gs.metrics()["completed"]:
            gs.poll(0.05)
        m = gs.metrics()
        f = sim.world.fires
        # The GCS calls a fire out from its last report (axes below 0.5 m), which can come a
        # fraction of a report period before the world's own out; streams of different vehicles
        # are not in phase (the sim staggers them), so let the world catch up, bounded.
        t_world = time.monotonic() + 5.0
        while f.burning.any() and time.monotonic() < t_world:
            gs.poll(0.05)
        assert not f.burning.any(), "the fire did not go out"
        assert m["completed"], m
        tr = gs.fires.tracks[0]
        assert len(tr.reporters) == n
        world_out = float(f.out_time[0])
        # the GCS sees the fire once a second (FIRE_REPORT period): out between reports
        assert world_out - 1.05 <= m["mission_time_s"] <= world_out + 1e-6
        assert m["detection_time_s"] <= 1.05
        assert m["fer"] == pytest.approx(sim.world.fer(), abs=0.05)
        assert m["burnt_area_m2"] == pytest.approx(float(f.peak_area.sum()), rel=0.05)
        row = gs.fire_rows()[0]
        assert row["centre_error_m"] < 1.0
    finally:
        sock.close()
        sim.close()
        gs.close()


@pytest.mark.slow
def test_250_vehicles_swarmfire_sim_and_gcs_subprocesses(tmp_path):
    """The two commands as a user runs them: every vehicle in the GCS summary.  The simulator is
    up (its "Ctrl-C to stop." line) before the ground station's 12 wall seconds begin: once the
    GCS started first and a loaded machine took its whole window to start 250 vehicles (the
    summary's fleet was empty)."""
    from sitl_helpers import sim_process
    from vehicle_sim.testing.ports import free_udp_block
    n = 250
    gcs_port = free_udp_block(1)        # outside the ephemeral range any bind to port 0 draws from
    env = dict(os.environ, MAVLINK20="1")
    summary = tmp_path / "summary.json"
    sim = gcs = None
    try:
        sim, _, _ = sim_process(n, "--airborne", "--gcs-out", f"127.0.0.1:{gcs_port}",
                                "--duration", "180", ready_wall_s=120, env=env)
        gcs = subprocess.Popen([sys.executable, "-m", "mission.cli", "gcs", "--listen",
                                f"127.0.0.1:{gcs_port}", "--summary", str(summary), "--quiet",
                                "--duration", "12"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)
        out, err = gcs.communicate(timeout=90)
        assert gcs.returncode == 0, err
        s = json.loads(summary.read_text())
        assert [r["sysid"] for r in s["fleet"]] == list(range(1, n + 1))
        assert all(r["mode"] == "AUTO.LOITER" and r["lost"] == 0 for r in s["fleet"])
    finally:
        for p in (gcs, sim):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()
