"""The GCS's live web view: a real simulator (8 airborne vehicles, four on a fire's front) streams
to ``swarmfire gcs --web``; the page's data over HTTP/SSE, then the page itself in Debian's
chromium driven by playwright (skipped, with the reason, when either is missing).

The screenshot is kept as a test artefact: results/artifacts/gcs_web.png (and in tmp_path).
"""
from __future__ import annotations

import json
import shutil
import socket
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from mission.cli import build_parser
from sitl_helpers import start_sim
from vehicle_sim.scenario import load_scenario

from conftest import DATA

ARTIFACTS = Path(__file__).resolve().parent.parent / "results" / "artifacts"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
N = 8


def _free_port(kind) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _get(url: str, timeout: float = 5.0) -> bytes:
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read()


@pytest.fixture(scope="module")
def live():
    """``swarmfire gcs --web`` (its CLI entry, in a thread) fed by an in-process ``swarmfire sim``."""
    scn = load_scenario(DATA / "small.toml")
    th = np.linspace(0, 2 * np.pi, 4, endpoint=False)
    on_front = np.stack([600 + 60 * np.cos(th), 1400 + 40 * np.sin(th)], axis=1)   # fire 0's front
    elsewhere = np.array([[200.0, 200.0], [400.0, 250.0], [1000.0, 900.0], [1800.0, 1800.0]])
    for _ in range(5):                      # the ports are probed free, then bound by the GCS
        udp, tcp = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
        args = build_parser().parse_args(
            ["gcs", "--listen", f"127.0.0.1:{udp}", "--web", f"127.0.0.1:{tcp}",
             "--scenario", str(DATA / "small.toml"), "--quiet"])
        stop = threading.Event()
        result = {}
        t = threading.Thread(target=lambda: result.setdefault("rc", args.func(args, stop)), daemon=True)
        t.start()
        url = f"http://127.0.0.1:{tcp}/"
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and "rc" not in result:
            try:
                _get(url + "state", 1.0)
                break
            except OSError:
                time.sleep(0.05)
        if "rc" not in result:
            break
        t.join(5)
    else:
        pytest.fail("could not start the GCS web view on a free port")
    sim = start_sim(scn, N, gcs_out=("127.0.0.1", udp), airborne=True, speedup=2.0,
                    start_positions=np.vstack([on_front, elsewhere]))
    try:
        with _MissionStandIn(sim, ("127.0.0.1", udp), [0, 0, 0, 0, 1, 1, 2, 2]):
            yield url
    finally:
        sim.close()
        stop.set()
        t.join(10)
        assert result.get("rc") == 0


class _MissionStandIn:
    """What a mission layer would do, in small: announce every vehicle's swarm to the GCS
    (NAMED_VALUE_INT SF_SWARM from component 191) and fly vehicles 5-8 in circles in OFFBOARD,
    so the page has swarm colours and trails.  Bounded: stops on ``stop`` or after 60 s."""

    def __init__(self, sim, gcs_addr, swarms):
        from vehicle_sim.protocol import load_dialect, port_of
        self.sim, self.gcs_addr, self.swarms = sim, gcs_addr, swarms
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        d = load_dialect()
        self.dest = None
        self.announce = [d.MAVLink(self, srcSystem=i + 1, srcComponent=191) for i in range(N)]
        self.cmd = d.MAVLink(self, srcSystem=254, srcComponent=190)
        self.ports = [port_of(i, sim.base_port) for i in range(N)]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def write(self, buf):
        self.sock.sendto(buf, self.dest)

    def _run(self):
        t0 = time.monotonic()
        for k in range(600):
            if self.stop.is_set() or time.monotonic() - t0 > 60:
                break
            t = time.monotonic() - t0
            if k % 5 == 0:
                self.dest = self.gcs_addr
                for i, mav in enumerate(self.announce):
                    mav.named_value_int_send(0, b"SF_SWARM", self.swarms[i])
            for i in range(4, N):
                self.dest = ("127.0.0.1", self.ports[i])
                cx, cy = [(300, 300), (500, 300), (1100, 900), (1600, 1600)][i - 4]
                w = 0.15 * (1 if i % 2 else -1)
                self.cmd.set_position_target_local_ned_send(
                    0, i + 1, 1, 1, 0x09F8, cy + 150 * np.sin(w * t), cx + 150 * np.cos(w * t),
                    -50.0, 0, 0, 0, 0, 0, 0, 0, 0)
                if k in (10, 20):                 # OFFBOARD once setpoints stream (DO_SET_MODE)
                    self.cmd.command_long_send(i + 1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)
            self.stop.wait(0.1)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)
        self.sock.close()


def _wait_state(url, cond, wall_s=10.0):
    deadline = time.monotonic() + wall_s
    s = None
    while time.monotonic() < deadline:
        s = json.loads(_get(url + "state"))
        if cond(s):
            return s
        time.sleep(0.1)
    raise AssertionError(f"state never satisfied the condition: {json.dumps(s)[:500]}")


def test_state_and_events_carry_vehicles_fires_and_update(live):
    page = _get(live).decode()
    assert "<canvas" in page and "EventSource" in page
    assert "http://" not in page and "https://" not in page      # no asset from anywhere
    s = _wait_state(live, lambda s: len(s["vehicles"]) == N and s["fires"][0]["detected"])
    assert s["area"] == {"width_m": 2000.0, "height_m": 2000.0}
    assert {v["sysid"] for v in s["vehicles"]} == set(range(1, N + 1))
    assert all(v["armed"] and not v["link_lost"] for v in s["vehicles"])
    f0 = s["fires"][0]
    assert f0["reporters"] >= 4 and abs(f0["centre_m"][0] - 600) < 5 and abs(f0["centre_m"][1] - 1400) < 5
    assert [t["centre_m"] for t in s["truth"]] == [[600.0, 1400.0], [1500.0, 500.0]]
    assert sum(v["phase"] == "quenching" for v in s["vehicles"]) >= 4
    s = _wait_state(live, lambda s: [v["swarm"] for v in s["vehicles"]] == [0, 0, 0, 0, 1, 1, 2, 2]
                    and all(len(s["trails"].get(str(i), [])) >= 3 for i in range(5, N + 1)))
    assert all(v["mode"] == "OFFBOARD" for v in s["vehicles"][4:])
    # server-sent events: two successive 'state' events, the simulated time moving on
    times = []
    with urllib.request.urlopen(live + "events", timeout=5) as r:
        assert r.headers["Content-Type"].startswith("text/event-stream")
        event = None
        for _ in range(200):
            line = r.readline().decode().rstrip("\n")
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "state":
                times.append(json.loads(line[6:])["metrics"]["sim_time_s"])
                if len(times) >= 3 and times[-1] > times[0]:
                    break
    assert len(times) >= 3 and times[-1] > times[0], times


def test_unknown_path_is_404(live):
    with pytest.raises(urllib.error.HTTPError) as e:
        _get(live + "nope")
    assert e.value.code == 404


def test_page_in_headless_chromium(live, tmp_path):
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (make browser-deps, or apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright not installed (pip install -e '.[web-test]')")
    _wait_state(live, lambda s: len(s["vehicles"]) == N)
    t0 = time.monotonic()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=20_000)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 950})
            requests = []
            page.on("request", lambda r: requests.append(r.url))
            page.goto(live, timeout=10_000)
            page.wait_for_function(f"document.querySelectorAll('#fleet tbody tr').length === {N}",
                                   timeout=10_000)
            page.wait_for_function("document.getElementById('status').textContent === 'live'",
                                   timeout=10_000)
            sysids = sorted(int(x) for x in page.locator("#fleet tbody tr").evaluate_all(
                "rows => rows.map(r => r.dataset.sysid)"))
            assert sysids == list(range(1, N + 1))
            assert page.locator("#n-vehicles").inner_text() == str(N)
            # both read in one evaluation: read one by one, an update could land between them
            # (CI saw "10 > 10": t-sim read before an update, the counter after it)
            now = ("() => [parseFloat(document.getElementById('t-sim').textContent), "
                   "parseInt(document.getElementById('updates').textContent)]")
            first, first_updates = page.evaluate(now)
            page.wait_for_function(
                f"(() => {{ const [t, n] = ({now})(); return t > {first} && n > {first_updates}; }})()",
                timeout=10_000)
            t, n = page.evaluate(now)
            assert t > first and n > first_updates
            page.wait_for_function("document.querySelector('#fires table') !== null", timeout=10_000)
            page.wait_for_function("document.getElementById('fires').textContent.includes('burning')",
                                   timeout=10_000)
            # the canvas has drawn something beyond its background (fires, vehicles, trails)
            painted = page.evaluate("""() => { const c = document.getElementById('map');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++; return n; }""")
            assert painted > 2000
            page.wait_for_function(
                "(document.getElementById('swatches').textContent.match(/swarm/g) || []).length === 3",
                timeout=10_000)
            shot = tmp_path / "gcs_web.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert all(u.startswith(live) for u in requests), [u for u in requests if not u.startswith(live)]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, ARTIFACTS / "gcs_web.png")
    assert time.monotonic() - t0 < 30


def test_live_view_of_a_running_sitl_mission_in_chromium(tmp_path):
    """`swarmfire sitl --gcs-web`: the real mission layer flies the paper's scenario (15 vehicles,
    7 swarms) in lockstep while chromium shows its vehicles (coloured by the swarms the mission
    layer announces) and the page updates.  (The small scenario's mission is over in a few wall
    seconds now, before a browser is up; the paper's, capped at 2,400 sim s, lasts long enough.)"""
    import subprocess
    import sys
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (make browser-deps installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed "
                                   "(pip install -e '.[web-test]')")
    port = _free_port(socket.SOCK_STREAM)
    url = f"http://127.0.0.1:{port}/"
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sitl", "--seed", "3",
                             "--lockstep", "--quiet", "--time-cap", "2400",
                             "--gcs-web", f"127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        state = None
        while time.monotonic() < deadline:          # the mission flies: vehicles with swarms
            try:
                state = json.loads(_get(url + "state", timeout=2.0))
                if len(state["vehicles"]) == 15 and all(v.get("swarm") is not None for v in state["vehicles"]):
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.5)
        assert state and len(state["vehicles"]) == 15, state
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=20_000)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(url, timeout=10_000)
                page.wait_for_function("document.querySelectorAll('#fleet tbody tr').length === 15",
                                       timeout=15_000)
                first = float(page.locator("#t-sim").inner_text() or 0)
                page.wait_for_function(
                    f"parseFloat(document.getElementById('t-sim').textContent) > {first}", timeout=15_000)
                page.wait_for_function(
                    "(document.getElementById('swatches').textContent.match(/swarm/g) || []).length === 7",
                    timeout=15_000)
                shot = tmp_path / "gcs_web_sitl.png"
                page.screenshot(path=str(shot))
                ARTIFACTS.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, ARTIFACTS / "gcs_web_sitl.png")
            finally:
                browser.close()
        out, _ = proc.communicate(timeout=180)      # the mission ends by itself: fires out or cap
        assert proc.returncode in (0, 3), out[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
