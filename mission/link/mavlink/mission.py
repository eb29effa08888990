"""One mission flown over MAVLink: ``MavlinkMission`` (its state, the planner loop in lockstep
or real time, the end of every mission) and ``fly``.

The planner is exactly the in-process one (``mission.link.runner.MissionSetup``); only the link
differs.  docs/mission_layer.md gives the set-up steps (``startup``), the loop (real time: the
planner in a worker thread, ``planning``), lockstep, liveness (a vehicle silent for
``heartbeat_timeout_s`` is lost: ``Observation.alive`` False, the planner flies on with the
rest), the metrics (``mission.link.runner``'s) and the end, whatever ends it (the cap, every fire
out, an error, SIGINT/SIGTERM): every sprayer off, ACK-confirmed, then Hold (``safe_stop``).
"""
from __future__ import annotations

import contextlib
import math
import time

import numpy as np

from mission.link.mavlink.announce import PhaseAnnouncer
from mission.link.mavlink.autopilot import ARDUPILOT, PX4
from mission.link.mavlink.commanding import Commanding
from mission.link.mavlink.config import (
    FIRE_OUT_PATTERN, MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, MODE_OFFBOARD, TYPE_MASK_POS_VEL,
    LinkConfig, LinkError, Progress, log,
)
from mission.link.mavlink.fleet import Fleet, VehicleLink
from mission.link.mavlink.observing import Observing
from mission.link.mavlink.planning import PlannerWorker
from mission.link.mavlink.result import Metrics, Reporting
from mission.link.mavlink.safe_stop import raise_if_interrupted, safe_stop, shielded
from mission.link.mavlink.startup import StartUp
from mission.link.runner import MissionSetup, planner_totals
from mission.planner.protocol import PlannerError
from vehicle_sim.protocol import load_dialect
from vehicle_sim.seam import wire_commands

__all__ = ["LinkConfig", "LinkError", "MavlinkMission", "fly", "TYPE_MASK_POS_VEL",
           "FIRE_OUT_PATTERN", "MODE_OFFBOARD", "MAV_CMD_DO_SET_MODE"]


class MavlinkMission(StartUp, Commanding, Observing, Reporting):
    """One mission over MAVLink: the planner of ``setup`` flying the fleet of ``cfg``.

    Its parts, one concern each, are the classes it is made of (as ArduPilot writes its
    GCS_MAVLINK class across GCS_Common.cpp, GCS_Param.cpp, GCS_FTP.cpp): ``StartUp``,
    ``Commanding`` (lockstep's tick too), ``Observing`` and ``Reporting``; the state they share is
    made here, with the loop primitives they all use (one poll: telemetry in, heartbeats,
    re-sends and OFFBOARD resumes out, liveness in real time; bounded waits; commands retried
    until their COMMAND_ACK, MAVSDK's 3 x 0.5 s), the planner loop and the end of every mission."""

    def __init__(self, setup: MissionSetup, cfg: LinkConfig, dialect=None):
        self.setup = setup
        self.cfg = cfg
        self.physics = setup.physics
        self.dialect = dialect if dialect is not None else load_dialect()
        # the planner the in-process runner flies (the compiled built-ins, or the plug-in)
        self.planner, p0, _ = setup.start()
        # real time: the step in a worker thread, the setpoint stream never waits for it
        self.worker = PlannerWorker(self.planner, threaded=not cfg.lockstep)
        self.n = int(p0.shape[0])
        scn = setup.scenario
        self.resources_on = scn.water is not None or scn.battery is not None
        self.refills = np.zeros(self.n, dtype=np.int64)      # "Refill complete" per vehicle
        self.swaps = np.zeros(self.n, dtype=np.int64)        # "Battery swap complete"
        self.failsafes = np.zeros(self.n, dtype=np.int64)    # docked 3 entered
        self.docked = np.zeros(self.n, dtype=np.int8)
        self.n_f = setup.scenario.n_fires
        self.alt_m = float(self.physics.altitude_m)
        self.home_alt_m = setup.scenario.section("area").float("home_alt_m")
        self.m = Metrics(self.n_f)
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
        #                                    (the end tick, or the stop if it came first)
        self._final: dict | None = None    # the planner's counts at the mission's end
        self._resume = False          # in the mission loop: bring vehicles found in Hold back
        self._resume_sent: dict[int, float] = {}
        self.resumed: dict[int, int] = {}     # vehicle -> OFFBOARD re-requests sent
        self.tick = 0                 # lockstep: the simulator's current tick
        self.ticks = 0                # planner ticks flown
        self.spray = np.zeros(self.n, dtype=bool)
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

    def close(self) -> None:
        self.worker.close()
        self.fleet.close()
        if self.announcer is not None:
            self.announcer.close()

    def run(self) -> dict:
        cfg = self.cfg
        wall0 = time.monotonic()
        try:
            t_start = self.t_start = self.set_up()
        except BaseException as exc:       # interrupted or failed while setting up: the same stop
            self._stop_safely(f"set-up ended: {type(exc).__name__}: {exc}")
            raise
        cap = self.physics.time_cap_s if cfg.time_cap_s is None else float(cfg.time_cap_s)
        wall_mission0 = time.monotonic()
        self._resume = True
        self._mission_on = True
        try:
            t_end, end_reason = self._fly(t_start, cap)
        except BaseException as exc:       # a bug, an OS error: sprayers off and Hold first
            self._stop_safely(f"fatal error: {type(exc).__name__}: {exc}")
            raise
        with shielded():            # the mission is over: no signal now loses its result
            wall_mission = time.monotonic() - wall_mission0
            stop = self._stop_safely(end_reason)
            d = self._result(t_end).to_dict()
            d["link"] = self._link_report(end_reason, t_start, wall0, wall_mission)
            d["link"]["safe_stop"] = stop
        return d

    def _fly(self, t_start: float, cap: float) -> tuple[float | None, str]:
        """The planner loop until the end (every fire out or the cap, then ``linger_s``), a link
        or planner error, or SIGINT/SIGTERM (KeyboardInterrupt): (end time, why)."""
        cfg = self.cfg
        end_reason, t_end = "time cap", None
        progress = Progress(cfg, t_start, cap, self.n_f)
        try:                        # from its first line on, an interrupt keeps the result
            log(cfg, f"mission start at sim t = {t_start:g} s, method {self.setup.method}, "
                     f"{'lockstep' if cfg.lockstep else 'real time'}")
            obs = self.observe()
            next_plan = obs.t
            while True:
                raise_if_interrupted()      # a stop whose KeyboardInterrupt was lost
                if cfg.lockstep or obs.t >= next_plan - 1e-9:
                    self.t = obs.t
                    self._detect(obs)
                    progress.update(obs.t, self.m)
                    if t_end is None and (self.m.all_out or obs.t >= cap - 1e-9):
                        t_end = obs.t
                        end_reason = "every fire out" if self.m.all_out else "time cap"
                        log(cfg, f"mission ended at t = {t_end:g} s ({end_reason})")
                        # the result's counts as at the end, before the linger's ticks
                        self._final = planner_totals(self.planner)
                        self._totals = self._resource_totals()
                    if t_end is not None and obs.t >= t_end + cfg.linger_s - 1e-9:
                        break
                    cmd = wire_commands(self.worker.step(obs, lambda: self._poll(0.0)))
                    self.ticks += 1
                    self._send_commands(cmd)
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
            log(cfg, f"stopped: {exc}")
            end_reason = f"{kind} error: {exc}"
        except KeyboardInterrupt:       # SIGINT/SIGTERM (cli_mission): keep the partial result
            log(cfg, f"interrupted at sim t = {self.t:g} s: sprayers off, then Hold; result kept")
            end_reason = "interrupted"
        finally:
            progress.close()
        return (t_end if t_end is not None else self.t), end_reason

    def _stop_safely(self, why: str) -> dict:
        """The end of every mission (``safe_stop``): sprayers off and confirmed, then Hold."""
        self._resume = False
        self._mission_on = False
        if self._totals is None:     # ended early (error, interrupt): the totals now,
            self._totals = self._resource_totals()   # before the Hold changes the modes
        return safe_stop(self, why)

    def _hold_all(self) -> None:
        """At the end: every vehicle still answering to Hold (AUTO.LOITER), best effort."""
        for conv in (PX4, ARDUPILOT):
            try:
                self._commands(self._of(conv.name, self._alive()), MAV_CMD_DO_SET_MODE,
                               *conv.hold_set,
                               what="DO_SET_MODE Hold" if conv is PX4 else "DO_SET_MODE LOITER")
            except LinkError as exc:
                log(self.cfg, f"Hold at the end: {exc}")

    def _alive(self) -> list[VehicleLink]:
        return [l for l in self.fleet if not l.lost]

    def _of(self, name: str, links=None) -> list[VehicleLink]:
        """The links flown with ``name``'s conventions ("px4" | "ardupilot")."""
        return [l for l in (self.fleet if links is None else links) if l.conv.name == name]

    def _lose(self, link: VehicleLink, why: str) -> None:
        """``link`` is lost for the rest of the mission; the planner flies on with the others."""
        link.lost = True
        self.lost_at[link.instance] = self._sim_time()
        log(self.cfg, f"vehicle {link.instance} (sysid {link.sysid}) lost: {why}; flying on with "
                       f"{len(self._alive())}")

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
        if not self.cfg.lockstep:         # lockstep: liveness in tick attempts (commanding.py)
            for link in self.fleet:
                if not link.lost and link.last_heartbeat_wall is not None and \
                        now - link.last_heartbeat_wall > self.cfg.heartbeat_timeout_s:
                    self._lose(link, f"no HEARTBEAT for {self.cfg.heartbeat_timeout_s:g} s")
            self._resend()
        if self.cfg.wall_timeout_s is not None and now - self._wall0 > self.cfg.wall_timeout_s:
            raise LinkError(f"wall-time limit of {self.cfg.wall_timeout_s:g} s reached")

    def _wait(self, ok, wall_s: float, what: str, links=None, every=None, every_s: float = 0.5,
              named=str) -> None:
        """Poll until ``ok(link)`` for every link of ``links`` (the fleet by default);
        ``every(links not ok)`` is called each ``every_s`` wall seconds (a request repeated on a
        lossy link: an ACK does not mean the requested message arrived).  On timeout the error
        names the vehicles still not ok (their instances, as ``named`` writes them)."""
        links = list(self.fleet if links is None else links)
        deadline = time.monotonic() + wall_s
        next_every = time.monotonic() + every_s
        while todo := [l for l in links if not ok(l)]:
            now = time.monotonic()
            if now > deadline:
                raise LinkError(f"timed out after {wall_s:g} s waiting for {what}: missing "
                                f"vehicle(s) {named([l.instance for l in todo])}")
            if every is not None and now >= next_every:
                every(todo)
                next_every = now + every_s
            self._poll(0.02)

    def _commands(self, links, command: int, *params: float, what: str, ok=(MAV_RESULT_ACCEPTED,)):
        """COMMAND_LONG to every link, each retried until its COMMAND_ACK (``_retried``: MAVSDK's
        3 x 0.5 s), and sent once more, unawaited, to those still silent."""
        links = list(links)
        for link in links:          # (fleet.command clears it too, but ``silent`` is asked first)
            link.acks.pop(command, None)

        def silent():
            return [l for l in links if command not in l.acks]
        self._retried(silent, lambda l: self.fleet.command(l, command, *params))
        for link in silent():
            self.fleet.command(link, command, *params)
        bad = {l.instance: l.acks.get(command) for l in links if l.acks.get(command) not in ok}
        if bad:
            raise LinkError(f"{what} failed (vehicle: MAV_RESULT, None = no ACK): {bad}")

    def _retried(self, pending, send) -> None:
        """``send(x)`` for each x ``pending()`` lists, again for those it still lists after
        ``command_timeout_s`` wall seconds: ``command_retries`` tries (the command retry rule)."""
        for _ in range(self.cfg.command_retries):
            todo = pending()
            if not todo:
                return
            for x in todo:
                send(x)
            deadline = time.monotonic() + self.cfg.command_timeout_s
            while time.monotonic() < deadline and pending():
                self._poll(0.01)


def fly(setup: MissionSetup, cfg: LinkConfig) -> dict:
    """Fly one mission over MAVLink; the result as ``MissionResult.to_dict()`` plus ``link``."""
    with contextlib.closing(MavlinkMission(setup, cfg)) as m:
        return m.run()
