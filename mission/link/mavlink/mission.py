"""One mission flown over MAVLink: set-up, the planner loop (lockstep or real time), metrics.

The planner is exactly the in-process one (``mission.link.runner.MissionSetup``); only the link
differs.  See docs/mission_layer.md for the sequence diagrams, rates and timeouts.

Set-up (standard MAVLink only)
    1. HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER) to every vehicle once a wall second until each has
       answered with its own HEARTBEAT (``connect_timeout_s``); its ``autopilot`` field picks how
       the vehicle is flown (``autopilot.Conventions``: PX4 in OFFBOARD, ArduCopter in GUIDED,
       whose differences (GUIDED before arming, NAV_TAKEOFF above home, streams and GCS-failsafe
       parameters asked first, LOITER at the end) are not repeated in the steps below).
    2. Health: REQUEST_MESSAGE SYS_STATUS; gyro, accel, mag, GPS present+enabled+healthy and the
       pre-arm check bit.
    3. Vehicles not already flying at the search altitude: COMPONENT_ARM_DISARM, then
       NAV_TAKEOFF to home_alt_m + flight altitude (AMSL); wait until each is back in Hold
       (PX4: AUTO.LOITER) at altitude.  Horizontal state is untouched (vertical climb).
    4. Setpoints (hold where it is, at altitude) streaming, then DO_SET_MODE (1|128, 6, 0):
       OFFBOARD; wait for the HEARTBEAT to say so.
    5. Lockstep: MAV_CMD_MISSION_START (300): a simulator started with ``--wait-mission-start``
       starts its world clock at the next tick, so mission t = 0 is the reset state.
    6. Snapshot: REQUEST_MESSAGE FIRE_REPORT, LOCAL_POSITION_NED, THERMAL_READING: the t = 0
       observation (LOCAL_POSITION_NED only for a vehicle flown on standard messages: a real
       autopilot without our dialect, docs/mission_layer.md "Without our dialect").

Loop (lockstep): observation of tick N -> ``planner.step`` -> SET_POSITION_TARGET_LOCAL_NED
(and DO_SET_ACTUATOR on a spray change) to every vehicle -> LOCKSTEP_TICK(N) to every vehicle ->
wait for LOCKSTEP_READY(N+1) from every vehicle still alive.  Loop (real time): the planner runs
whenever the vehicles' clock (time_boot_ms) passes the next planner period; between planner ticks
the latest setpoints are re-sent every ``setpoint_interval_s`` sim seconds.

In real time the planner steps in a worker thread, warmed during the set-up (``planning``), so
the setpoint stream never waits for it (PX4's offboard-loss timeout runs on the sped-up clock).

The end, whatever ends it (the cap, every fire out, an error, SIGINT/SIGTERM): every sprayer
off, confirmed by its COMMAND_ACK, then Hold (``safe_stop``).

Liveness: a vehicle with no HEARTBEAT for ``heartbeat_timeout_s`` wall seconds (3 s, MAVSDK's
rule) is lost for the rest of the mission: ``Observation.alive`` is False for it and the planner
carries on with the rest.

Metrics, as ``mission.link.runner`` computes them: a fire's detection time is the first planner tick
at which any vehicle reports P > gamma for it (real time: the first such report's own time, not
before the mission's start, as a ground station dates it too); its out time and peak area are what the
simulator's ``FIRE j OUT <t>s peak <A>m2`` STATUSTEXT says (the world's own values); the mission
ends at the first tick with every fire out, or at the time cap.
"""
from __future__ import annotations

import math
import re
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from mission.link.mavlink.announce import PHASE_OF_ROLE, PhaseAnnouncer
from mission.link.mavlink.autopilot import ARDUPILOT, PX4
from mission.link.mavlink.fleet import MISSION_COMPID, Fleet, VehicleLink
from mission.link.mavlink.planning import PlannerWorker
from mission.link.mavlink.safe_stop import safe_stop
from mission.link.runner import FireResult, MissionResult, MissionSetup, repulsion_totals
from mission.planner.protocol import PlannerError
from vehicle_sim.protocol import (
    DEFAULT_BASE_PORT, FIRE_FLAG_DETECTED, MISSION_SYSID, MSG_FIRE_REPORT, MSG_THERMAL_READING,
    Px4Mode, load_dialect, px4_custom_mode,
)
from vehicle_sim.seam import Observation, wire_commands

__all__ = ["LinkConfig", "LinkError", "MavlinkMission", "fly", "TYPE_MASK_POS_VEL",
           "FIRE_OUT_PATTERN"]

# MAVLink ids used (standard common.xml)
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_ACTUATOR = 187
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MSG_HEARTBEAT = 0
MAV_DATA_STREAM_EXTENDED_STATUS, MAV_DATA_STREAM_POSITION, MAV_DATA_STREAM_EXTRA3 = 2, 6, 12
MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16 = 2, 4
# the standard fallback of a companion computer's temperature detector (docs/mission_layer.md)
NAMED_TEMP, NAMED_DTDT = "SF_TEMP", "SF_DTDT"
MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE = 1, 32, 245
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
_ANY_RESULT = tuple(range(256))     # _commands(ok=...): every ACK result accepted (checked after)
MAV_FRAME_LOCAL_NED = 1
# type_mask bits mean ignore: acceleration (0x1C0), yaw (0x400), yaw rate (0x800) ignored;
# position x, y, z and velocity vx, vy, vz used (vz = 0).  0x0DC0, ArduPilot's "position +
# velocity"; PX4 takes it too.
TYPE_MASK_POS_VEL = 0x0DC0
HEALTH_BITS = 0x1 | 0x2 | 0x4 | 0x20          # gyro, accel, mag, GPS (what MAVSDK's health_all_ok needs)
PREARM_BIT = 0x10000000
MODE_OFFBOARD = px4_custom_mode(Px4Mode.MAIN_OFFBOARD)
LANDED_ON_GROUND = 1                  # MAV_LANDED_STATE_ON_GROUND
BATTERY_MODE_HOT_SWAP = 2             # MAV_BATTERY_MODE_HOT_SWAP: the battery swap at a base
CHARGE_STATE_CHARGING = 7             # MAV_BATTERY_CHARGE_STATE_CHARGING: the tank refilling
MODE_HOLD = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER)
FIRE_OUT_PATTERN = re.compile(r"^FIRE (\d+) OUT ([0-9.]+)s peak ([0-9.eE+-]+)m2$")


class LinkError(RuntimeError):
    pass


@dataclass
class LinkConfig:
    base_port: int = DEFAULT_BASE_PORT
    host: str = "127.0.0.1"
    lockstep: bool = False
    gcs: tuple[str, int] | None = None       # where to announce swarm phases (NAMED_VALUE_INT)
    heartbeat_timeout_s: float = 3.0         # wall s without HEARTBEAT: vehicle lost
    connect_timeout_s: float = 15.0          # wall s for every vehicle's first HEARTBEAT
    command_timeout_s: float = 0.5           # wall s per COMMAND_LONG try (MAVSDK: 3 x 0.5 s)
    command_retries: int = 3
    setup_timeout_s: float = 60.0            # wall s for health, takeoff and offboard
    takeoff_timeout_sim_s: float = 180.0     # sim s for the climb
    setpoint_interval_s: float = 0.2         # real time: re-send setpoints every 0.2 sim s (5 Hz)
    report_fresh_s: float = 1.5              # real time: a FIRE_REPORT counts this many sim s
    linger_s: float = 5.0                    # sim s flown after the end (a GCS sees fires silent)
    time_cap_s: float | None = None          # default: the scenario's [mission] time_cap_s
    wall_timeout_s: float | None = None      # give up (not completed) after this many wall s
    verbose: bool = True
    signing_key: bytes | None = None         # MAVLink 2 signing on every frame sent and received
    tick_resend_s: float = 1.0               # lockstep: repeat tick (+ setpoint) after this many wall s
    tick_copies: int = 1                     # lockstep: datagrams (setpoint + tick) per attempt
    lost_after_ticks: int = 0                # lockstep: lost after this many unanswered tick
    #                                          attempts in a row (0: heartbeat_timeout_s / tick_resend_s)
    stall_timeout_s: float = 60.0            # lockstep: nothing from any vehicle this long: all lost
    spray_resend_s: float = 0.25             # wall s between re-sends of an un-ACKed sprayer command
    sensor_rate_hz: float | None = None      # real time: ask for FIRE_REPORT/THERMAL_READING at this
    #                                          rate (SET_MESSAGE_INTERVAL); None: the vehicle's 1 Hz
    resume_every_s: float = 1.0              # wall s between OFFBOARD re-requests to a vehicle in Hold
    progress_every_s: float = 60.0           # sim s between "progress" lines on stderr (0: none)
    sensors: str = "auto"                    # "auto": our dialect's THERMAL_READING/FIRE_REPORT
    #                                          where a vehicle gives them, else the standard fallback;
    #                                          "standard": only what any autopilot could send
    stream_rate_hz: float = 10.0             # ArduPilot, real time: LOCAL_POSITION_NED etc. asked
    #                                          at this rate (ArduPilot's autotest uses 10 Hz)
    autopilots: tuple | None = None          # expected per vehicle ("px4"/"ardupilot"), checked
    #                                          against each HEARTBEAT; None: whatever each says


class _Progress:
    """Progress of a long flight: a tqdm bar (sim time against the cap, with an ETA) on a
    terminal, else a machine-readable line every ``progress_every_s`` sim seconds,
    ``swarmfire mission: progress T CAP FIRES_OUT N_F``, that ``swarmfire sitl`` turns into its own
    bar.  Quiet with ``--quiet``."""

    def __init__(self, cfg: LinkConfig, t0: float, cap: float, n_f: int):
        self.cfg, self.t0, self.cap, self.n_f = cfg, t0, cap, n_f
        self.bar = None
        self.next_line = t0
        if cfg.verbose and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=round(cap), unit="sim-s", desc="mission", dynamic_ncols=True)

    def update(self, t: float, metrics) -> None:
        out = int(np.sum(np.isfinite(metrics.out_time)))
        if self.bar is not None:
            self.bar.n = min(round(t - self.t0), self.bar.total)
            self.bar.set_postfix_str(f"fires out {out}/{self.n_f}", refresh=True)
        elif self.cfg.verbose and self.cfg.progress_every_s > 0 and t >= self.next_line:
            print(f"swarmfire mission: progress {t - self.t0:.0f} {self.cap:.0f} {out} {self.n_f}",
                  file=sys.stderr, flush=True)
            self.next_line = t + self.cfg.progress_every_s

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _log(cfg: LinkConfig, text: str) -> None:
    if cfg.verbose:
        print(f"swarmfire mission: {text}", file=sys.stderr, flush=True)


@dataclass
class _Metrics:
    n_f: int
    detect: np.ndarray = field(init=False)
    out_time: np.ndarray = field(init=False)
    peak: np.ndarray = field(init=False)

    def __post_init__(self):
        self.detect = np.full(self.n_f, np.nan)
        self.out_time = np.full(self.n_f, np.nan)
        self.peak = np.full(self.n_f, np.nan)
        self.seen_area = np.zeros(self.n_f)     # largest pi a b a vehicle reported (burning fires)

    @property
    def all_out(self) -> bool:
        return bool(np.all(np.isfinite(self.out_time)))


class MavlinkMission:
    def __init__(self, setup: MissionSetup, cfg: LinkConfig, dialect=None):
        self.setup = setup
        self.cfg = cfg
        self.physics = setup.physics
        self.dialect = dialect if dialect is not None else load_dialect()
        # the planner the in-process runner flies (its step: the compiled tick)
        self.planner, self.p0, _ = setup.start()
        # real time: the step in a worker thread, the setpoint stream never waits for it
        self.worker = PlannerWorker(self.planner, threaded=not cfg.lockstep)
        self.n = int(self.p0.shape[0])
        scn = setup.scenario
        self.resources_on = scn.water is not None or scn.battery is not None
        self.refills = np.zeros(self.n, dtype=np.int64)      # "Refill complete" per vehicle
        self.swaps = np.zeros(self.n, dtype=np.int64)        # "Battery swap complete"
        self.failsafes = np.zeros(self.n, dtype=np.int64)    # docked 3 entered
        self.docked = np.zeros(self.n, dtype=np.int8)
        self.n_f = setup.scenario.n_fires
        self.alt_m = float(self.physics.altitude_m)
        self.home_alt_m = setup.scenario.section("area").float("home_alt_m")
        self.m = _Metrics(self.n_f)
        if cfg.sensors not in ("auto", "standard"):
            raise ValueError(f"sensors must be 'auto' or 'standard', got {cfg.sensors!r}")
        self.fleet = Fleet(self.n, self.dialect, cfg.base_port, cfg.host, on_text=self._on_text,
                           signing_key=cfg.signing_key, on_fire_out=self._on_fire_out,
                           standard_only=cfg.sensors == "standard")
        # vehicles that give our dialect's sensor messages (THERMAL_READING, FIRE_REPORT); the
        # others are flown on the standard fallback (NAMED_VALUE_FLOAT or nothing)
        self.dialect_sensors: set[int] = set(range(self.n)) if cfg.sensors == "auto" else set()
        self.announcer = PhaseAnnouncer(self.dialect, self.n, cfg.gcs, self.fleet.signing) \
            if cfg.gcs else None
        self._mission_on = False      # between MISSION_START and the end (resource counts)
        self._totals: dict | None = None   # issue 14's totals at the end of the mission
        self._resume = False          # in the mission loop: bring vehicles found in Hold back
        self._resume_sent: dict[int, float] = {}
        self.resumed: dict[int, int] = {}     # vehicle -> OFFBOARD re-requests sent
        self.tick = 0                 # lockstep: the simulator's current tick
        self.ticks = 0                # planner ticks flown
        self.spray = np.zeros(self.n, dtype=bool)
        self.cmd = None
        self._last_beat = -math.inf
        self._wall0 = time.monotonic()
        self.lost_at: dict[int, float] = {}
        self.t = 0.0
        self.t_start = 0.0            # the mission's start (sim s), once set up
        self._stream = None           # (p_ref, v_ff) re-sent between planner ticks in real time
        self._last_sp = (-math.inf, -math.inf)
        self._spray_pending: dict[int, float] = {}   # vehicle -> wall time its sprayer command went
        self.spray_resends = 0
        self.ticks_repeated = 0       # lockstep: tick attempts after the first
        self.fire_out_via: dict[int, str] = {}       # fire -> "FIRE_OUT" or "STATUSTEXT" (first)
        self._lost_after = cfg.lost_after_ticks if cfg.lost_after_ticks > 0 else \
            max(2, math.ceil(cfg.heartbeat_timeout_s / cfg.tick_resend_s - 1e-9))

    # -- helpers ---------------------------------------------------------------------------
    def close(self) -> None:
        self.worker.close()
        self.fleet.close()
        if self.announcer is not None:
            self.announcer.close()

    def _on_text(self, link: VehicleLink, text: str) -> None:
        if self.resources_on and self._mission_on:
            if text == "Refill complete":
                self.refills[link.instance] += 1
            elif text == "Battery swap complete":
                self.swaps[link.instance] += 1
        mt = FIRE_OUT_PATTERN.match(text)
        if mt is None:
            return
        self._fire_out(link, int(mt.group(1)), float(mt.group(2)), float(mt.group(3)), "STATUSTEXT")

    def _on_fire_out(self, link: VehicleLink, j: int, out_time_ms: int, peak: float) -> None:
        self._fire_out(link, j, out_time_ms / 1000.0, peak, "FIRE_OUT")

    def _fire_out(self, link: VehicleLink, j: int, out_s: float, peak: float, via: str) -> None:
        """The simulator's truth that fire j is out (STATUSTEXT ``FIRE j OUT`` once, FIRE_OUT at
        once and then periodically): idempotent, the first copy counts (they all carry the same
        values)."""
        if 0 <= j < self.n_f and not np.isfinite(self.m.out_time[j]) and math.isfinite(peak):
            self.m.out_time[j] = self._snap(out_s)
            self.m.peak[j] = peak
            self.fire_out_via[j] = via
            _log(self.cfg, f"fire {j} out at {self.m.out_time[j]:.1f} s (sysid {link.sysid}, {via})")

    def _snap(self, t_s: float) -> float:
        """A sim time on the world's physics-step grid, computed as the world computes it."""
        dt = self.physics.physics_dt_s
        return round(t_s / dt) * dt

    def _alive(self) -> list[VehicleLink]:
        return [l for l in self.fleet if not l.lost]

    def _poll(self, timeout: float) -> None:
        self.fleet.poll(timeout)
        now = time.monotonic()
        if now - self._last_beat >= 1.0:
            self._last_beat = now
            self.fleet.refresh_signing()
            for link in self.fleet:
                self.fleet.heartbeat(link)
        if self._resume:
            self._bring_back(now)
        for link in self.fleet if not self.cfg.lockstep else ():   # lockstep: in ticks (below)
            if not link.lost and link.last_heartbeat_wall is not None and \
                    now - link.last_heartbeat_wall > self.cfg.heartbeat_timeout_s:
                link.lost = True
                self.lost_at[link.instance] = self._sim_time()
                _log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) lost: no HEARTBEAT "
                               f"for {self.cfg.heartbeat_timeout_s:g} s; flying on with "
                               f"{len(self._alive())}")
        if not self.cfg.lockstep:
            self._resend()
        if self.cfg.wall_timeout_s is not None and now - self._wall0 > self.cfg.wall_timeout_s:
            raise LinkError(f"wall-time limit of {self.cfg.wall_timeout_s:g} s reached")

    def _bring_back(self, now: float) -> None:
        """A living vehicle that left OFFBOARD in flight (PX4's setpoint-loss failsafe puts it in
        Hold: a lossy link, a mission layer restarted) gets its setpoints re-sent and DO_SET_MODE
        OFFBOARD again, at most once per ``resume_every_s`` wall seconds.  Its ACK is not waited
        for: the next HEARTBEAT shows whether it worked."""
        for link in self._alive():
            if not link.conv.resume_mission_mode:   # ArduCopter: left GUIDED by someone's decision
                continue
            if link.custom_mode in (None, link.conv.mission_mode) or not link.armed or \
                    link.altitude_m < 1.0:
                continue
            if link.custom_mode in link.conv.battery_failsafe_modes:
                continue                 # the battery failsafe's RTL / LAND: docked = 3, left alone
            if now - self._resume_sent.get(link.instance, -math.inf) < self.cfg.resume_every_s:
                continue
            self._resume_sent[link.instance] = now
            self.resumed[link.instance] = self.resumed.get(link.instance, 0) + 1
            if self._stream is not None:
                p_ref, v_ff = self._stream
                self._setpoint(link, p_ref[link.instance], v_ff[link.instance])
            self.fleet.command(link, MAV_CMD_DO_SET_MODE, *link.conv.mission_mode_set)
            _log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) in "
                           f"{'Hold' if link.custom_mode == MODE_HOLD else link.custom_mode}: "
                           "re-entering OFFBOARD")

    def _wait(self, cond, wall_s: float, what: str, every=None, every_s: float = 0.5,
              pending=None) -> None:
        """Poll until ``cond()``; ``every()`` is called each ``every_s`` wall seconds (a request
        repeated on a lossy link: an ACK does not mean the requested message arrived).  On
        timeout the error names the vehicles ``pending()`` still lists (evaluated then: only
        those that did not answer)."""
        deadline = time.monotonic() + wall_s
        next_every = time.monotonic() + every_s
        while not cond():
            now = time.monotonic()
            if now > deadline:
                left = "" if pending is None else f": missing vehicle(s) {pending()}"
                raise LinkError(f"timed out after {wall_s:g} s waiting for {what}{left}")
            if every is not None and now >= next_every:
                every()
                next_every = now + every_s
            self._poll(0.02)

    def _commands(self, links, command: int, *params: float, what: str, ok=(MAV_RESULT_ACCEPTED,)):
        """COMMAND_LONG to every link, each retried until its COMMAND_ACK (MAVSDK's 3 x 0.5 s)."""
        links = list(links)
        for link in links:
            self.fleet.command(link, command, *params)
        for attempt in range(self.cfg.command_retries):
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and any(command not in l.acks for l in links):
                self._poll(0.01)
            missing = [l for l in links if command not in l.acks]
            if not missing:
                break
            for link in missing:
                self.fleet.command(link, command, *params)
        bad = {l.instance: l.acks.get(command) for l in links if l.acks.get(command) not in ok}
        if bad:
            raise LinkError(f"{what} failed (vehicle: MAV_RESULT, None = no ACK): {bad}")

    # -- lockstep --------------------------------------------------------------------------
    def _send_tick(self, link: VehicleLink, n: int) -> None:
        """One attempt at tick ``n`` for one vehicle: ``tick_copies`` datagrams, each carrying the
        un-ACKed sprayer command, the setpoint and LOCKSTEP_TICK(n), in that order (one datagram
        keeps them together: if the tick arrives, so did its commands)."""
        alive = not link.lost
        for _ in range(self.cfg.tick_copies):
            with self.fleet.batch(link):
                if alive and link.instance in self._spray_pending:
                    self._spray_command(link)
                if alive and self._stream is not None:
                    p_ref, v_ff = self._stream
                    self._setpoint(link, p_ref[link.instance], v_ff[link.instance])
                link.mav.lockstep_tick_send(link.sysid, 1, n)

    def _lockstep_advance(self) -> None:
        """LOCKSTEP_TICK(N) (with the period's commands) to every vehicle, then wait for
        LOCKSTEP_READY(N+1) from every vehicle still alive, repeating the attempt to those that
        have not answered every ``tick_resend_s``.  Liveness is counted in attempts: a vehicle
        that answers nothing over ``lost_after_ticks`` attempts in a row is lost (unless nothing
        comes from any vehicle: then the simulator, or this host, stalls)."""
        n = self.tick
        self._settle_spray()
        with self.fleet.together():  # one burst: the simulator wakes once for all vehicles
            for link in self.fleet:  # lost ones too: harmless if dead, unblocks the sim if slow
                self._send_tick(link, n)
        iv = self.cfg.tick_resend_s
        attempt = time.monotonic()
        resend = attempt + iv
        while any(l.ready_tick < n + 1 for l in self._alive()):
            self._poll(0.005 if iv < 0.5 else 0.05)
            now = time.monotonic()
            if now > resend:                     # a lost datagram: repeat (idempotent)
                missing = [l for l in self._alive() if l.ready_tick < n + 1]
                self._count_silence(missing, attempt, now)
                attempt, resend = now, now + iv
                self._settle_spray()
                for link in missing:
                    if not link.lost:
                        self.ticks_repeated += 1
                        self._send_tick(link, n)
        self.tick = n + 1

    def _count_silence(self, missing, since: float, now: float) -> None:
        recent = max((l.last_rx_wall for l in self.fleet if l.last_rx_wall is not None),
                     default=-math.inf)
        stalled = now - recent > 1.5 + self.cfg.tick_resend_s     # the sim beats once a wall s
        if stalled and now - recent < self.cfg.stall_timeout_s:
            return
        for link in missing:
            if link.last_rx_wall is None or link.last_rx_wall < since:
                link.silent_attempts += 1
            if link.silent_attempts >= self._lost_after:
                link.lost = True
                self.lost_at[link.instance] = self._sim_time()
                _log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) lost: no answer to "
                               f"{link.silent_attempts} tick attempts; flying on with "
                               f"{len(self._alive())}")

    def _advance(self) -> None:
        """Let sim time pass during set-up: one lockstep tick, or a short real-time poll."""
        if self.cfg.lockstep:
            self._lockstep_advance()
        else:
            self._poll(0.05)

    # -- set-up ----------------------------------------------------------------------------
    def _of(self, name: str, links=None) -> list[VehicleLink]:
        """The links flown with ``name``'s conventions ("px4" | "ardupilot")."""
        return [l for l in (self.fleet if links is None else links) if l.conv.name == name]

    def connect(self) -> None:
        cfg = self.cfg
        _log(cfg, f"connecting to {self.n} vehicle(s) on {cfg.host}:{cfg.base_port}+i "
                  f"(sysid {MISSION_SYSID}, component {MISSION_COMPID})")
        self._last_beat = -math.inf

        def silent():
            return [l.instance for l in self.fleet if l.last_heartbeat_wall is None]
        self._wait(lambda: not silent(), cfg.connect_timeout_s, "every vehicle's HEARTBEAT",
                   pending=lambda: self._named_ports(silent()))
        if cfg.lockstep:   # the simulator repeats LOCKSTEP_READY(current tick) once a wall second
            self._wait(lambda: all(l.ready_tick >= 0 for l in self.fleet), 5.0, "LOCKSTEP_READY",
                       pending=lambda: [l.instance for l in self.fleet if l.ready_tick < 0])
            self.tick = max(l.ready_tick for l in self.fleet)
        if cfg.autopilots is not None:
            wrong = {l.instance: (cfg.autopilots[l.instance], l.conv.name) for l in self.fleet
                     if l.conv.name != cfg.autopilots[l.instance]}
            if wrong:
                raise LinkError("--autopilot does not match the vehicles' HEARTBEAT "
                                f"(vehicle: (expected, found)): {wrong}")
        flavours = {c: sum(1 for l in self.fleet if l.conv.name == c) for c in ("px4", "ardupilot")}
        _log(cfg, "all vehicles answer: " + ", ".join(
            f"{k} {'PX4 (OFFBOARD)' if c == 'px4' else 'ArduPilot (GUIDED)'}"
            for c, k in flavours.items() if k))

    def _named_ports(self, instances) -> str:
        """``[1 (sysid 2, udp 127.0.0.1:14581), ...]``: where each silent vehicle was asked."""
        links = self.fleet.links
        return "[" + ", ".join(f"{k} (sysid {links[k].sysid}, udp {links[k].host}:{links[k].port})"
                               for k in instances) + "]"

    def streams(self) -> None:
        """ArduPilot streams nothing until asked (GCS_Common.cpp: SRx_* rates default 0 on a new
        link): in real time ask for SYS_STATUS (EXTENDED_STATUS group) and LOCAL_POSITION_NED
        (POSITION group) with REQUEST_DATA_STREAM, and LOCAL_POSITION_NED again by
        SET_MESSAGE_INTERVAL (the newer interface; an older firmware that refuses it still has
        the stream).  In lockstep the tick observation carries the telemetry."""
        ap = self._of("ardupilot")
        if self.cfg.lockstep or not ap:
            return
        hz = self.cfg.stream_rate_hz
        for l in ap:
            with self.fleet.batch(l):
                l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_EXTENDED_STATUS, 2, 1)
                l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_POSITION, int(hz), 1)
                if self.resources_on:    # BATTERY_STATUS (pack and tank) is in ArduPilot's EXTRA3
                    l.mav.request_data_stream_send(l.sysid, 1, MAV_DATA_STREAM_EXTRA3, 2, 1)
        self._commands(ap, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_LOCAL_POSITION_NED, 1e6 / hz,
                       what="SET_MESSAGE_INTERVAL LOCAL_POSITION_NED", ok=_ANY_RESULT)
        _log(self.cfg, f"ArduPilot streams asked: LOCAL_POSITION_NED at {hz:g} Hz, SYS_STATUS at 2 Hz")

    def health(self) -> None:
        def ok(l):
            s = l.sys_status
            return s is not None and all(
                (x & HEALTH_BITS) == HEALTH_BITS for x in
                (s.onboard_control_sensors_present, s.onboard_control_sensors_enabled,
                 s.onboard_control_sensors_health)) and bool(s.onboard_control_sensors_health & PREARM_BIT)
        msgs = (MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE)
        for msg in msgs:
            self._commands(self.fleet, MAV_CMD_REQUEST_MESSAGE, msg, what=f"REQUEST_MESSAGE {msg}")

        def ask_again():                 # the message may be lost after its ACK arrived
            for l in self.fleet:
                if not (ok(l) and l.ned is not None):
                    for msg in msgs:
                        self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)
        self._wait(lambda: all(ok(l) and l.ned is not None for l in self.fleet), 5.0,
                   "healthy SYS_STATUS (gyro, accel, mag, GPS, pre-arm)", every=ask_again,
                   pending=lambda: [l.instance for l in self.fleet if not (ok(l) and l.ned is not None)])

    def _read_params(self, links, names) -> None:
        """PARAM_REQUEST_READ each name from each link until its PARAM_VALUE comes (the command
        retry rule: ``command_retries`` tries of ``command_timeout_s``); unanswered names stay
        missing from ``link.params``."""
        for attempt in range(self.cfg.command_retries):
            todo = [(l, nm) for l in links for nm in names if nm not in l.params]
            if not todo:
                return
            for l, nm in todo:
                l.mav.param_request_read_send(l.sysid, 1, nm.encode("ascii"), -1)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and any(nm not in l.params for l, nm in todo):
                self._poll(0.01)

    def gcs_failsafe(self) -> None:
        """ArduCopter's GCS failsafe (FS_GCS_ENABLE != 0) counts HEARTBEATs from SYSID_MYGCS only
        (GCS_Common.cpp, handle_heartbeat: ``msg.sysid == sysid_my_gcs()``); the mission layer
        sends its own at 1 Hz from sysid 251, so where the failsafe is on and SYSID_MYGCS is not
        ours it is set to ours (PARAM_SET), the mission layer then being the station the vehicle
        follows.  With the failsafe off (ArduCopter's default, 0) nothing is changed."""
        ap = self._of("ardupilot")
        if not ap:
            return
        self._read_params(ap, ("FS_GCS_ENABLE", "SYSID_MYGCS"))
        silent = [l.instance for l in ap if "FS_GCS_ENABLE" not in l.params]
        if silent:
            _log(self.cfg, f"warning: no FS_GCS_ENABLE from vehicle(s) {silent}: GCS failsafe unknown")
        take = [l for l in ap if l.params.get("FS_GCS_ENABLE", 0.0) != 0.0 and
                l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
        if not take:
            return
        for attempt in range(self.cfg.command_retries):
            todo = [l for l in take if l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
            if not todo:
                break
            for l in todo:
                l.mav.param_set_send(l.sysid, 1, b"SYSID_MYGCS", float(MISSION_SYSID),
                                     MAV_PARAM_TYPE_INT16)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and \
                    any(l.params.get("SYSID_MYGCS") != float(MISSION_SYSID) for l in todo):
                self._poll(0.01)
        bad = [l.instance for l in take if l.params.get("SYSID_MYGCS") != float(MISSION_SYSID)]
        if bad:
            raise LinkError(f"SYSID_MYGCS could not be set to {MISSION_SYSID} on vehicle(s) {bad} "
                            "(FS_GCS_ENABLE is on: the GCS failsafe would trip)")
        _log(self.cfg, f"FS_GCS_ENABLE on: SYSID_MYGCS set to {MISSION_SYSID} on vehicle(s) "
                       f"{[l.instance for l in take]}")

    def sensor_rates(self) -> None:
        """Our dialect's FIRE_REPORT and THERMAL_READING at ``sensor_rate_hz`` (SET_MESSAGE_INTERVAL,
        as MAVSDK's set_rate_*) in real time: on a lossy link so a lost report leaves a fresh one
        within ``report_fresh_s``; on ArduPilot always (1 Hz by default: it streams only what is
        asked).  A vehicle that refuses them (a real autopilot without our dialect) is flown on
        the standard fallback (docs/mission_layer.md)."""
        hz = self.cfg.sensor_rate_hz
        if self.cfg.lockstep or self.cfg.sensors == "standard":
            return
        links = list(self.fleet) if hz else self._of("ardupilot")
        if not links:
            return
        hz = hz or 1.0
        for msg in (MSG_FIRE_REPORT, MSG_THERMAL_READING):
            self._commands(links, MAV_CMD_SET_MESSAGE_INTERVAL, msg, 1e6 / hz,
                           what=f"SET_MESSAGE_INTERVAL {msg}", ok=_ANY_RESULT)
            refused = [l.instance for l in links
                       if l.acks.get(MAV_CMD_SET_MESSAGE_INTERVAL) != MAV_RESULT_ACCEPTED]
            if refused:
                self.dialect_sensors -= set(refused)
        without = sorted(set(l.instance for l in links) - self.dialect_sensors)
        if without:
            comp = [k for k in without if self.fleet.links[k].companion is not None]
            _log(self.cfg, f"vehicle(s) {without} refuse FIRE_REPORT/THERMAL_READING"
                           + (f"; {comp} sensed by a companion computer" if comp else "")
                           + ": the others flown on standard messages only (no fire detection)")
        _log(self.cfg, f"FIRE_REPORT and THERMAL_READING at {hz:g} Hz")

    def takeoff(self) -> None:
        """Arm and climb every vehicle not already flying at the search altitude, each by its
        autopilot's rule: PX4 arms in Hold and takes off to an AMSL altitude, landing back in Hold;
        ArduCopter is put in GUIDED first (it takes off only there), and its NAV_TAKEOFF altitude
        is above home."""
        cfg = self.cfg
        need = [l for l in self.fleet if not (l.armed and l.altitude_m >= self.alt_m - 1.0)]
        if not need:
            _log(cfg, "vehicles already flying at the search altitude")
            return
        _log(cfg, f"arming and taking off {len(need)} vehicle(s) to {self.alt_m:g} m")
        ap = self._of("ardupilot", need)
        if ap:
            self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_before_arm,
                           what="DO_SET_MODE GUIDED")
            self._wait(lambda: all(l.custom_mode == ARDUPILOT.mission_mode for l in ap), 5.0,
                       "every ArduPilot HEARTBEAT in GUIDED",
                       pending=lambda: [l.instance for l in ap if l.custom_mode != ARDUPILOT.mission_mode])
        self._commands(need, MAV_CMD_COMPONENT_ARM_DISARM, 1.0, what="arm")
        nan = math.nan
        for conv in (PX4, ARDUPILOT):
            group = self._of(conv.name, need)
            if group:
                self._commands(group, MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, nan, nan, nan,
                               conv.takeoff_p7(self.home_alt_m, self.alt_m), what="takeoff")
        t0, wall0, steps = self._sim_time(), time.monotonic(), 0
        max_ticks = int(cfg.takeoff_timeout_sim_s / self.physics.planner_dt_s)
        while not all(l.custom_mode == l.conv.takeoff_done_mode and
                      l.altitude_m >= self.alt_m - 1.0 for l in need):
            self._advance()
            steps += 1
            late = steps > max_ticks if cfg.lockstep else self._sim_time() - t0 > cfg.takeoff_timeout_sim_s
            if late or time.monotonic() - wall0 > cfg.setup_timeout_s:
                raise LinkError("takeoff did not complete: " + str(
                    {l.instance: round(l.altitude_m, 1) for l in need}))

    def offboard(self) -> None:
        """Into the mission mode: setpoints (hold where it is) streaming first, as PX4 requires,
        then DO_SET_MODE OFFBOARD; an ArduCopter vehicle not yet in GUIDED (airborne start) is put
        there by DO_SET_MODE GUIDED.  Wait for every HEARTBEAT to show the mission mode."""
        cfg = self.cfg
        self.worker.wait_warm(lambda: self._poll(0.0))   # never loading the planner past the switch
        hold = np.array([[l.ned[1], l.ned[0]] for l in self.fleet])   # scenario x = east, y = north
        self._stream = (hold, np.zeros_like(hold))          # stream first (PX4), then switch
        self._resend(force=True)
        if not cfg.lockstep:
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                self._poll(0.02)
        ap = [l for l in self._of("ardupilot") if l.custom_mode != ARDUPILOT.mission_mode]
        if ap:
            self._commands(ap, MAV_CMD_DO_SET_MODE, *ARDUPILOT.mission_mode_set,
                           what="DO_SET_MODE GUIDED")
        # PX4 refuses OFFBOARD (DENIED) unless setpoints arrived recently: on a lossy link they
        # may not have, so stream again (and let a tick pass in lockstep) and ask the refusers again
        todo = self._of("px4")
        for attempt in range(max(1, cfg.command_retries)):
            if not todo:
                break
            try:
                self._commands(todo, MAV_CMD_DO_SET_MODE, *PX4.mission_mode_set,
                               what="DO_SET_MODE OFFBOARD")
                break
            except LinkError:
                denied = [l for l in todo if l.acks.get(MAV_CMD_DO_SET_MODE) == MAV_RESULT_DENIED]
                if not denied or attempt == max(1, cfg.command_retries) - 1:
                    raise
                todo = denied
                for l in todo:
                    l.acks.pop(MAV_CMD_DO_SET_MODE, None)
                self._resend(force=True)
                self._advance()
        # each vehicle seen in its mission mode once; a PX4 one that falls back to Hold
        # (setpoints lost on a lossy link) is asked again, now and during the mission (_bring_back)
        seen = set()

        def offboard_once():
            seen.update(l.instance for l in self.fleet if l.custom_mode == l.conv.mission_mode)
            return len(seen) == self.n
        self._resume = True
        try:
            self._wait(offboard_once, 5.0 if cfg.command_retries <= 3 else 15.0,
                       "every vehicle's HEARTBEAT in OFFBOARD (PX4) or GUIDED (ArduPilot)",
                       pending=lambda: sorted(set(range(self.n)) - seen))
        finally:
            self._resume = False
        _log(cfg, "every vehicle in its mission mode (PX4 OFFBOARD, ArduPilot GUIDED)")

    def start_mission(self) -> None:
        if self.cfg.lockstep:
            self._commands(self.fleet, MAV_CMD_MISSION_START, 0, 0, what="MISSION_START")

    def snapshot(self) -> None:
        """REQUEST_MESSAGE FIRE_REPORT, LOCAL_POSITION_NED, then THERMAL_READING: once the
        THERMAL_READING is in, so is everything asked before it (one socket keeps order).  A
        vehicle flown on standard messages only is asked for LOCAL_POSITION_NED alone."""
        for link in self.fleet:
            link.thermal = None
            link.fires = {}
            if link.instance not in self.dialect_sensors or link.companion is not None:
                link.ned = None
        full = (MSG_FIRE_REPORT, MSG_LOCAL_POSITION_NED, MSG_THERMAL_READING)

        def asks_dialect(l):     # the autopilot itself is asked for our dialect's messages
            return l.instance in self.dialect_sensors and l.companion is None

        def ask(links):
            # the three requests in one datagram; the vehicle answers one datagram with one
            # datagram (ACKs and messages, in order), so if the THERMAL_READING came, so did
            # the FIRE_REPORTs asked before it, even on a lossy link
            for l in links:
                with self.fleet.batch(l):
                    for msg in full if asks_dialect(l) else (MSG_LOCAL_POSITION_NED,):
                        self.fleet.command(l, MAV_CMD_REQUEST_MESSAGE, msg)

        def done(l):
            if l.companion is not None:          # its position from the autopilot, the
                return l.ned is not None and (l.thermal is not None or not self._dialect(l))
            return l.thermal is not None if l.instance in self.dialect_sensors else l.ned is not None

        refused = []

        def settled():
            # an autopilot without our dialect refuses REQUEST_MESSAGE THERMAL_READING (the last
            # asked): flown on standard messages from now on, as if it had refused its rates
            for l in self.fleet:
                if asks_dialect(l) and l.acks.get(MAV_CMD_REQUEST_MESSAGE) not in (None, MAV_RESULT_ACCEPTED):
                    self.dialect_sensors.discard(l.instance)
                    refused.append(l.instance)
            return all(done(l) for l in self.fleet)
        ask(self.fleet)
        wall = self.cfg.command_timeout_s * self.cfg.command_retries + 5.0
        self._wait(settled, wall, "THERMAL_READING",
                   every=lambda: ask([l for l in self.fleet if not done(l)]),
                   every_s=self.cfg.command_timeout_s,
                   pending=lambda: [l.instance for l in self.fleet if not done(l)])
        if refused:
            _log(self.cfg, f"vehicle(s) {sorted(refused)} refuse REQUEST_MESSAGE THERMAL_READING: "
                           "flown on standard messages only (no fire detection)")
        bad = {l.instance: l.acks.get(MAV_CMD_REQUEST_MESSAGE) for l in self.fleet
               if l.instance not in refused and
               l.acks.get(MAV_CMD_REQUEST_MESSAGE) not in (None, MAV_RESULT_ACCEPTED)}
        if bad:
            raise LinkError(f"REQUEST_MESSAGE refused (vehicle: MAV_RESULT): {bad}")

    # -- observations and commands ---------------------------------------------------------
    def _sim_time(self) -> float:
        alive = self._alive() or list(self.fleet)
        return self._snap(max(l.time_ms for l in alive) / 1000.0)

    def observe(self) -> Observation:
        """The seam's Observation from the latest telemetry (lockstep: of the current tick)."""
        n, n_f = self.n, self.n_f
        t = self._sim_time()
        t_ms = int(round(t * 1000))
        p = np.zeros((n, 2))
        v = np.zeros((n, 2))
        T = np.zeros(n)
        dTdt = np.zeros(n)
        P = np.zeros((n, n_f))
        centre = np.full((n_f, 2), np.nan)
        fa = np.full(n_f, np.nan)
        fb = np.full(n_f, np.nan)
        # the wind-driven fire model's orientation (FIRE_REPORT.axis_angle); None: all 0
        ft = np.full(n_f, np.nan) if self.setup.physics.fire_model != "paper" else None
        alive = np.zeros(n, dtype=bool)
        fresh_ms = int(self.cfg.report_fresh_s * 1000)
        for l in self.fleet:
            k = l.instance
            if l.ned is not None:
                p[k] = (l.ned[1], l.ned[0])              # scenario x = east = NED y
                v[k] = (l.ned_vel[1], l.ned_vel[0])
            if self._dialect(l):
                if l.thermal is not None:
                    T[k], dTdt[k] = l.thermal.excess_temperature, l.thermal.dtdt
            else:                                           # the standard fallback, if any
                T[k], dTdt[k] = self._named_temperature(l, t_ms, fresh_ms)
            if l.lost:
                continue
            alive[k] = True
            for j, f in l.fires.items():
                if not 0 <= j < n_f:
                    continue
                fresh = (f.tick == self.tick) if self.cfg.lockstep else (t_ms - f.time_ms <= fresh_ms)
                if not fresh:
                    continue
                P[k, j] = f.P
                if f.flags & FIRE_FLAG_DETECTED:
                    centre[j] = (f.centre_east, f.centre_north)
                    fa[j], fb[j] = f.a, f.b
                    if ft is not None:
                        ft[j] = f.theta
                    self.m.seen_area[j] = max(self.m.seen_area[j], math.pi * f.a * f.b)
        return Observation(t=t, p=p, v=v, T=T, dTdt=dTdt, P=P, fire_centre=centre, fire_a=fa,
                           fire_b=fb, alive=alive, fire_theta=ft, **self._resources())

    def _resources(self) -> dict:
        """Issue 14's Observation fields from standard telemetry only (docs/mission_layer.md):
        ``water_kg`` from the tank's BATTERY_STATUS (id 1: current_consumed in mL of a
        tank_capacity_kg tank, as ArduPilot's fuel-level monitors report it), ``battery_frac``
        from the flight battery's (id 0: current_consumed mAh of BAT1_CAPACITY / BATT_CAPACITY),
        ``docked``: 4 disarmed or landed (EXTENDED_SYS_STATE), 3 armed in a mode the mission
        layer did not command (the autopilot's failsafe), 2 battery mode HOT_SWAP, 1 the tank's
        charge_state CHARGING (refilling), else 0."""
        if not self.resources_on:
            return {}
        scn = self.setup.scenario
        water = None if scn.water is None else np.full(self.n, float(scn.water.tank_capacity_kg))
        batt = None if scn.battery is None else np.ones(self.n)
        for l in self.fleet:
            k = l.instance
            tank, pack = l.batteries.get(1), l.batteries.get(0)
            if water is not None and tank is not None and tank.current_consumed >= 0:
                cap_ml = int(round(scn.water.tank_capacity_kg * 1000))
                water[k] = (cap_ml - int(tank.current_consumed)) / 1000.0
            if batt is not None and pack is not None and pack.current_consumed >= 0:
                cap = scn.battery.capacity_mah
                batt[k] = (cap - int(pack.current_consumed)) / cap
            state = 0
            if not l.armed or l.landed_state == LANDED_ON_GROUND:
                state = 4
            elif l.custom_mode is not None and l.custom_mode != l.conv.mission_mode:
                state = 3
            elif pack is not None and getattr(pack, "mode", 0) == BATTERY_MODE_HOT_SWAP:
                state = 2
            elif tank is not None and getattr(tank, "charge_state", 0) == CHARGE_STATE_CHARGING:
                state = 1
            if self._mission_on and state == 3 and self.docked[k] != 3:
                self.failsafes[k] += 1
            self.docked[k] = state
        return {"water_kg": water, "battery_frac": batt, "docked": self.docked.copy()}

    def _dialect(self, link: VehicleLink) -> bool:
        """Whether ``link``'s temperature comes in our dialect's THERMAL_READING: from the
        autopilot (our simulator) or from a companion of the vehicle (``swarmfire sense``), which
        the mission layer takes exactly as the autopilot's own."""
        return self.cfg.sensors == "auto" and (link.instance in self.dialect_sensors or
                                               link.companion is not None)

    @staticmethod
    def _named_temperature(link: VehicleLink, t_ms: int, fresh_ms: int) -> tuple[float, float]:
        """A companion computer's temperature detector on standard messages: NAMED_VALUE_FLOAT
        ``SF_TEMP`` (excess temperature, K) and ``SF_DTDT`` (its rate, K/s), each used while no
        older than ``report_fresh_s``; 0 without them (no temperature sensor)."""
        out = []
        for name in (NAMED_TEMP, NAMED_DTDT):
            got = link.named.get(name)
            out.append(got[1] if got is not None and t_ms - got[0] <= fresh_ms else 0.0)
        return float(np.float32(out[0])), float(np.float32(out[1]))

    def _setpoint(self, link: VehicleLink, p_xy, v_xy) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, LOCAL_NED: x north = scenario y, y east = scenario x,
        z = -altitude; velocity feed-forward likewise."""
        link.mav.set_position_target_local_ned_send(
            link.time_ms & 0xFFFFFFFF, link.sysid, 1, MAV_FRAME_LOCAL_NED, TYPE_MASK_POS_VEL,
            float(p_xy[1]), float(p_xy[0]), -self.alt_m, float(v_xy[1]), float(v_xy[0]), 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0)

    def _spray_command(self, link: VehicleLink) -> None:
        """DO_SET_ACTUATOR, actuator 1 of set 0: on (1) or off (0), as the planner last said."""
        nan = math.nan
        self.fleet.command(link, MAV_CMD_DO_SET_ACTUATOR, 1.0 if self.spray[link.instance] else 0.0,
                           nan, nan, nan, nan, nan, 0.0)
        self._spray_pending[link.instance] = time.monotonic()

    def _settle_spray(self) -> None:
        """A sprayer command whose COMMAND_ACK has come since it was last sent is done (the ACK
        is cleared on every send); the others are sent again (idempotent)."""
        for k in list(self._spray_pending):
            if MAV_CMD_DO_SET_ACTUATOR in self.fleet.links[k].acks or self.fleet.links[k].lost:
                del self._spray_pending[k]

    def _resend(self, force: bool = False) -> None:
        """Real time: re-send the latest setpoints every ``setpoint_interval_s`` (sim or wall
        seconds, whichever comes first), so PX4's offboard loss timeout never runs; and a
        sprayer command not ACKed within ``spray_resend_s``."""
        if self._stream is None:
            return
        if self._spray_pending:
            self._settle_spray()
            now = time.monotonic()
            for k, sent in list(self._spray_pending.items()):
                if now - sent >= self.cfg.spray_resend_s:
                    self.spray_resends += 1
                    self._spray_command(self.fleet.links[k])
        t_sim, now = self._sim_time(), time.monotonic()
        iv = self.cfg.setpoint_interval_s
        if not force and t_sim - self._last_sp[0] < iv and now - self._last_sp[1] < iv:
            return
        p_ref, v_ff = self._stream
        for link in self._alive():
            self._setpoint(link, p_ref[link.instance], v_ff[link.instance])
        self._last_sp = (t_sim, now)

    def _send_commands(self, cmd) -> None:
        """The planner's commands: in real time sent now (setpoint, and DO_SET_ACTUATOR when the
        sprayer changes, re-sent until ACKed); in lockstep they go with the next tick."""
        self._stream = (cmd.p_ref, cmd.v_ff)
        for link in self._alive():
            k = link.instance
            on = bool(cmd.spray[k])
            changed = on != self.spray[k]
            self.spray[k] = on
            if self.cfg.lockstep:
                if changed:                     # goes with the next tick, until ACKed
                    link.acks.pop(MAV_CMD_DO_SET_ACTUATOR, None)
                    self._spray_pending[k] = -math.inf
                continue
            with self.fleet.batch(link):
                self._setpoint(link, cmd.p_ref[k], cmd.v_ff[k])
                if changed:
                    self._spray_command(link)
        self._last_sp = (self._sim_time(), time.monotonic())

    def _announce(self) -> None:
        if self.announcer is None:
            return
        role = getattr(self.planner, "role", None)
        swarm_of = getattr(self.planner, "swarm_of", None)
        for link in self._alive():
            k = link.instance
            phase = PHASE_OF_ROLE.get(int(role[k]), 0) if role is not None else 1
            swarm = int(swarm_of[k]) if swarm_of is not None else k
            self.announcer.announce(k, phase, swarm, link.time_ms,
                                    int(round(self.t_start * 1000)))

    def _detect(self, obs: Observation) -> None:
        """Lockstep: the first planner tick whose observation has P > gamma (the in-process
        runner's rule; the report is of that tick).  Real time: the time of the first detected
        FIRE_REPORT received from any vehicle (the sensing time, as a ground station sees it;
        the planner tick that follows comes up to a period later), not before the mission's
        start (a fire seen during the set-up is detected at the start)."""
        if self.cfg.lockstep:
            seen = (obs.P > self.physics.gamma).any(axis=0) & np.isnan(self.m.detect)
            self.m.detect[seen] = obs.t
            return
        for j in np.flatnonzero(np.isnan(self.m.detect)):
            times = [l.first_detected_ms[j] for l in self.fleet if j in l.first_detected_ms]
            if times:
                self.m.detect[j] = max(self.t_start, self._snap(min(times) / 1000.0))

    # -- the mission -----------------------------------------------------------------------
    def set_up(self) -> float:
        """Every set-up step of the module's docstring; returns the mission's start (sim s)."""
        self.worker.warm_up(self.observe())   # real time: the planner's load paid during set-up
        self.connect()
        self.streams()
        self.health()
        self.gcs_failsafe()
        self.sensor_rates()
        self.takeoff()
        self.offboard()
        self.start_mission()
        self.snapshot()
        t_start = self._sim_time()
        if self.cfg.lockstep and t_start > 0:
            _log(self.cfg, f"warning: the world clock already ran {t_start:g} s before the mission "
                           "(start the simulator with --wait-mission-start or --airborne for parity)")
        return t_start

    def run(self) -> dict:
        cfg = self.cfg
        wall0 = time.monotonic()
        try:
            t_start = self.t_start = self.set_up()
        except BaseException as exc:       # interrupted or failed while setting up: the same stop
            self._stop_safely(f"set-up ended: {type(exc).__name__}: {exc}")
            raise
        cap = self.physics.time_cap_s if cfg.time_cap_s is None else float(cfg.time_cap_s)
        _log(cfg, f"mission start at sim t = {t_start:g} s, method {self.setup.method}, "
                  f"{'lockstep' if cfg.lockstep else 'real time'}")
        wall_mission0 = time.monotonic()
        self._resume = True
        self._mission_on = True
        try:
            t_end, end_reason = self._fly(t_start, cap)
        except BaseException as exc:       # a bug, an OS error: sprayers off and Hold first
            self._stop_safely(f"fatal error: {type(exc).__name__}: {exc}")
            raise
        wall_mission = time.monotonic() - wall_mission0
        stop = self._stop_safely(end_reason)
        res = self._result(t_end if t_end is not None else self.t)
        d = res.to_dict()
        d["link"] = self._link_report(end_reason, t_start, wall0, wall_mission)
        d["link"]["safe_stop"] = stop
        return d

    def _fly(self, t_start: float, cap: float) -> tuple[float | None, str]:
        """The planner loop until the end (every fire out or the cap, then ``linger_s``), a link
        or planner error, or SIGINT/SIGTERM (KeyboardInterrupt): (end time, why)."""
        cfg = self.cfg
        obs = self.observe()
        end_reason, t_end = "time cap", None
        next_plan = obs.t
        progress = _Progress(cfg, t_start, cap, self.n_f)
        try:
            while True:
                if cfg.lockstep or obs.t >= next_plan - 1e-9:
                    self.t = obs.t
                    self._detect(obs)
                    progress.update(obs.t, self.m)
                    if t_end is None and (self.m.all_out or obs.t >= cap - 1e-9):
                        t_end = obs.t
                        end_reason = "every fire out" if self.m.all_out else "time cap"
                        _log(cfg, f"mission ended at t = {t_end:g} s ({end_reason})")
                    if t_end is not None and obs.t >= t_end + cfg.linger_s - 1e-9:
                        break
                    self.cmd = wire_commands(self.worker.step(obs, lambda: self._poll(0.0)))
                    self.ticks += 1
                    self._send_commands(self.cmd)
                    self._announce()
                    next_plan = obs.t + self.physics.planner_dt_s
                if not self._alive():
                    raise LinkError("every vehicle lost")
                if cfg.lockstep:
                    self._lockstep_advance()
                    obs = self.observe()
                else:
                    self._poll(0.01)     # re-sends the latest setpoints between planner ticks
                    if self._sim_time() >= next_plan - 1e-9:   # observed only when due
                        obs = self.observe()
        except (LinkError, PlannerError) as exc:   # a plug-in refused at the seam, a link failed
            kind = "planner" if isinstance(exc, PlannerError) else "link"
            _log(cfg, f"stopped: {exc}")
            end_reason = f"{kind} error: {exc}"
        except KeyboardInterrupt:       # SIGINT/SIGTERM (cli_mission): keep the partial result
            _log(cfg, f"interrupted at sim t = {self.t:g} s: sprayers off, then Hold; result kept")
            end_reason = "interrupted"
        finally:
            progress.close()
        return (t_end if t_end is not None else self.t), end_reason

    def _stop_safely(self, why: str) -> dict:
        """The end of every mission (``safe_stop``): sprayers off and confirmed, then Hold."""
        self._resume = False
        self._mission_on = False
        self._totals = self._resource_totals()   # before the Hold changes the modes
        return safe_stop(self, why)

    def _link_report(self, end_reason: str, t_start: float, wall0: float, wall_mission: float) -> dict:
        cfg = self.cfg
        return {
            "transport": "mavlink", "lockstep": cfg.lockstep, "end": end_reason,
            "mission_start_sim_s": t_start, "planner_ticks": self.ticks,
            "lost_vehicles": {str(k): t for k, t in sorted(self.lost_at.items())},
            "wall_s": round(time.monotonic() - wall0, 3), "mission_wall_s": round(wall_mission, 3),
            "sim_s_per_wall_s": round((self.t - t_start) / wall_mission, 2) if wall_mission > 0 else None,
            "rx_frames": sum(l.rx for l in self.fleet), "rx_bad": sum(l.rx_bad for l in self.fleet),
            "rx_bad_by_kind": self.fleet.bad_counts(), "signing": self.fleet.signing is not None,
            "offboard_resumes": {str(k): c for k, c in sorted(self.resumed.items())},
            "tick_copies": cfg.tick_copies if cfg.lockstep else None,
            "ticks_repeated": self.ticks_repeated if cfg.lockstep else None,
            "spray_resends": self.spray_resends,
            "planner_step_max_wall_s": round(self.worker.longest_s, 4),
            "planner_warm_up_wall_s": None if self.worker.warm_s is None else round(self.worker.warm_s, 3),
            "fire_out_via": {str(j): v for j, v in sorted(self.fire_out_via.items())},
            "phase_messages": self.announcer.sent if self.announcer else 0,
            "autopilots": {str(l.instance): l.conv.name for l in self.fleet},
            "sensors": {str(l.instance): ("companion" if l.companion is not None and l.companion_rx
                                          else "dialect") if self._dialect(l) else "standard"
                        for l in self.fleet},
            "companion_frames": {str(l.instance): l.companion_rx for l in self.fleet
                                 if l.companion is not None},
        }

    def _hold_all(self) -> None:
        """At the end: every vehicle still answering to Hold (AUTO.LOITER), best effort."""
        for conv in (PX4, ARDUPILOT):
            group = self._of(conv.name, self._alive())
            if not group:
                continue
            try:
                self._commands(group, MAV_CMD_DO_SET_MODE, *conv.hold_set,
                               what="DO_SET_MODE Hold" if conv is PX4 else "DO_SET_MODE LOITER")
            except LinkError as exc:
                _log(self.cfg, f"Hold at the end: {exc}")

    def _result(self, t_end: float) -> MissionResult:
        scn = self.setup.scenario
        a0, b0 = np.asarray(scn.fire_a0, dtype=float), np.asarray(scn.fire_b0, dtype=float)
        init = np.pi * a0 * b0                        # as FireField.initial_area
        completed = self.m.all_out
        # a fire still burning: the largest area reported so far (a lower bound of its peak)
        peak = np.where(np.isfinite(self.m.peak), self.m.peak, np.maximum(init, self.m.seen_area))
        fires = [FireResult(index=j, centre_m=[float(c) for c in scn.fire_centres[j]],
                            initial_area_m2=float(init[j]),
                            detection_time_s=None if np.isnan(self.m.detect[j]) else float(self.m.detect[j]),
                            extinction_time_s=None if np.isnan(self.m.out_time[j]) else float(self.m.out_time[j]),
                            burnt_area_m2=float(peak[j]))
                 for j in range(self.n_f)]
        all_detected = not np.isnan(self.m.detect).any()
        return MissionResult(
            method=self.setup.method, swarm_sizes=self.setup.swarm_sizes, seed=self.setup.seed,
            completed=completed,
            detection_time_s=float(np.max(self.m.detect)) if all_detected else None,
            mission_time_s=float(np.nanmax(self.m.out_time)) if completed else None,
            fer=float((peak.sum() - init.sum()) / init.sum()),
            burnt_area_m2=float(peak.sum()), initial_area_m2=float(init.sum()),
            sim_time_s=float(t_end), fires=fires,
            dfc_buffer_s=float(getattr(self.planner, "buffer_s", 0.0)),
            **repulsion_totals(self.planner),
            **(self._totals if self._totals is not None else self._resource_totals()))

    def _resource_totals(self) -> dict:
        """MissionResult's issue-14 totals as the telemetry told them (runner._resource_totals)."""
        if not self.resources_on:
            return {}
        obs = self._resources()
        lost = (self.docked == 3) | (self.docked == 4)
        vehicles = [{"vehicle": i, "refills": int(self.refills[i]), "swaps": int(self.swaps[i]),
                     "failsafes": int(self.failsafes[i]), "docked": int(self.docked[i]),
                     "lost_to_failsafe": bool(lost[i]),
                     "water_kg": None if obs["water_kg"] is None else float(obs["water_kg"][i]),
                     "battery_frac": None if obs["battery_frac"] is None else float(obs["battery_frac"][i])}
                    for i in range(self.n)]
        return {"refills": int(self.refills.sum()), "swaps": int(self.swaps.sum()),
                "lost_to_failsafe": int(lost.sum()), "vehicles": vehicles}


def fly(setup: MissionSetup, cfg: LinkConfig) -> dict:
    """Fly one mission over MAVLink; the result as ``MissionResult.to_dict()`` plus ``link``."""
    m = MavlinkMission(setup, cfg)
    try:
        return m.run()
    finally:
        m.close()
