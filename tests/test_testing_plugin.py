"""The swarmfire pytest plugin run as a user runs it (pytester): fixtures, marker, options, the
record kept on failure and named in the report, the examples of docs/testing.md."""
from __future__ import annotations

import shutil
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

# pytester's in-process runs drop the modules a run imported; numpy (and numba's kernels) cannot be
# imported twice in one process: what the runs use is imported here, once.
import vehicle_sim.testing.fleet  # noqa: E402,F401
import vehicle_sim.testing.gcs  # noqa: E402,F401
import vehicle_sim.sitl.faults  # noqa: E402,F401
from pymavlink import mavutil  # noqa: E402,F401

pytest_plugins = ("pytester",)
pytestmark = pytest.mark.timeout(300)

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "testing"


def _plugin_args() -> list[str]:
    """``-p`` only where the installed package does not register the entry point already
    (registering one module twice is an error)."""
    eps = metadata.entry_points(group="pytest11")
    return [] if any(ep.name == "swarmfire" for ep in eps) else ["-p", "vehicle_sim.testing.plugin"]


@pytest.fixture(autouse=True)
def _share_the_numba_cache(monkeypatch):
    """pytester gives a run its own HOME, so a subprocess run would compile the world's kernels
    again in an empty ~/.cache (tens of CPU s: a cold first tick); point it at this process's."""
    from vehicle_sim.world import _jit_cache
    monkeypatch.setenv("SWARMFIRE_NUMBA_CACHE", str(_jit_cache.CACHE_DIR.parent))


def test_the_entry_point_is_declared():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert data["project"]["entry-points"]["pytest11"] == {"swarmfire": "vehicle_sim.testing.plugin"}
    assert "testing/*.toml" in data["tool"]["setuptools"]["package-data"]["vehicle_sim"]


def test_fixtures_marker_and_the_record_of_a_failing_test(pytester):
    pytester.makepyfile(test_user="""
        import pytest

        def test_default(swarmfire_fleet):
            assert swarmfire_fleet.n == 1 and swarmfire_fleet.autopilots == ["px4"]
            g = swarmfire_fleet.gcs(0)
            g.takeoff(10.0)
            assert swarmfire_fleet.state(0).altitude_m > 9.0

        @pytest.mark.swarmfire(vehicles=2, autopilot="ardupilot", fires=False)
        def test_marker(swarmfire_fleet):
            assert swarmfire_fleet.autopilots == ["ardupilot", "ardupilot"]
            assert not swarmfire_fleet.sim.fire_sensing

        def test_factory(swarmfire_fleet_factory):
            a = swarmfire_fleet_factory(vehicles=1)
            b = swarmfire_fleet_factory(vehicles=3, autopilot="px4,ardupilot,px4")
            assert a.base_port != b.base_port and b.n == 3

        def test_fails(swarmfire_fleet):
            g = swarmfire_fleet.gcs(0)
            g.arm()
            g.wait_altitude(50.0, 60.0, sim_timeout_s=3.0)
    """)
    result = pytester.runpytest(*_plugin_args(), "-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=3, failed=1)
    out = result.stdout.str()
    assert "altitude in [50, 60] m (relative)" in out and "last value '0.00 m'" in out
    assert "swarmfire tlogs" in out
    kept = [Path(line.strip()) for line in result.stdout.lines if line.strip().endswith(".tlog")]
    assert len(kept) == 1 and kept[0].stat().st_size > 0       # the failing test's one vehicle
    # the passing tests' records are gone: only the failing test's directory is left
    base = kept[0].parent.parent
    assert sorted(p.name for p in base.parent.glob("swarmfire[0-9]*")) == [base.name]


def test_the_process_option_and_bad_marker_arguments(pytester):
    pytester.makepyfile(test_opt="""
        import pytest

        def test_option(swarmfire_fleet, request):
            assert swarmfire_fleet.process == request.config.getoption("--swarmfire-process")

        @pytest.mark.swarmfire(clock="sometimes")
        def test_bad(swarmfire_fleet):
            pass
    """)
    result = pytester.runpytest(*_plugin_args(), "-q", "-p", "no:cacheprovider",
                                "--swarmfire-process", "inprocess")
    result.assert_outcomes(passed=1, errors=1)
    assert "clock must be one of" in result.stdout.str()


def _run_example(pytester, name: str):
    for f in EXAMPLES.glob("*.py"):
        shutil.copy(f, pytester.path / f.name)
    return pytester.runpytest(*_plugin_args(), "-q", "-p", "no:cacheprovider", name)


def test_the_pymavlink_example(pytester):
    _run_example(pytester, "test_gcs_script.py").assert_outcomes(passed=2)


def test_the_mavsdk_example(pytester):
    pytest.importorskip("mavsdk.asyncio", reason="the native mavsdk 4 binding is not installed")
    import mavsdk.asyncio.plugins.action  # noqa: F401  (imported once: see the top)
    import mavsdk.asyncio.plugins.offboard  # noqa: F401
    import mavsdk.asyncio.plugins.telemetry  # noqa: F401
    _run_example(pytester, "test_mavsdk_script.py").assert_outcomes(passed=2)


def test_a_test_that_leaves_a_thread_errors_at_teardown(pytester):
    pytester.makepyfile(test_leak="""
        import threading
        ev = threading.Event()

        def test_leaks(swarmfire_fleet):
            threading.Thread(target=ev.wait, name="swarmfire-leak", daemon=True).start()

        def test_after():
            ev.set()
    """)
    result = pytester.runpytest(*_plugin_args(), "-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, errors=1)
    assert "swarmfire fleet teardown left thread swarmfire-leak" in result.stdout.str()


@pytest.mark.slow
def test_under_xdist_the_results_are_the_serial_ones(pytester, tmp_path):
    pytest.importorskip("xdist", reason="pytest-xdist is not installed (the test extra has it)")
    pytester.makepyfile(test_par=f"""
        import json, os
        import pytest

        @pytest.mark.swarmfire(vehicles=2, autopilot="px4,ardupilot")
        @pytest.mark.parametrize("k", range(6))
        def test_flight(swarmfire_fleet, k):
            f = swarmfire_fleet
            g = f.gcs(k % 2)
            g.takeoff(8.0 + k)
            g.goto(30.0 + 5 * k, 10.0, 8.0 + k)
            s = f.state(k % 2)
            out = os.path.join({str(tmp_path)!r}, os.environ.get("RUN", "x"))
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, f"{{k}}.json"), "w") as fh:
                json.dump([f.sim_time_s, s.north_m, s.east_m, s.altitude_m], fh)
    """)
    import os
    results = {}
    for run, extra in (("serial", []), ("xdist", ["-n", "3"])):
        os.environ["RUN"] = run
        try:
            r = pytester.runpytest_subprocess(*_plugin_args(), "-q", "-p", "no:cacheprovider", *extra)
        finally:
            del os.environ["RUN"]
        r.assert_outcomes(passed=6)
        results[run] = {p.name: p.read_text() for p in sorted((tmp_path / run).glob("*.json"))}
    assert len(results["serial"]) == 6 and results["serial"] == results["xdist"]
