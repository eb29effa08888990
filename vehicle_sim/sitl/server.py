"""The SITL process core: one world, N vehicle endpoints, one event loop, one clock.

``Sim`` owns the ``World`` (fires + eqs 5-7 for every vehicle), one non-blocking UDP socket per
vehicle and a ``selectors`` loop over all of them.  Every incoming datagram is parsed with that
vehicle's intake and dispatched by message name to the flavour's handlers (the capability
modules: ``modes``, ``commands``, ``params``, ``missions``, ``setpoints``, ``telemetry``, ...);
garbage is dropped and counted.

Clock
    ``speedup=K`` (1 = real time): the world steps one physics step (``physics_dt_s``) every
    ``physics_dt_s / K`` wall seconds; when the loop falls behind it catches up at most
    ``MAX_CATCHUP`` steps, then drops the backlog and counts an overrun.
    ``lockstep=True``: the world steps one planner period (``planner_dt_s``, exactly as the
    in-process runner) only when every vehicle has received LOCKSTEP_TICK for the current tick;
    each vehicle then sends its tick observation (HEARTBEAT, LOCAL_POSITION_NED,
    GLOBAL_POSITION_INT, BATTERY_STATUS, THERMAL_READING, FIRE_REPORTs) and LOCKSTEP_READY.
    While waiting it repeats HEARTBEAT and LOCKSTEP_READY once a wall second.
    ``wait_mission_start=True`` (lockstep only): the world is held at its reset state (fires,
    horizontal vehicle state, sensor-noise stream, sim clock at 0) until a vehicle accepts
    MAV_CMD_MISSION_START; ticks before that (setup ticks) advance only the autopilot layer
    (arming, takeoff, the vertical axis, modes) by one planner period each.  The first tick after
    MISSION_START is the mission's first world step, so mission t = 0 is the in-process reset
    state (lockstep parity with ``mission.link.runner.run_mission``).

docs/sitl.md says the rest: "Clock" (``tick_copies``, seeding), "Fire out and fault injection"
(the ``FIRE j OUT`` STATUSTEXT, ``fail``/``fail_at``) and "Dialect" (``fire_sensing=False``: no
THERMAL_READING, FIRE_REPORT or FIRE_OUT, and the interval and request commands for them
refused as a stock autopilot refuses them).
"""
from __future__ import annotations

import dataclasses
import math
import selectors
import time
from collections import Counter

import numpy as np

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.protocol import (
    AUTOPILOTS, DEFAULT_BASE_PORT, MAX_VEHICLES, load_dialect, mavsdk_url, port_of, pymavlink_url,
    sent_together, sysid_of,
)
from vehicle_sim.protocol.loop import LoopThread, close_registered, datagrams, udp_socket
from vehicle_sim.protocol.intake import LINK_ID_VEHICLE, Signing, is_mavlink1
from vehicle_sim.scenario import Scenario
from vehicle_sim.seam import Commands
from vehicle_sim.scenario.seeding import mission_streams
from vehicle_sim.sitl import (
    ardupilot, flight, gps, modes, px4, reboot, sensing, setpoints, telemetry,
)
from vehicle_sim.sitl import resources as sitl_resources
from vehicle_sim.sitl.flavour import Flavour, autopilots_for
from vehicle_sim.sitl.tcp import TCP_STRIDE, TcpListener
from vehicle_sim.sitl.vehicle import MODE_HOLD, MODE_TAKEOFF, Vehicle
from vehicle_sim.world.core import World

__all__ = ["Sim", "default_start_positions", "fire_out_text", "FIRE_OUT_RE"]

MAX_CATCHUP = 20
MAX_DATAGRAMS_PER_WAKE = 256
MIN_TAKEOFF_ALT_M = 1.0
# Real time: vehicle i's streams are due (i mod steps-per-second) physics steps after vehicle 0's,
# so the 1 Hz messages of N vehicles spread over a second's steps instead of all going out in one
# step (which, with 250 vehicles, took longer than the step period once a second).
STAGGER_STREAMS = True


# STATUSTEXT of a fire the world put out: out time [s] and peak area [m^2] (repr: exact floats,
# so the mission layer's metrics equal the world's).  At most 50 characters (STATUSTEXT).
FIRE_OUT_RE = r"^FIRE (\d+) OUT ([0-9.]+)s peak ([0-9.eE+-]+)m2$"


def fire_out_text(j: int, out_time_s: float, peak_area_m2: float) -> str:
    text = f"FIRE {j} OUT {out_time_s:.3f}s peak {peak_area_m2!r}m2"
    if len(text) > 50:
        text = f"FIRE {j} OUT {out_time_s:.3f}s peak {peak_area_m2:.6g}m2"
    return text


def stagger_streams(v: Vehicle, i: int, dt: float) -> None:
    """Shift vehicle ``i``'s stream phases by ``(i mod 1/dt) * dt`` s: each stream still goes out
    at the first step, then at its own rate from that phase (telemetry.on_step)."""
    k = max(1, int(round(1.0 / dt)))
    phase = (i % k) * dt
    for mid, iv in v.intervals.items():
        if iv > 0:
            v.next_due[mid] = math.fmod(phase, iv) - iv + dt


FLAVOURS = {"px4": px4.FLAVOUR, "ardupilot": ardupilot.FLAVOUR}
assert tuple(FLAVOURS) == AUTOPILOTS


def flavour(name: str) -> Flavour:
    try:
        return FLAVOURS[name]
    except KeyError:
        raise ValueError(f"--autopilot must be one of {', '.join(AUTOPILOTS)}, "
                         f"got {name!r}") from None


def default_start_positions(n: int) -> np.ndarray:
    """Vehicles on the ground near home: a 5 m grid, 16 per row, starting at the home corner."""
    i = np.arange(n)
    return np.stack([5.0 * (i % 16), 5.0 * (i // 16)], axis=1).astype(float)


# our dialect's sensing messages (what a vehicle without fire sensing never sends)
DIALECT_SENSING = ("THERMAL_READING", "FIRE_REPORT", "FIRE_OUT")


class Sim(LoopThread):
    THREAD_NAME = "swarmfire-sim"

    def __init__(self, scenario: Scenario, n_vehicles: int = 1, *, seed: int = 1,
                 speedup: float = 1.0, lockstep: bool = False, bind: str = "127.0.0.1",
                 base_port: int = DEFAULT_BASE_PORT, gcs_out: tuple[str, int] | None = None,
                 start_positions: np.ndarray | None = None, airborne: bool = False, dialect=None,
                 wait_mission_start: bool = False, fail_at: dict[int, float] | None = None,
                 signing_key: bytes | None = None, tick_copies: int = 1, autopilot="px4",
                 fire_sensing: bool = True, tcp_base_port: int | None = None):
        self._check_clock(n_vehicles, speedup, lockstep, wait_mission_start, tick_copies)
        self.tick_copies = int(tick_copies)
        self.fail_at = {int(k): float(t) for k, t in (fail_at or {}).items()}
        for k in self.fail_at:
            if not 0 <= k < n_vehicles:
                raise ValueError(f"--fail: no vehicle {k} (0..{n_vehicles - 1})")
        self.mission_started = not wait_mission_start
        self._start_requested = False
        self._out_announced: set[int] = set()
        self.scenario = scenario
        self.n = int(n_vehicles)
        self.seed = int(seed)
        self.speedup = float(speedup)
        self.lockstep = bool(lockstep)
        self.bind = bind
        self.base_port = int(base_port)
        self.gcs_out = gcs_out
        self.dialect = dialect if dialect is not None else load_dialect()
        self.signing_key = signing_key
        self.mission_physics = PhysicsParams.from_scenario(scenario)
        # Real time / speed-up: step the world every physics step; lockstep: every planner period.
        self.physics = self.mission_physics if lockstep else dataclasses.replace(
            self.mission_physics, planner_dt_s=self.mission_physics.physics_dt_s)
        area = scenario.section("area")
        self.home = (area.float("home_lat_deg", lo=-90, hi=90), area.float("home_lon_deg", lo=-180, hi=180),
                     area.float("home_alt_m"))
        p0 = default_start_positions(self.n) if start_positions is None else \
            np.asarray(start_positions, dtype=float).reshape(self.n, 2)
        for x, y in p0:
            if not self.inside_area(x, y):
                raise ValueError(f"start position ({x}, {y}) is outside the area")
        self.world = World(scenario, self.physics, self.n)
        _, _, rng_sense = mission_streams(self.seed)
        self.obs = self.world.reset(p0, rng_sense)
        self.unix_epoch_s = time.time()
        self.tick = 0
        self.overruns = 0
        self.steps = 0
        # real time: how late each physics step started after its due wall time (``late_steps``:
        # a whole step period or more late, i.e. a missed tick; ``overruns``: backlog dropped)
        self.late_steps = 0
        self.max_step_lag_s = 0.0
        self.vehicles: list[Vehicle] = []
        self._sel = selectors.DefaultSelector()
        super().__init__()
        self.autopilots = autopilots_for(autopilot, self.n)
        # this simulator's own copy of each flavour's handler table (message name -> handler),
        # so a caller may wrap a handler (mission.bench.sitl counts setpoints) without touching
        # the flavour modules or another Sim; ``_handlers`` is the PX4 table
        self.handlers = {ap: dict(flavour(ap).handlers, LOCKSTEP_TICK=self._handle_lockstep_tick)
                         for ap in AUTOPILOTS}
        self._handlers = self.handlers["px4"]
        self.fire_sensing = bool(fire_sensing)
        self.tcp_base_port = None if tcp_base_port is None else int(tcp_base_port)
        if self.tcp_base_port is not None and not \
                0 < self.tcp_base_port <= 65535 - TCP_STRIDE * (self.n - 1):
            raise ValueError(f"--tcp-base-port {tcp_base_port} leaves no room for every vehicle's "
                             f"port (+ {TCP_STRIDE} per vehicle)")
        self.tcp_listeners: list = []
        if not self.fire_sensing:
            self.TICK_OBSERVATION = tuple(m for m in self.TICK_OBSERVATION if m not in DIALECT_SENSING)
        self._open(p0, airborne)

    @staticmethod
    def _check_clock(n_vehicles, speedup, lockstep, wait_mission_start, tick_copies) -> None:
        """The options a Sim cannot run with, each named (ValueError)."""
        if not 1 <= n_vehicles <= MAX_VEHICLES:
            raise ValueError(f"--vehicles must be in 1..{MAX_VEHICLES}, got {n_vehicles}")
        if not (speedup > 0 and math.isfinite(speedup)):
            raise ValueError(f"--speedup must be a positive number, got {speedup}")
        if wait_mission_start and not lockstep:
            raise ValueError("--wait-mission-start needs --lockstep")
        if not 1 <= int(tick_copies) <= 10:
            raise ValueError(f"--tick-copies must be in 1..10, got {tick_copies}")

    # -- set-up ----------------------------------------------------------------------------
    def _open(self, p0: np.ndarray, airborne: bool) -> None:
        try:
            for i in range(self.n):
                sock = udp_socket((self.bind, port_of(i, self.base_port)))
                fl = flavour(self.autopilots[i])
                v = Vehicle(i, sysid_of(i), sock, port_of(i, self.base_port), self.dialect,
                            gcs_out=self.gcs_out, autopilot=fl.name, flavour=fl,
                            answers_mavlink1=fl.answers_mavlink1, tick_copies=self.tick_copies,
                            home_xy=p0[i].copy(), hold_xy=p0[i].copy(),
                            signing=None if self.signing_key is None else
                            Signing(self.signing_key, LINK_ID_VEHICLE))
                v.flavour.boot(self, v, airborne)   # parameters, streams, mode at boot
                if not self.fire_sensing:
                    for d in (v.intervals, v.default_intervals, v.next_due):
                        for mid in telemetry.DIALECT_SENSING_IDS:
                            d.pop(mid, None)
                if STAGGER_STREAMS and not self.lockstep:
                    stagger_streams(v, i, self.physics.physics_dt_s)
                self.vehicles.append(v)
                self._sel.register(sock, selectors.EVENT_READ, v)
                if self.tcp_base_port is not None and v.autopilot == "ardupilot":
                    ls = TcpListener(v, self.bind, self.tcp_base_port + TCP_STRIDE * i)
                    self.tcp_listeners.append(ls)
                    self._sel.register(ls.sock, selectors.EVENT_READ, ls)
        except OSError:
            self.close()
            raise

    def close(self) -> None:
        self.stop()
        for v in self.vehicles:
            for t in list(v.tcp_peers.values()):
                self.tcp_closed(t)
            close_registered(self._sel, v.sock)
        for ls in self.tcp_listeners:
            close_registered(self._sel, ls.sock)
        self.tcp_listeners = []
        self.vehicles = []
        self._sel.close()                   # its epoll descriptor too (idempotent)

    def endpoints(self) -> list[dict]:
        host = self.bind if self.bind not in ("0.0.0.0", "") else "127.0.0.1"
        tcp = {ls.v.instance: ls.port for ls in self.tcp_listeners}
        return [{"instance": v.instance, "sysid": v.sysid, "port": v.port, "autopilot": v.autopilot,
                 "pymavlink": pymavlink_url(v.instance, self.base_port, host),
                 "mavsdk": mavsdk_url(v.instance, self.base_port, host),
                 "tcp": f"tcp:{host}:{tcp[v.instance]}" if v.instance in tcp else None}
                for v in self.vehicles]

    # -- state accessors the capability modules use ------------------------------------------
    @property
    def t(self) -> float:
        return float(self.world.t)

    # sim seconds a rebooting vehicle is silent (sitl.reboot): an assumption of the order of a
    # flight controller's boot to its first HEARTBEAT, not a measured figure; settable
    reboot_boot_s = 3.0

    def time_boot_ms(self, v: Vehicle | None = None) -> int:
        """The world's clock in ms, or vehicle ``v``'s: since its last boot (sitl.reboot)."""
        t = self.world.t - (v.boot_t_s if v is not None else 0.0)
        return int(round(t * 1000.0)) & 0xFFFFFFFF

    def tick_number(self) -> int:
        return self.tick if self.lockstep else 0

    def position(self, v: Vehicle) -> np.ndarray:
        return self.world.p[v.instance]

    def velocity(self, v: Vehicle) -> np.ndarray:
        return self.world.v[v.instance]

    def inside_area(self, x: float, y: float) -> bool:
        return 0.0 <= x <= self.physics.width_m and 0.0 <= y <= self.physics.height_m

    def setpoint_fresh(self, v: Vehicle) -> bool:
        return setpoints.fresh(self, v)

    def battery_fraction(self, v: Vehicle) -> float:
        """State of charge: the world's (issue 14's [battery]); without a [battery] table the
        old SITL-only model, a linear drain over BAT_ENDUR_S of flight time."""
        if self.world.battery_spec is not None:
            return float(self.world.battery_frac[v.instance])
        endurance = v.params["BAT_ENDUR_S"]
        if endurance <= 0:
            return 1.0
        return max(0.0, 1.0 - v.flight_time_s / endurance)

    def water_left_fraction(self, v: Vehicle) -> float:
        """Tank level 0..1: the world's ([water]); without a [water] table the old SITL-only
        SPR_TANK_KG (0: unlimited)."""
        ws = self.world.water_spec
        if ws is not None:
            return max(0.0, float(self.world.water_kg[v.instance]) / ws.tank_capacity_kg)
        tank = v.params["SPR_TANK_KG"]
        if tank <= 0:
            return 1.0
        return max(0.0, 1.0 - float(self.world.water_used_kg[v.instance]) / tank)

    def send_heartbeat(self, v: Vehicle) -> None:
        v.send(v.flavour.heartbeat(v))

    def request_mission_start(self, v: Vehicle) -> None:
        """MAV_CMD_MISSION_START accepted by ``v``: with ``wait_mission_start`` the world's clock
        starts at the next lockstep tick (every vehicle gets the command; the first one counts)."""
        if self.mission_started or self._start_requested:
            return
        self._start_requested = True
        for u in self.vehicles:
            u.statustext(6, f"Mission start: world clock runs from tick {self.tick}")

    def fires_out(self) -> set[int]:
        """The fires the world has put out and announced (simulator truth, for FIRE_OUT)."""
        return self._out_announced

    def fail(self, instance: int) -> None:
        """Fault injection: vehicle ``instance`` stops answering for good (sends and reads
        nothing, leaves the lockstep barrier); the world marks it not alive."""
        v = self.vehicles[instance]
        if v.failed:
            return
        v.statustext(2, "Failure injected: vehicle lost")
        v.failed = True
        v.spray_on = False
        self.world.alive[instance] = False

    # -- actions the capability modules ask for -----------------------------------------------
    def arm(self, v: Vehicle) -> None:
        v.armed = True
        v.landed_since_s = None
        v.home_xy = self.position(v).copy()     # PX4 sets home on arming
        self.world.set_home(v.instance, v.home_xy)  # where the battery failsafe's RTL returns
        v.hold_xy = v.home_xy.copy()
        v.alt_target_m = v.alt_m
        v.statustext(6, v.flavour.armed_text)
        self.send_heartbeat(v)
        telemetry.send_message(self, v, "HOME_POSITION")

    def disarm(self, v: Vehicle, why: str) -> None:
        v.armed = False
        v.spray_on = False
        v.landed_since_s = None
        v.alt_target_m = 0.0
        if v.mode != MODE_HOLD and v.mode != modes.MODE_OFFBOARD:
            v.mode = MODE_HOLD
        v.statustext(6, v.flavour.disarmed_text.format(why=why))
        self.send_heartbeat(v)

    def takeoff(self, v: Vehicle, alt_amsl: float | None) -> int:
        if not v.armed:
            v.statustext(4, "Takeoff denied: disarmed")
            return modes.MAV_RESULT_DENIED
        rel = v.params["MIS_TAKEOFF_ALT"] if alt_amsl is None else alt_amsl - self.home[2]
        if alt_amsl is not None and alt_amsl < self.home[2]:
            rel = alt_amsl          # below home AMSL: taken as relative (MAVProxy's `takeoff 5`)
        if rel < MIN_TAKEOFF_ALT_M:
            v.statustext(4, "Takeoff denied: altitude too low")
            return modes.MAV_RESULT_DENIED
        modes.enter(self, v, MODE_TAKEOFF)
        v.alt_target_m = rel
        return modes.MAV_RESULT_ACCEPTED

    # -- the loop (start / stop / with: LoopThread) ---------------------------------------------
    def run(self, duration_wall_s: float | None = None) -> None:
        wall0 = time.monotonic()
        step_wall = self.physics.physics_dt_s / self.speedup
        next_step = wall0 + step_wall
        next_wall_second = wall0
        while not self._stop.is_set():
            now = time.monotonic()
            if duration_wall_s is not None and now - wall0 >= duration_wall_s:
                break
            timeout = 0.05 if self.lockstep else max(0.0, min(0.05, next_step - now))
            for key, _ in self._sel.select(timeout):
                self._ready(key.data)
            now = time.monotonic()
            wall_second = now >= next_wall_second
            if wall_second:
                next_wall_second = now + 1.0
                self._every_wall_second()
            if self.lockstep:
                if all(v.failed or v.tick_received >= self.tick for v in self.vehicles):
                    self._lockstep_tick()
                for v in self.vehicles if wall_second else ():  # the tick observation again:
                    if v.connected:     # HEARTBEAT, and a LOCKSTEP_READY never without it
                        self._send_tick_observation(v, 1)
                continue
            n = 0
            while now >= next_step and n < MAX_CATCHUP:
                if n:                       # catching up: still read what arrived (setpoints)
                    for key, _ in self._sel.select(0):
                        self._ready(key.data)
                lag = time.monotonic() - next_step
                if lag >= step_wall:
                    self.late_steps += 1
                self.max_step_lag_s = max(self.max_step_lag_s, lag)
                self._physics_step()
                next_step += step_wall
                n += 1
            if now >= next_step:            # still behind: drop the backlog
                self.overruns += 1
                next_step = now + step_wall

    def _ready(self, data) -> None:
        """A readable socket: a vehicle's UDP port, or a TCP listener or connection (sitl.tcp)."""
        if isinstance(data, Vehicle):
            for payload, addr in datagrams(data.sock, MAX_DATAGRAMS_PER_WAKE):
                self._datagram(data, payload, addr)
        else:
            data.on_readable(self)
        for v in self.vehicles if self.tcp_listeners else ():
            while v.tcp_broken:
                self.tcp_closed(v.tcp_broken.pop())

    def tcp_opened(self, peer, now: float) -> None:
        """An accepted TCP connection: a peer of its vehicle at once (ArduPilot streams to it)."""
        v = peer.v
        v.tcp_peers[peer.key] = peer
        v.heard(peer.key, now)
        self._sel.register(peer.conn, selectors.EVENT_READ, peer)
        if self._out_announced:
            self._announce_out_fires(v)

    def tcp_closed(self, peer) -> None:
        v = peer.v
        if v.tcp_peers.pop(peer.key, None) is None:
            return
        v.peers.pop(peer.key, None)
        close_registered(self._sel, peer.conn)

    def _every_wall_second(self) -> None:
        """Signing timestamps kept at the wall clock; refusals reported (STATUSTEXT, rate-limited);
        open TCP connections kept as peers however quiet they are."""
        now = time.monotonic()
        for v in self.vehicles:
            for key in v.tcp_peers:
                v.heard(key, now)
            Signing.refresh(v.mav)
            c = v.intake.counts
            refused = c["unsigned"] + c["bad_signature"] + c["replay"]
            if refused > v.reported_refused:
                v.reported_refused = refused
                v.statustext(4, f"Signing: refused {c['unsigned']} unsigned {c['bad_signature']} "
                                f"badkey {c['replay']} replay")

    def bad_counts(self) -> dict:
        """Frames dropped by every vehicle's intake, by kind (plus handler errors)."""
        total = Counter()
        for v in self.vehicles:
            total.update(v.intake.counts)
            if v.rx_errors:
                total["handler_error"] += v.rx_errors
        return dict(total)

    def _announce_out_fires(self, v: Vehicle) -> None:
        """A new peer (e.g. a restarted mission layer) learns which fires are already out."""
        f = self.world.fires
        for j in sorted(self._out_announced):
            v.statustext(5, fire_out_text(j, float(f.out_time[j]), float(f.peak_area[j])))
        telemetry.send_message(self, v, "FIRE_OUT")

    def _datagram(self, v: Vehicle, data: bytes, addr) -> None:
        if v.failed:
            return
        msgs = v.intake.parse(data)         # drops and counts garbage, MAVLink 1, unsigned...
        v.rx_bad = v.intake.bad
        # lockstep: a datagram that ends with LOCKSTEP_TICK of a tick already flown is a late
        # copy or a repeat; the commands in it are for a period that is over (a late copy could
        # otherwise overwrite a newer setpoint): only its tick is handled (answered)
        stale = self.lockstep and msgs and msgs[-1].get_type() == "LOCKSTEP_TICK" and \
            len(msgs) > 1 and msgs[-1].tick < self.tick
        if stale:
            v.rx_stale += len(msgs) - 1
            msgs = msgs[-1:]
        v.reply_to = addr                   # the answers go to the sender (and --gcs-out)
        try:
            with v.batch():                 # the answers to one datagram go out in one
                self._frames(v, msgs, addr)
        finally:
            v.reply_to = None

    def _frames(self, v: Vehicle, msgs, addr) -> None:
        now = time.monotonic()
        handlers = self.handlers[v.autopilot]
        for m in msgs:
            name = m.get_type()
            if v.booting_until_s is not None and name != "LOCKSTEP_TICK":
                continue                    # rebooting: deaf but to the simulator's clock
            v.rx_packets += 1
            v1 = is_mavlink1(m)             # (accepted on an unsigned link only: the intake)
            v.rx_mavlink1 += v1
            if m.get_srcSystem() == v.sysid:
                v.rx_ignored += 1           # our own system: not handled; but a companion
                if m.get_srcComponent() != 1:   # of this vehicle (another component) is a
                    v.heard(addr, now, v1)      # peer the streams go to, as on a real autopilot
                continue
            if v.heard(addr, now, v1) and self._out_announced:   # every station is served
                self._announce_out_fires(v)
            if getattr(m, "target_system", 0) not in (0, v.sysid) or \
                    getattr(m, "target_component", 0) not in (0, 1):
                v.rx_ignored += 1           # addressed to another system/component
                continue
            handler = handlers.get(name)
            if handler is not None:
                try:
                    handler(self, v, m)
                except Exception as exc:    # a value no handler expected: refuse, keep flying
                    v.rx_errors += 1
                    if name in ("COMMAND_LONG", "COMMAND_INT"):
                        v.send(v.mav.command_ack_encode(m.command, 4, 0, 0, m.get_srcSystem(),
                                                        m.get_srcComponent()))   # FAILED
                    v.statustext(4, f"{name[:20]} refused: {type(exc).__name__}", key="err",
                                 min_interval_s=1.0)

    # -- stepping ----------------------------------------------------------------------------
    def _commands(self, dt: float, substeps: int) -> Commands:
        """The autopilot layer over the next ``dt``: each vehicle's checks and reference, then the
        vertical axis in ``substeps``."""
        n = self.n
        p_ref = np.empty((n, 2))
        v_ff = np.zeros((n, 2))
        spray = np.zeros(n, dtype=bool)
        if self.world.resources_on:
            sitl_resources.before_step(self)   # a vehicle taken back from the battery failsafe
        for v in self.vehicles:
            reboot.step(self, v)               # a reboot's reset and boot (sitl.reboot)
            gps.step(self, v)                  # a lost fix: estimator, failsafe (sitl.gps)
            v.flavour.step_checks(self, v)     # failsafes, geofence
            p_ref[v.instance], v_ff[v.instance], spray[v.instance] = flight.reference(
                self, v, self.world.p[v.instance], dt)
        for v in self.vehicles:
            for _ in range(substeps):
                flight.vertical_step(self, v, dt / substeps, self.physics.lam)
        return Commands(p_ref=p_ref, v_ff=v_ff, spray=spray)

    def _physics_step(self) -> None:
        dt = self.physics.physics_dt_s
        cmd = self._commands(dt, 1)
        self._world_step(cmd)
        seeing = self._seeing_a_fire()
        for v in self.vehicles:
            if v.connected:
                with v.batch():     # this step's frames in one datagram per destination, as
                    if seeing[v.instance]:      # PX4 fills a UDP packet (not one per frame)
                        sensing.announce(self, v)
                    telemetry.on_step(self, v)

    def _world_step(self, cmd: Commands) -> None:
        """One world step, then what it did to tanks, batteries and failsafes mirrored on the
        vehicles (modes, landing, STATUSTEXT: sitl.resources)."""
        before = sitl_resources.snapshot(self) if self.world.resources_on else None
        self.obs = self.world.step(cmd)
        self.steps += 1
        if before is not None:
            sitl_resources.after_step(self, before)
        self._after_world_step()

    def _seeing_a_fire(self) -> np.ndarray:
        """(n,) bool: which vehicles detect a fire now (P > gamma), once for the whole fleet
        rather than a search per vehicle per step (none without fire sensing: nothing said)."""
        if not self.fire_sensing:
            return np.zeros(self.n, dtype=bool)
        return (self.obs.P > self.physics.gamma).any(axis=1)

    def _after_world_step(self) -> None:
        """Fire-out announcements and scheduled failures, after every world step."""
        f = self.world.fires
        for j in np.flatnonzero(~f.burning) if self.fire_sensing else ():
            j = int(j)
            if j in self._out_announced:
                continue
            self._out_announced.add(j)
            text = fire_out_text(j, float(f.out_time[j]), float(f.peak_area[j]))
            for v in self.vehicles:     # said at once, then repeated in the FIRE_OUT stream
                v.statustext(5, text)
                for msg in sensing.fire_out(self, v, (j,)) if v.connected else ():
                    v.send(msg)
        for k, t in self.fail_at.items():
            if self.t >= t - 1e-9 and not self.vehicles[k].failed:
                self.fail(k)

    def _lockstep_tick(self) -> None:
        dt = self.physics.planner_dt_s
        cmd = self._commands(dt, self.physics.substeps)
        setup = not self.mission_started and not self._start_requested
        if not setup:               # a setup tick: the world (and its clock) stays at reset
            self.mission_started = True
            self._world_step(cmd)
        self.tick += 1
        self._tick_extra = ("EXTENDED_SYS_STATE",) if setup or self.world.resources_on else ()
        skip = frozenset(self.TICK_OBSERVATION + self._tick_extra)  # in the tick observation anyway
        seeing = self._seeing_a_fire()
        with self.together():
            for v in self.vehicles:
                if not v.connected:
                    if v.booting_until_s is not None and not v.failed:
                        self._send_tick_observation(v)     # rebooting: READY alone
                    continue
                with v.gcs_batch():         # the other streams due now: one datagram, to the
                    if seeing[v.instance]:  # GCS link (and to a peer that is not a companion)
                        sensing.announce(self, v)
                    telemetry.on_step(self, v, skip=skip)
                self._send_tick_observation(v)

    def together(self):
        """Every vehicle's datagrams sent inside go out at the end, back to back, in order
        (``protocol.sent_together``): the mission layer wakes once for the tick's observations."""
        return sent_together([v.mav.file for v in self.vehicles])

    _tick_extra: tuple = ()
    TICK_OBSERVATION = ("HEARTBEAT", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "BATTERY_STATUS",
                        "THERMAL_READING", "FIRE_REPORT", "FIRE_OUT")

    REPEAT_ANSWER_WALL_S = 0.02

    def _send_tick_observation(self, v: Vehicle, copies: int | None = None) -> None:
        """The tick observation, LOCKSTEP_READY last, packed in one datagram (as PX4 fills a UDP
        packet), ``tick_copies`` times: on a lossy link the whole observation arrives or none of
        it, and one copy of several is enough."""
        if v.booting_until_s is not None:   # rebooting: the clock's answer alone (sitl.reboot)
            v.mav.send(v.mav.lockstep_ready_encode(self.tick, self.time_boot_ms()))
            return
        for _ in range(v.tick_copies if copies is None else copies):
            with v.batch():
                for name in self.TICK_OBSERVATION + self._tick_extra:
                    telemetry.send_message(self, v, name)
                v.send(v.mav.lockstep_ready_encode(self.tick, self.time_boot_ms()))

    def _handle_lockstep_tick(self, sim, v: Vehicle, m) -> None:
        if not self.lockstep:
            v.statustext(4, "LOCKSTEP_TICK ignored: not in lockstep", key="ls", min_interval_s=5)
            return
        if m.tick < self.tick:              # a repeat: its answer was lost; send it again, once
            now = time.monotonic()          # per copy received (copies arriving together: once)
            if now - v.last_repeat_wall < self.REPEAT_ANSWER_WALL_S:
                return
            v.last_repeat_wall = now
            if m.tick == self.tick - 1 and self.tick > 0:
                self._send_tick_observation(v, 1)   # the world has not moved: the same observation
            else:
                v.send(v.mav.lockstep_ready_encode(self.tick, self.time_boot_ms()))
        elif m.tick == self.tick:
            v.tick_received = m.tick
        else:
            v.statustext(4, f"LOCKSTEP_TICK {m.tick} ahead of {self.tick}", key="lsa",
                         min_interval_s=1)
