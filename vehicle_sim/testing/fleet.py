"""``Fleet``: N simulated vehicles for one test, their clock, their truth, their faults.

A ``vehicle_sim.sitl.Sim`` on a thread of this process or ``python -m vehicle_sim.cli.sim`` in a
child process, on ports from ``testing.ports``, with the harness's ``Driver`` as its
``--gcs-out``; its clock ``"lockstep"`` (one planner period per ``step()``) or ``"realtime"``.
docs/testing.md is the guide.
"""
from __future__ import annotations

import contextlib
import functools
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vehicle_sim.cli.sim import PORT_CLASH
from vehicle_sim.protocol import load_dialect, mavsdk_url, port_of, pymavlink_url, sysid_of
from vehicle_sim.sitl.flavour import autopilots_for
from vehicle_sim.testing.common import (
    DEFAULT_WORLD, Connection, LeakError, VehicleState, WaitTimeout, mode_name,
)
from vehicle_sim.testing.driver import (
    DECODED, DECODED_INPROCESS, ClockError, Driver, robust_parser, split_frames,
)
from vehicle_sim.testing.ports import free_udp_block
from vehicle_sim.testing.tlog import TlogWriter

__all__ = ["Fleet", "CLOCKS", "PROCESSES"]

CLOCKS = ("lockstep", "realtime")
PROCESSES = ("inprocess", "subprocess")
START_WALL_S = 30.0          # bound on a fleet's start (a first numba load is ~2 s of it)
TICK_WALL_S = 60.0           # wall bound on one lockstep tick (every live vehicle answers)
FIRST_TICK_WALL_S = 600.0    # the first: it may wait for a cold numba compile of the world
PORT_TRIES = 20              # blocks tried when another process takes a port of one first


@functools.lru_cache(maxsize=16)
def _load_scenario(path: str, mtime_ns):
    """A scenario file parsed once per process and version of the file (a test suite starts a
    fleet per test; the simulator only reads its scenario)."""
    from vehicle_sim.scenario import load_scenario
    return load_scenario(path)


def _scenario(scenario):
    from vehicle_sim.scenario import Scenario
    if isinstance(scenario, Scenario):
        return scenario
    path = Path(DEFAULT_WORLD if scenario is None else scenario).resolve()
    # (a missing file: load_scenario names the problem)
    return _load_scenario(str(path), path.stat().st_mtime_ns if path.is_file() else None)


class Fleet:
    def __init__(self, vehicles: int = 1, autopilot="px4", *, scenario=None, fires: bool = True,
                 clock: str = "lockstep", speedup: float = 1.0, process: str = "inprocess",
                 link_faults: bool = False, record_dir: str | Path | None = None, seed: int = 1,
                 start_positions=None, airborne: bool = False, fail_at: dict | None = None):
        if clock not in CLOCKS:
            raise ValueError(f"clock must be one of {CLOCKS}, got {clock!r}")
        if process not in PROCESSES:
            raise ValueError(f"process must be one of {PROCESSES}, got {process!r}")
        if not (speedup > 0 and math.isfinite(speedup)):
            raise ValueError(f"speedup must be a positive number, got {speedup}")
        self.n = int(vehicles)
        self.autopilots = autopilots_for(autopilot, self.n)
        self.clock, self.process, self.speedup = clock, process, float(speedup)
        self.lockstep = clock == "lockstep"
        self.seed = int(seed)
        self.dialect = load_dialect()
        self.scenario = _scenario(scenario)
        area, sim_sec = self.scenario.section("area"), self.scenario.section("simulation")
        self.home = (area.float("home_lat_deg"), area.float("home_lon_deg"),
                     area.float("home_alt_m"))
        self.tick_s = sim_sec.float("planner_dt_s" if self.lockstep else "physics_dt_s")
        self.record_dir = None if record_dir is None else Path(record_dir)
        self.sim = self.proxy = None
        self.proc: subprocess.Popen | None = None
        self.driver: Driver | None = None
        self.tlogs: list[TlogWriter] = []
        self.log_path: Path | None = None       # a subprocess fleet's stdout and stderr
        self._gcs: list = []
        self._tick = 0
        self._tick_hooks: list = []
        self._dead: set[int] = set()
        self._owned_sockets: list = []
        self._owned_threads: list = []
        self._closed = False
        options = dict(fire_sensing=fires, start_positions=start_positions, airborne=airborne,
                       fail_at=fail_at or {})
        try:
            self._start(link_faults, options)
        except BaseException:
            self.close(check=False)
            raise

    # -- start -----------------------------------------------------------------------------
    def _start(self, link_faults: bool, options: dict) -> None:
        if self.record_dir is not None:
            self.tlogs = [TlogWriter(self.record_dir / f"vehicle{i}.tlog") for i in range(self.n)]
        inprocess = self.process == "inprocess"
        for attempt in range(PORT_TRIES):
            self.base_port = free_udp_block(self.n)
            self.driver = Driver([port_of(i, self.base_port) for i in range(self.n)], self.dialect,
                                 self.tlogs, reader_thread=not self.lockstep,
                                 decoded=DECODED_INPROCESS if inprocess else DECODED)
            try:
                if inprocess:
                    self._start_inprocess(options)
                else:
                    self._start_subprocess(options)
                self.driver.wait_heard(range(self.n), START_WALL_S, gone=lambda: (
                    self.proc is not None and self.proc.poll() is not None))
                break
            except (OSError, ClockError) as exc:
                # a port of the block was taken between the probe and the bind (another
                # worker): a new block.  A subprocess says so in its log and exits.
                clash = isinstance(exc, OSError) or self._port_clash()
                if attempt == PORT_TRIES - 1 or not clash:
                    raise
                self._stop_vehicles()
                self.driver.close()
        self.front_base = self.base_port
        if link_faults:
            from vehicle_sim.sitl.faults import FaultProxy
            for attempt in range(PORT_TRIES):   # the same race, for the proxy's block
                self.front_base = free_udp_block(self.n)
                try:
                    self.proxy = FaultProxy(self.n, self.base_port, self.front_base,
                                            seed=self.seed, time_scale=self.speedup).start()
                    break
                except OSError:
                    if attempt == PORT_TRIES - 1:
                        raise

    def _port_clash(self) -> bool:
        if self.proc is None or self.proc.poll() is None:     # (a subprocess has a log_path)
            return False
        with contextlib.suppress(OSError):
            return PORT_CLASH in self.log_path.read_text()
        return False

    def _start_inprocess(self, options: dict) -> None:
        from vehicle_sim.sitl import Sim
        self.sim = Sim(self.scenario, self.n, seed=self.seed, speedup=self.speedup,
                       lockstep=self.lockstep, base_port=self.base_port,
                       gcs_out=("127.0.0.1", self.driver.port), autopilot=self.autopilots,
                       dialect=self.dialect, **options)
        if self.tlogs:
            # what each vehicle receives goes to its .tlog too: the frames as the vehicle
            # parsed them, after the fault proxy
            datagram, tlogs = self.sim._datagram, self.tlogs
            parsers = [robust_parser(self.dialect) for _ in range(self.n)]

            def recording(v, data, addr):
                datagram(v, data, addr)
                tlogs[v.instance].write_frames(split_frames(data, parsers[v.instance])[0])
            self.sim._datagram = recording
        self.sim.start()
        self.driver.wake(("127.0.0.1", self.sim.vehicles[0].port))   # its first beat: now

    def _start_subprocess(self, options: dict) -> None:
        if options["start_positions"] is not None or options["airborne"]:
            raise ValueError("start_positions and airborne are in-process options of the testing "
                             "API (swarmfire sim has --start-positions JSON and --airborne)")
        path = getattr(self.scenario, "path", None)
        if not path or not Path(path).is_file():
            raise ValueError("a subprocess fleet needs a scenario file (got a Scenario built in "
                             "memory)")
        cmd = ["--scenario", str(path), "--vehicles", str(self.n),
               "--autopilot", ",".join(self.autopilots), "--seed", str(self.seed),
               "--base-port", str(self.base_port), "--gcs-out", f"127.0.0.1:{self.driver.port}"]
        cmd += ["--lockstep"] if self.lockstep else ["--speedup", repr(self.speedup)]
        if not options["fire_sensing"]:
            cmd.append("--no-fire-sensing")
        for i, t in options["fail_at"].items():
            cmd += ["--fail", f"{int(i)}@{float(t)!r}"]
        log_dir = self.record_dir or Path(tempfile.gettempdir())
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f"swarmfire-sim-{os.getpid()}-{self.base_port}.log"
        from vehicle_sim.testing import forkserver
        if forkserver.enabled():            # forked from a warm parent (testing.forkserver)
            self.proc = forkserver.server().spawn(cmd, str(self.log_path))
            return
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen([sys.executable, "-m", "vehicle_sim.cli.sim", *cmd],
                                         stdin=subprocess.DEVNULL, stdout=log,
                                         stderr=subprocess.STDOUT)

    # -- what a client needs -----------------------------------------------------------------
    def connection(self, instance: int = 0) -> Connection:
        url = pymavlink_url(instance, self.front_base)
        return Connection(instance, sysid_of(instance), port_of(instance, self.front_base),
                          self.autopilots[instance], url, mavsdk_url(instance, self.front_base),
                          url, url)

    @property
    def connections(self) -> list[Connection]:
        return [self.connection(i) for i in range(self.n)]

    def gcs(self, instance: int = 0, **kw):
        """A ground-station link to vehicle ``instance`` with autotest-style helpers
        (``testing.gcs.Gcs``), closed with the fleet."""
        from vehicle_sim.testing.gcs import Gcs
        self._gcs.append(Gcs(self, instance, **kw))
        return self._gcs[-1]

    # -- the clock -------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        if self.sim is not None:
            return self.sim.t
        self.driver.pump()
        return max(self.driver.time_boot_ms) / 1000.0

    def _live(self) -> list[int]:
        if self.sim is not None:
            return [v.instance for v in self.sim.vehicles if not v.failed]
        return [i for i in range(self.n) if i not in self._dead]

    def step(self, n: int = 1) -> float:
        """Lockstep: fly ``n`` planner periods (every live vehicle answers each); the sim time."""
        if not self.lockstep:
            raise ClockError("step() needs clock='lockstep' (this fleet runs in real time)")
        for _ in range(int(n)):
            for hook in list(self._tick_hooks):
                hook()
            live = self._live()
            if not live:
                raise ClockError("step(): every vehicle of the fleet is dead")
            if self.proxy is not None:
                # what a client sent before this tick reaches the vehicles before it, whatever
                # the proxy thread's scheduling (link faults are draws per datagram, not timing)
                self.proxy.settle()
            # the first tick may compile the world's step (numba: tens of CPU seconds on a cold
            # cache, e.g. a first run or a test HOME without ~/.cache); later ticks take ms
            self.driver.tick(self._tick, live,
                             wall_s=FIRST_TICK_WALL_S if self._tick == 0 else TICK_WALL_S)
            self._tick += 1
        return self.sim_time_s

    def advance(self, sim_s: float) -> None:
        """Let ``sim_s`` simulated seconds pass (stepping in lockstep, waiting in real time)."""
        t_end = self.sim_time_s + float(sim_s) - 1e-9
        self.run_until(lambda: self.sim_time_s >= t_end, sim_timeout_s=float(sim_s) + self.tick_s,
                       what=f"{sim_s:g} s of sim time")

    def run_until(self, predicate, sim_timeout_s: float, what: str | None = None, value=None,
                  poll=None):
        """Step (lockstep) or wait (real time) until ``predicate()`` is truthy; return it.
        Fails after ``sim_timeout_s`` simulated seconds with ``what``, the last ``value()`` (or
        the predicate's last result) and the sim time.  ``poll()`` runs before each check.
        The wall-clock backstop is generous, only against a hang."""
        t0 = self.sim_time_s
        per_sim_s = 0.2 / self.tick_s if self.lockstep else 3.0 / self.speedup
        wall_end = time.monotonic() + 30.0 + per_sim_s * sim_timeout_s
        while True:
            if poll is not None:
                poll()
            r = predicate()
            if r:
                return r
            now_t = self.sim_time_s
            if now_t - t0 > sim_timeout_s or time.monotonic() > wall_end:
                last = value() if value is not None else r
                raise WaitTimeout(
                    f"timed out after {now_t - t0:.1f} s of sim time (limit {sim_timeout_s:g} s) "
                    f"waiting for {what or getattr(predicate, '__name__', 'predicate')}; "
                    f"last value {last!r}; sim time {now_t:.1f} s")
            if self.lockstep:
                self.step(1)
            else:
                time.sleep(0.005)

    def on_tick(self, hook) -> None:
        """Call ``hook()`` before each lockstep tick (a GCS link's heartbeats)."""
        self._tick_hooks.append(hook)

    # -- the truth -------------------------------------------------------------------------
    def state(self, instance: int = 0) -> VehicleState:
        if self.sim is None:
            return self._state_telemetry(instance)
        sim, v = self.sim, self._vehicle(instance)
        p, vel = sim.position(v), sim.velocity(v)
        custom = v.ap_mode if v.autopilot == "ardupilot" else v.mode
        return VehicleState(instance, v.autopilot, sim.t, float(p[1]), float(p[0]),
                            float(v.alt_m), float(vel[1]), float(vel[0]), float(v.vz_mps),
                            mode_name(v.autopilot, custom), int(custom), bool(v.armed),
                            float(sim.battery_fraction(v)), float(sim.water_left_fraction(v)),
                            bool(v.spray_on), not v.failed)

    def _state_telemetry(self, i: int) -> VehicleState:
        self.driver.pump()
        hb, lp = self.driver.last[i].get("HEARTBEAT"), self.driver.last[i].get("LOCAL_POSITION_NED")
        ap = self.autopilots[i]
        custom = hb.custom_mode if hb is not None else 0
        packs = self.driver.batteries[i]      # BATTERY_STATUS by id: 0 battery, 1 water tank
        b, w = packs.get(0), packs.get(1)
        batt = b.battery_remaining / 100.0 if b is not None and b.battery_remaining >= 0 else math.nan
        water = w.battery_remaining / 100.0 if w is not None and w.battery_remaining >= 0 else None
        pos_vel = (lp.x, lp.y, -lp.z, lp.vx, lp.vy, -lp.vz) if lp else (math.nan,) * 6
        return VehicleState(i, ap, self.driver.time_boot_ms[i] / 1000.0, *pos_vel,
                            mode_name(ap, custom), int(custom),
                            bool(hb is not None and hb.base_mode & 128), batt, water, None,
                            i not in self._dead)

    # -- faults ----------------------------------------------------------------------------
    def _vehicle(self, instance: int):
        return next(v for v in self.sim.vehicles if v.instance == instance)

    def _inprocess(self, what: str, hint: str = ""):
        """The simulator, which ``what`` needs (an in-process fleet)."""
        if self.sim is None:
            raise ValueError(f"{what} needs process='inprocess'{hint}")
        return self.sim

    def link_fault(self, instance: int, direction: str = "both", **spec) -> None:
        """Faults on vehicle ``instance``'s link from now on (``FaultSpec`` fields: loss,
        delay_ms, jitter_ms, duplicate, reorder, reorder_ms); ``direction``: "up" (client to
        vehicle), "down" (vehicle to client) or "both".  No fields: a clean link again."""
        from vehicle_sim.sitl.faults import DOWN_MISSION, UP_MISSION, FaultSpec
        if self.proxy is None:
            raise ValueError("link faults need the fault proxy: start the fleet with "
                             "link_faults=True (marker swarmfire(link_faults=True))")
        dirs = {"up": (UP_MISSION,), "down": (DOWN_MISSION,), "both": (UP_MISSION, DOWN_MISSION)}
        if direction not in dirs:
            raise ValueError(f"direction must be 'up', 'down' or 'both', got {direction!r}")
        self.proxy.set_fault(instance, FaultSpec(**spec), dirs[direction])

    def partition(self, instance: int, direction: str = "both") -> None:
        """Cut vehicle ``instance``'s link (every datagram lost) in ``direction``."""
        self.link_fault(instance, direction, loss=1.0)

    def heal(self, instance: int) -> None:
        self.link_fault(instance, "both")

    def kill(self, instance: int) -> None:
        """Vehicle ``instance`` stops for good, as if it fell out of the sky (``Sim.fail``)."""
        self._inprocess("kill()", " (a subprocess fleet schedules it at start: "
                        "fail_at={instance: sim_s})").fail(instance)
        self._dead.add(instance)

    def reboot(self, instance: int, sim_timeout_s: float = 30.0, want_result: int | None = 0):
        """Reboot vehicle ``instance`` as a ground station does (``Gcs.reboot``, from a link of its
        own, system 254); the COMMAND_ACK once it is back.  Armed, PX4 answers DENIED and
        ArduPilot FAILED (``want_result=None``: no assertion).  docs/testing.md, "Reboot"."""
        from vehicle_sim.testing.gcs import Gcs
        g = Gcs(self, instance, sysid=254, component=190)
        try:
            return g.reboot(sim_timeout_s, want_result)
        finally:
            self._owned_sockets.append(g.sock)
            g.close()

    def gps_loss(self, instance: int, on: bool = True) -> None:
        """Vehicle ``instance``'s GPS loses its fix now (``on``), or has it back (``on=False``);
        ``state(i)`` stays the truth (sitl.gps; docs/testing.md, "GPS loss")."""
        sim = self._inprocess("gps_loss()")
        from vehicle_sim.sitl import gps
        gps.set_lost(sim, self._vehicle(instance), bool(on))

    def set_battery(self, instance: int, frac: float) -> None:
        """Set vehicle ``instance``'s state of charge (0..1) now: below the scenario's
        ``[battery] low_frac`` / ``critical_frac`` the world's failsafe fires on the next step."""
        w = self._inprocess("set_battery()").world
        if w.battery_spec is None:
            raise ValueError("set_battery(): the scenario has no [battery] table")
        if not 0.0 <= frac <= 1.0:
            raise ValueError(f"battery fraction must be in [0, 1], got {frac}")
        w.battery_j[instance] = float(frac) * w.battery_spec.capacity_j

    # -- teardown --------------------------------------------------------------------------
    def _own(self, sockets, *threads) -> None:
        """What ``leaks()`` checks once it is closed."""
        self._owned_sockets += sockets
        self._owned_threads += [t for t in threads if t is not None]

    def _stop_vehicles(self) -> None:
        if self.sim is not None:
            self._own([v.sock for v in self.sim.vehicles], self.sim._thread)
            if self.sim._thread is not None:
                self.sim._stop.set()            # the loop stops at its next wake-up: now
                self.driver.wake(("127.0.0.1", self.sim.vehicles[0].port))
            self.sim.close()                    # its sockets and its selector (an epoll fd)
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)

    def close(self, check: bool = True) -> None:
        """Stop everything; with ``check``, raise ``LeakError`` if anything is left."""
        if self._closed:
            return
        self._closed = True
        for g in self._gcs:
            self._own([g.sock], *g.threads)
            g.close()
        if self.proxy is not None:
            self._own([k.fileobj for k in self.proxy._sel.get_map().values()], self.proxy._thread)
            self.proxy.close()
        self._stop_vehicles()
        if self.driver is not None:
            self._own([self.driver.sock], self.driver._thread)
            self.driver.close()
        for t in self.tlogs:
            t.close()
        if check:
            leaks = self.leaks()
            if leaks:
                raise LeakError("the fleet left " + "; ".join(leaks))

    def leaks(self) -> list[str]:
        """What of this fleet is still alive (nothing after ``close``)."""
        out = [f"thread {t.name}" for t in self._owned_threads if t.is_alive()]
        out += [f"socket {s!r}" for s in self._owned_sockets if s.fileno() != -1]
        if self.proc is not None and self.proc.poll() is None:
            out.append(f"process {self.proc.pid}")
        return out

    @property
    def tlog_paths(self) -> list[Path]:
        return [t.path for t in self.tlogs]

    def __enter__(self) -> "Fleet":
        return self

    def __exit__(self, *exc) -> None:
        self.close(check=exc[0] is None)

    def __repr__(self) -> str:
        return (f"Fleet({self.n} x {','.join(sorted(set(self.autopilots)))}, {self.clock}, "
                f"{self.process}, base port {self.base_port})")
