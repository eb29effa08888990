"""The testing API as a user's test suite meets it: ``swarmfire bench harness``
(docs/performance.md, "The testing API").

* start-up: ``Fleet(...)`` -> the first HEARTBEAT at the test's ground-station link, in process
  with 1 vehicle (issue 21: < 0.5 s) and as a subprocess with 10 (< 2 s), each beside the
  process's first such fleet (it loads the compiled kernels / starts the fork server);
* a suite: 100 tests flying arm-takeoff-goto-land with the 3 vehicles of a lockstep fleet (PX4,
  ArduCopter, PX4) together, under pytest and pytest-xdist -n 4 (< 60 s); the two runs'
  final sim times and positions must be identical (determinism, whatever the worker).
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from mission.bench.figure import Figure
from mission.bench.lockstep import children_cpu_s

__all__ = ["bench_harness", "startup_s", "suite_s", "SUITE_TEST"]


def startup_s(n: int, process: str) -> float:
    """Wall seconds from ``Fleet(...)`` to the first HEARTBEAT at a GCS link of vehicle 0."""
    from vehicle_sim.testing import Fleet
    t0 = time.monotonic()
    fleet = Fleet(n, process=process)
    try:
        fleet.gcs(0).wait_heartbeat()
        return time.monotonic() - t0
    finally:
        fleet.close()


SUITE_TEST = '''
import json, os
import pytest

OUT = os.environ["SWARMFIRE_BENCH_OUT"]
N = int(os.environ.get("SWARMFIRE_BENCH_TESTS", "100"))


@pytest.mark.swarmfire(vehicles=3, autopilot="px4,ardupilot,px4")
@pytest.mark.parametrize("k", range(N))
def test_arm_takeoff_goto_land(swarmfire_fleet, k):
    f = swarmfire_fleet
    gcs = [f.gcs(i) for i in range(3)]
    alt, north, east = 10.0 + k % 5, 40.0 + 5.0 * (k % 7), 20.0 + 3.0 * (k % 3)
    for g in gcs:                       # the three fly together: commands, then one wait
        g.wait_heartbeat()
        g.takeoff(alt, wait=False)
    f.run_until(lambda: all(f.state(i).altitude_m >= alt - 1.0 for i in range(3)),
                sim_timeout_s=60, what="all three at the take-off altitude")
    for i, g in enumerate(gcs):
        g.goto(north + 10.0 * i, east, alt, wait=False)
    f.run_until(lambda: all(abs(f.state(i).north_m - north - 10.0 * i) < 2.0
                            and abs(f.state(i).east_m - east) < 2.0 for i in range(3)),
                sim_timeout_s=60, what="all three at their targets")
    for g in gcs:
        g.land(wait=False)
    f.run_until(lambda: not any(f.state(i).armed for i in range(3)), sim_timeout_s=120,
                what="all three landed and disarmed")
    out = []
    for i in range(3):
        s = f.state(i)
        assert not s.armed and abs(s.north_m - north - 10.0 * i) < 3.0
        out.append([s.sim_time_s, s.north_m, s.east_m, s.altitude_m])
    with open(os.path.join(OUT, f"{k:03d}.json"), "w") as fh:
        json.dump(out, fh)
'''


FIRST_SUBPROCESS_TEST = '''
import json, os, time
import pytest

OUT = os.environ["SWARMFIRE_BENCH_OUT"]


@pytest.mark.parametrize("k", range(int(os.environ["SWARMFIRE_BENCH_BEFORE"])))
def test_in_process_before(swarmfire_fleet, k):
    g = swarmfire_fleet.gcs(0)
    g.takeoff(10.0)
    g.land()


@pytest.mark.swarmfire(vehicles=10, process="subprocess")
def test_z_first_subprocess_fleet(swarmfire_fleet_factory):
    t0 = time.monotonic()
    fleet = swarmfire_fleet_factory()
    fleet.gcs(0).wait_heartbeat()
    start_s = time.monotonic() - t0
    from vehicle_sim.testing import forkserver
    with open(OUT, "w") as fh:
        json.dump({"start_s": start_s, "server_s": forkserver.server().start_wall_s}, fh)
'''


def first_subprocess_in_session(workdir: Path, before: int) -> dict:
    """A pytest session whose first subprocess fleet (10 vehicles) comes after ``before``
    in-process tests: that fixture's start -> first HEARTBEAT (``start_s``), and the fork
    server's own warm-up (``server_s``), which the plugin starts when it collects a test
    marked for subprocess vehicles, on a thread beside the collection and the tests."""
    out = workdir / f"first-{before}.json"
    r = _pytest(workdir, f"test_first_subprocess_{before}.py", FIRST_SUBPROCESS_TEST, 600,
                SWARMFIRE_BENCH_OUT=str(out), SWARMFIRE_BENCH_BEFORE=str(before))
    if r.returncode != 0:
        raise RuntimeError(f"the first-subprocess session failed:\n{r.stdout[-3000:]}")
    return json.loads(out.read_text())


def _pytest(workdir: Path, name: str, test: str, timeout: float, *options: str, **env: str):
    """pytest (with our plugin) on ``test`` written to WORKDIR/NAME, with ``env`` set."""
    from importlib import metadata
    (workdir / name).write_text(textwrap.dedent(test))
    eps = metadata.entry_points(group="pytest11")
    plugin = [] if any(ep.name == "swarmfire" for ep in eps) else ["-p", "vehicle_sim.testing.plugin"]
    return subprocess.run([sys.executable, "-m", "pytest", "-q", *plugin, "-p", "no:cacheprovider",
                           "--rootdir", str(workdir), "-c", os.devnull, name, *options],
                          cwd=workdir, env=dict(os.environ, **env), capture_output=True, text=True,
                          timeout=timeout)


def suite_s(workdir: Path, n_tests: int, workers: int) -> tuple[float, dict, str]:
    """Run the suite with pytest (``workers`` > 1: pytest-xdist); wall s, results, summary."""
    out = workdir / f"out-{workers}"
    out.mkdir(parents=True, exist_ok=True)
    t0, cpu0 = time.monotonic(), children_cpu_s()
    r = _pytest(workdir, "test_suite.py", SUITE_TEST, 1800,
                *(["-n", str(workers)] if workers > 1 else []),
                SWARMFIRE_BENCH_OUT=str(out), SWARMFIRE_BENCH_TESTS=str(n_tests))
    wall = time.monotonic() - t0
    summary = (r.stdout.strip().splitlines() or [""])[-1] + \
        f", {children_cpu_s() - cpu0:.1f} CPU s"
    if r.returncode != 0:
        raise RuntimeError(f"the suite failed ({summary}):\n{r.stdout[-3000:]}\n{r.stderr[-2000:]}")
    results = {p.name: json.loads(p.read_text()) for p in sorted(out.glob("*.json"))}
    return wall, results, summary


def bench_harness(scn=None, quick: bool = False) -> list:
    figs = []
    cold = startup_s(1, "inprocess")
    warm = [startup_s(1, "inprocess") for _ in range(3 if quick else 10)]
    figs.append(Figure("harness start in-process x1", 1000 * statistics.median(warm), "ms",
                       1000 * cold, "the process's first fleet (kernels loaded)",
                       f"median of {len(warm)}, max {1000 * max(warm):.0f} ms; target < 500 ms"))
    sub_cold = startup_s(10, "subprocess")          # starts the fork server (testing.forkserver)
    sub = [startup_s(10, "subprocess") for _ in range(2 if quick else 5)]
    figs.append(Figure("harness start subprocess x10", 1000 * statistics.median(sub), "ms",
                       1000 * sub_cold, "the process's first (fork server started)",
                       f"median of {len(sub)}, max {1000 * max(sub):.0f} ms; target < 2000 ms"))
    with tempfile.TemporaryDirectory(prefix="swarmfire-bench-harness-") as tmp:
        for before in (0, 5):
            r = first_subprocess_in_session(Path(tmp), before)
            figs.append(Figure(f"harness first subprocess x10 in pytest, after {before} tests",
                               1000 * r["start_s"], "ms", 1000 * r["server_s"],
                               "fork server warm-up (from its test's collection, on a thread)",
                               "the session's first subprocess fleet: fixture start -> first "
                               "HEARTBEAT; target < 2000 ms"))
    n_tests = 20 if quick else 100
    with tempfile.TemporaryDirectory(prefix="swarmfire-bench-harness-") as tmp:
        serial, res1, sum1 = suite_s(Path(tmp), n_tests, 1)
        try:
            import xdist  # noqa: F401
            parallel, res4, sum4 = suite_s(Path(tmp), n_tests, 4)
        except ImportError:
            parallel, res4, sum4 = None, res1, "pytest-xdist not installed"
    same = res1 == res4 and len(res1) == n_tests
    figs.append(Figure(f"harness suite {n_tests} tests x3 lockstep", serial, "wall s", parallel,
                       "pytest-xdist -n 4", f"{sum1} / {sum4}; results identical: {same}; "
                       "target < 60 s"))
    if not same:
        raise RuntimeError("the xdist run's results differ from the serial run's")
    return figs
