"""The swarmfire pytest plugin: simulated vehicles as fixtures (docs/testing.md has the table).

Registered under the ``pytest11`` entry point ``swarmfire`` (pyproject.toml); ``-p
vehicle_sim.testing.plugin`` loads it where the package is not installed.  It imports nothing
heavy until a test asks for a fleet.  Each fleet's .tlog files (one per vehicle, under the test's
``tmp_path``) are kept and named in the report of a failing test, deleted for a passing one.
"""
from __future__ import annotations

import os
import shutil
import sys
import threading

import pytest

MARKER = "swarmfire"
_FORKSERVER_ASKED = pytest.StashKey[bool]()

# The simulated vehicles take MAVLink 2 only; pymavlink speaks MAVLink 1 unless MAVLINK20 is set
# before it is first imported, which for a test module is after this plugin loads.
os.environ.setdefault("MAVLINK20", "1")


def pytest_addoption(parser) -> None:
    g = parser.getgroup("swarmfire", "swarmfire simulated vehicles")
    g.addoption("--swarmfire-process", choices=("inprocess", "subprocess"), default=None,
                help="run the fixtures' vehicles in this process (default) or in a child process")
    g.addoption("--swarmfire-keep-tlogs", action="store_true", default=False,
                help="keep the .tlog of every test, not only of the failing ones")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", f"{MARKER}(**fleet_kwargs): arguments of the swarmfire_fleet fixture's Fleet "
                   "(vehicles, autopilot, clock, speedup, process, link_faults, fires, scenario, "
                   "seed, ...; docs/testing.md)")


def _start_forkserver(config) -> None:
    """The fork server's seconds of warm-up (testing.forkserver) on a thread of their own, beside
    the collection or the first tests, rather than in the first subprocess fleet; once."""
    if config.stash.get(_FORKSERVER_ASKED, False):
        return
    config.stash[_FORKSERVER_ASKED] = True
    from vehicle_sim.testing import forkserver
    if forkserver.enabled():
        threading.Thread(target=forkserver.server, name="fork server start", daemon=True).start()


def pytest_sessionstart(session) -> None:
    """Subprocess fleets asked for on the command line: start the fork server now."""
    if session.config.getoption("--swarmfire-process") == "subprocess":
        _start_forkserver(session.config)


def pytest_itemcollected(item) -> None:
    """The first collected test whose ``swarmfire`` marker asks for a subprocess fleet: start the
    fork server now, while the rest is collected (a session without one starts nothing)."""
    marker = item.get_closest_marker(MARKER)
    if marker is not None and marker.kwargs.get("process") == "subprocess":
        _start_forkserver(item.config)


def pytest_unconfigure(config) -> None:
    fs = sys.modules.get("vehicle_sim.testing.forkserver")
    if fs is not None:              # started by a subprocess fleet of this session
        fs.shutdown()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    rep = (yield).get_result()
    setattr(item, f"_swarmfire_rep_{rep.when}", rep)
    fleets = getattr(item, "_swarmfire_fleets", None)
    if rep.failed and fleets:
        lines = []
        for k, f in enumerate(fleets):
            lines.append(f"fleet {k}: {f!r}, sim time {f.sim_time_s:.1f} s")
            lines += [f"  {p}" for p in f.tlog_paths]
            if f.log_path is not None:
                lines.append(f"  simulator output: {f.log_path}")
        lines.append("read with: mavlogdump.py FILE.tlog (pymavlink), or MAVProxy --master FILE")
        rep.sections.append(("swarmfire tlogs", "\n".join(lines)))


@pytest.fixture
def swarmfire_fleet_factory(request, tmp_path_factory):
    """``make(**Fleet kwargs)``: start a fleet (the ``swarmfire`` marker's arguments are the
    defaults); all are closed and checked at teardown."""
    from vehicle_sim.testing.common import LeakError
    item, config = request.node, request.config
    base = tmp_path_factory.mktemp("swarmfire", numbered=True)
    threads_before = set(threading.enumerate())
    marker = item.get_closest_marker(MARKER)
    defaults = dict(marker.kwargs) if marker is not None else {}
    if config.getoption("--swarmfire-process") is not None:
        defaults.setdefault("process", config.getoption("--swarmfire-process"))
    fleets = item._swarmfire_fleets = []

    def make(**kwargs):
        from vehicle_sim.testing.fleet import Fleet
        kw = {"record_dir": base / f"fleet{len(fleets)}"} | defaults | kwargs
        fleets.append(Fleet(**kw))
        return fleets[-1]
    try:
        yield make
    finally:
        leaks = []
        for f in fleets:
            f.close(check=False)
            leaks += f.leaks()
        leaks += [f"thread {t.name}" for t in threading.enumerate() if t not in threads_before
                  and t.name.startswith("swarmfire") and t.is_alive()]
        rep = getattr(item, "_swarmfire_rep_call", None)
        if rep is not None and not rep.failed and not config.getoption("--swarmfire-keep-tlogs"):
            shutil.rmtree(base, ignore_errors=True)
        if leaks:
            raise LeakError("swarmfire fleet teardown left " + "; ".join(leaks))


@pytest.fixture
def swarmfire_fleet(swarmfire_fleet_factory):
    """A started ``Fleet`` with the ``swarmfire`` marker's arguments (default: one PX4-flavoured
    vehicle in lockstep, in the default world)."""
    return swarmfire_fleet_factory()
