"""The swarmfire pytest plugin: simulated vehicles as fixtures (docs/testing.md).

Registered under the ``pytest11`` entry point ``swarmfire`` (pyproject.toml), so an environment
with swarmfire installed has it in every pytest run; ``-p vehicle_sim.testing.plugin`` loads it
where the package is not installed.  It imports nothing heavy until a test asks for a fleet.

Fixtures
    ``swarmfire_fleet``          a started ``Fleet``, closed (and checked for leaks) at teardown;
                                 its keyword arguments from the ``swarmfire`` marker.
    ``swarmfire_fleet_factory``  ``make(**kwargs)`` -> a started ``Fleet``; every fleet made is
                                 closed at teardown.
Marker
    ``@pytest.mark.swarmfire(vehicles=3, autopilot="px4,ardupilot,px4", clock="lockstep",
    process="subprocess", link_faults=True, fires=False, scenario="my.toml", ...)``: the
    ``Fleet`` arguments of the test's ``swarmfire_fleet``.
Options
    ``--swarmfire-process inprocess|subprocess``  where the vehicles run when the marker does not
                                 say (default in process; subprocess: the fork server starts with
                                 the session);
    ``--swarmfire-keep-tlogs``   keep the .tlog files of passing tests too.

Record: every fleet writes one .tlog per vehicle under the test's ``tmp_path`` (swarmfire/...);
a failing test keeps them and its report names them (section "swarmfire tlogs"); a passing
test's are deleted unless ``--swarmfire-keep-tlogs``.  Teardown fails the test if a thread,
socket or process of a fleet is left (``LeakError``).
"""
from __future__ import annotations

import os
import shutil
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


def _start_forkserver() -> None:
    """The fork server's seconds of warm-up (testing.forkserver) on a thread of their own,
    beside the collection or the first tests, rather than in the first subprocess fleet."""
    from vehicle_sim.testing import forkserver
    if forkserver.enabled():
        threading.Thread(target=forkserver.server, name="fork server start", daemon=True).start()


def pytest_sessionstart(session) -> None:
    """Subprocess fleets asked for on the command line: start the fork server now."""
    if session.config.getoption("--swarmfire-process") == "subprocess":
        _start_forkserver()


def pytest_itemcollected(item) -> None:
    """The first collected test whose ``swarmfire`` marker asks for a subprocess fleet: start
    the fork server now, while the rest is collected, not when that test's fixture first needs
    it (nothing is started for a session without one: the plugin loads in every pytest run of
    an environment with swarmfire)."""
    stash = item.config.stash
    if stash.get(_FORKSERVER_ASKED, False):
        return
    if item.config.getoption("--swarmfire-process") == "subprocess":
        stash[_FORKSERVER_ASKED] = True                 # started at the session's start
        return
    marker = item.get_closest_marker(MARKER)
    if marker is not None and marker.kwargs.get("process") == "subprocess":
        stash[_FORKSERVER_ASKED] = True
        _start_forkserver()


def pytest_unconfigure(config) -> None:
    import sys
    fs = sys.modules.get("vehicle_sim.testing.forkserver")
    if fs is not None:              # started by a subprocess fleet of this session
        fs.shutdown()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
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


class _Factory:
    """Makes the fleets of one test, records where they log, closes them all."""

    def __init__(self, request, tmp_path_factory):
        self.request = request
        self.item = request.node
        self.base = tmp_path_factory.mktemp("swarmfire", numbered=True)
        self.fleets: list = []
        self.threads_before = set(threading.enumerate())
        self.item._swarmfire_fleets = self.fleets

    def defaults(self) -> dict:
        marker = self.item.get_closest_marker(MARKER)
        kw = dict(marker.kwargs) if marker is not None else {}
        if "process" not in kw:
            opt = self.request.config.getoption("--swarmfire-process")
            if opt is not None:
                kw["process"] = opt
        return kw

    def make(self, **kwargs):
        from vehicle_sim.testing.fleet import Fleet
        kw = self.defaults() | kwargs
        kw.setdefault("record_dir", self.base / f"fleet{len(self.fleets)}")
        fleet = Fleet(**kw)
        self.fleets.append(fleet)
        return fleet

    def close(self) -> None:
        from vehicle_sim.testing.common import LeakError
        leaks = []
        for f in self.fleets:
            f.close(check=False)
            leaks += f.leaks()
        left = [t for t in threading.enumerate() if t not in self.threads_before
                and t.name.startswith("swarmfire") and t.is_alive()]
        leaks += [f"thread {t.name}" for t in left]
        rep = getattr(self.item, "_swarmfire_rep_call", None)
        failed = rep is None or rep.failed
        if not failed and not self.request.config.getoption("--swarmfire-keep-tlogs"):
            shutil.rmtree(self.base, ignore_errors=True)
        if leaks:
            raise LeakError("swarmfire fleet teardown left " + "; ".join(leaks))


@pytest.fixture
def swarmfire_fleet_factory(request, tmp_path_factory):
    """``make(**Fleet kwargs)``: start a fleet (the ``swarmfire`` marker's arguments are the
    defaults); all are closed and checked at teardown."""
    factory = _Factory(request, tmp_path_factory)
    try:
        yield factory.make
    finally:
        factory.close()


@pytest.fixture
def swarmfire_fleet(swarmfire_fleet_factory):
    """A started ``Fleet`` with the ``swarmfire`` marker's arguments (default: one PX4-flavoured
    vehicle in lockstep, in the default world)."""
    return swarmfire_fleet_factory()
