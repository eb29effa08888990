"""``Gcs``: a ground station's link to one vehicle of a ``Fleet``, with helpers named and shaped
as ArduPilot's autotest names them (Tools/autotest/vehicle_test_suite.py: wait_heartbeat,
wait_mode, wait_statustext, set_parameter, run_cmd, change_mode, arm_vehicle ...).

Every wait is bounded in **simulated** seconds (``Fleet.run_until``); an answer (COMMAND_ACK,
PARAM_VALUE) is awaited without stepping, in wall time, resent as MAVSDK and QGroundControl
resend.  In lockstep the link drops the vehicle's once-a-wall-second repeats of a tick
observation and reads each step's observation before a wait looks, so a wait sees the same frames
at the same ticks every run.  System 255, component 190 (MAV_COMP_ID_MISSIONPLANNER); a GCS
HEARTBEAT once a simulated second until ``heartbeats(False)``.  docs/testing.md has the helpers.
"""
from __future__ import annotations

import collections
import contextlib
import math
import re
import select
import threading
import time

from vehicle_sim.protocol import (
    CopterMode, Px4Mode, ned_to_geodetic, px4_custom_mode, px4_mode_name, sysid_of,
)
from vehicle_sim.protocol.loop import datagrams, udp_socket
from vehicle_sim.testing.common import WaitTimeout, mode_name
from vehicle_sim.testing.driver import robust_parser

__all__ = ["Gcs", "ACCEPTED", "TEMPORARILY_REJECTED", "DENIED", "UNSUPPORTED", "FAILED"]

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF = 20, 21, 22
MAV_CMD_DO_SET_MODE, MAV_CMD_DO_REPOSITION, MAV_CMD_COMPONENT_ARM_DISARM = 176, 192, 400
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, MAV_CMD_REQUEST_MESSAGE, MSG_SYSTEM_TIME = 246, 512, 2
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED = 1, 128
FORCE_MAGIC = 21196                 # param2 of a forced arm/disarm (MAVLink spec)

# mode names (px4_mode_name, copter_mode_name) -> DO_SET_MODE's param2, param3
PX4_MODES = {px4_mode_name(px4_custom_mode(m, s)): (m, s) for m in range(1, 8)
             for s in ((0,) if m != Px4Mode.MAIN_AUTO else range(1, 7))}
COPTER_MODES = {k: (v, 0) for k, v in vars(CopterMode).items() if k.isupper()}


class Gcs:
    def __init__(self, fleet, instance: int = 0, *, sysid: int = 255, component: int = 190,
                 heartbeat_hz: float = 1.0, answer_wall_s: float = 3.0):
        self.fleet = fleet
        self.instance = instance
        self.target = sysid_of(instance)
        self.autopilot = fleet.autopilots[instance]
        self.port = fleet.connection(instance).port
        self.answer_wall_s = float(answer_wall_s)
        self.sock = udp_socket(("127.0.0.1", 0), rcvbuf=1 << 21)
        self._wlock = threading.Lock()
        self.mav = fleet.dialect.MAVLink(self, srcSystem=sysid, srcComponent=component)
        self.parser = robust_parser(fleet.dialect)
        self.queue: collections.deque = collections.deque()   # frames no wait has looked at
        self.last: dict = {}                # last frame of each type
        self.texts: list[str] = []          # every STATUSTEXT, in order
        self._obs_tick = fleet._tick        # lockstep: the last tick observation taken
        self._hb_on = heartbeat_hz > 0
        self._hb_period_s = 1.0 / heartbeat_hz if heartbeat_hz > 0 else math.inf
        self._hb_last_s = -math.inf
        self._stop = threading.Event()
        self.threads: list[threading.Thread] = []
        self._send_heartbeat()
        if fleet.lockstep:
            fleet.on_tick(self._tick_hook)
        else:
            t = threading.Thread(target=self._pump, name="swarmfire-testing-gcs-heartbeat",
                                 daemon=True)
            self.threads.append(t)
            t.start()

    # -- the link --------------------------------------------------------------------------
    def write(self, buf: bytes) -> None:            # file-like for the pymavlink encoder
        with contextlib.suppress(OSError):
            self.sock.sendto(buf, ("127.0.0.1", self.port))

    def send(self, msg) -> None:
        with self._wlock:
            self.mav.send(msg)

    def close(self) -> None:
        self._stop.set()
        for t in self.threads:
            t.join(5.0)
        if self._tick_hook in self.fleet._tick_hooks:
            self.fleet._tick_hooks.remove(self._tick_hook)
        self.sock.close()

    def heartbeats(self, on: bool) -> None:
        """Send the GCS HEARTBEAT (on) or stop it (off: the "GCS lost" fault)."""
        self._hb_on = bool(on)
        if on:
            self._send_heartbeat()

    def _send_heartbeat(self) -> None:
        if self._hb_on and not self._stop.is_set():
            self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4))     # GCS, INVALID, ACTIVE
            self._hb_last_s = self.fleet.sim_time_s

    def _tick_hook(self) -> None:
        if self.fleet.sim_time_s - self._hb_last_s >= self._hb_period_s - 1e-9:
            self._send_heartbeat()

    def _pump(self) -> None:
        while not self._stop.wait(self._hb_period_s / self.fleet.speedup):
            self._send_heartbeat()

    def poll(self) -> None:
        """Read every datagram waiting; in lockstep, until this tick's observation is in, when
        the vehicle sent one (the harness's link saw it) and this link had the last tick's (a
        rebooting vehicle sends none, nor, after its boot, to a link it does not know yet).  The
        vehicle sends the harness's copy last (``Vehicle.destinations``): the wait is a
        safeguard."""
        self._read()
        tick = self.fleet._tick
        if self.fleet.lockstep and self.fleet.proxy is None and \
                self.instance in self.fleet._live() and self._obs_tick >= tick - 1 and \
                self.fleet.driver.observed_tick[self.instance] >= tick:
            deadline = time.monotonic() + 2.0
            while self._obs_tick < self.fleet._tick and time.monotonic() < deadline:
                self._readable(deadline - time.monotonic())
                self._read()

    def _readable(self, wall_s: float) -> None:
        """Sleep until a datagram is waiting, at most ``wall_s`` (one wake-up, not a poll)."""
        with contextlib.suppress(OSError, ValueError):      # closed meanwhile
            select.select([self.sock], [], [], max(0.0, wall_s))

    def _read(self) -> None:
        for data, _ in datagrams(self.sock, 100_000):
            msgs = [m for m in (self.parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
            ready = [m.tick for m in msgs if m.get_type() == "LOCKSTEP_READY"]
            if ready and self.fleet.lockstep:
                if ready[-1] <= self._obs_tick:
                    continue                # a repeat of an observation already taken
                self._obs_tick = ready[-1]
            for m in msgs:
                self.queue.append(m)
                self.last[m.get_type()] = m
                if m.get_type() == "STATUSTEXT":
                    self.texts.append(m.text)

    def drain(self) -> None:
        """Forget every frame received so far (a wait then sees only what comes next)."""
        self._read()
        self.queue.clear()

    # -- waits -----------------------------------------------------------------------------
    def wait_message(self, types, condition=None, sim_timeout_s: float = 10.0,
                     what: str | None = None, value=None):
        """The first frame of ``types`` (a name or a set) from the vehicle, received from now
        on or queued unread, for which ``condition(msg)`` holds."""
        types = {types} if isinstance(types, str) else set(types)
        seen = [None]

        def found():
            self.poll()
            while self.queue:
                m = self.queue.popleft()
                if m.get_type() in types and m.get_srcSystem() == self.target:
                    seen[0] = m
                    if condition is None or condition(m):
                        return m
            return None
        return self.fleet.run_until(
            found, sim_timeout_s, what=what or "/".join(sorted(types)),
            value=lambda: (value(seen[0]) if value and seen[0] is not None else seen[0]))

    def wait_heartbeat(self, sim_timeout_s: float = 10.0):
        return self.wait_message("HEARTBEAT", sim_timeout_s=sim_timeout_s,
                                 what=f"HEARTBEAT of system {self.target}")

    def mode_of(self, hb) -> str:
        return mode_name(self.autopilot, hb.custom_mode)

    def wait_mode(self, name: str, sim_timeout_s: float = 10.0):
        return self.wait_message("HEARTBEAT", lambda m: self.mode_of(m) == name, sim_timeout_s,
                                 what=f"mode {name}", value=self.mode_of)

    def wait_armed(self, sim_timeout_s: float = 10.0):
        return self.wait_message("HEARTBEAT", lambda m: m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED,
                                 sim_timeout_s, what="armed",
                                 value=lambda m: f"base_mode {m.base_mode:#x} (disarmed)")

    def wait_disarmed(self, sim_timeout_s: float = 30.0):
        return self.wait_message(
            "HEARTBEAT", lambda m: not m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED, sim_timeout_s,
            what="disarmed", value=lambda m: f"base_mode {m.base_mode:#x} (armed)")

    def wait_altitude(self, low_m: float, high_m: float, relative: bool = True,
                      sim_timeout_s: float = 60.0):
        """GLOBAL_POSITION_INT altitude (relative to home, or AMSL) in [low_m, high_m]."""
        def alt(m):
            return (m.relative_alt if relative else m.alt) / 1000.0
        return self.wait_message("GLOBAL_POSITION_INT", lambda m: low_m <= alt(m) <= high_m,
                                 sim_timeout_s, what=f"altitude in [{low_m:g}, {high_m:g}] m "
                                 f"({'relative' if relative else 'AMSL'})",
                                 value=lambda m: f"{alt(m):.2f} m")

    def wait_position(self, north_m: float, east_m: float, radius_m: float,
                      sim_timeout_s: float = 60.0):
        """LOCAL_POSITION_NED within ``radius_m`` (horizontal) of (north, east): autotest's
        wait_distance_to_location in the local frame."""
        def dist(m):
            return math.hypot(m.x - north_m, m.y - east_m)
        return self.wait_message("LOCAL_POSITION_NED", lambda m: dist(m) <= radius_m,
                                 sim_timeout_s, what=f"within {radius_m:g} m of N {north_m:g} "
                                 f"E {east_m:g}", value=lambda m: f"{dist(m):.1f} m away at "
                                 f"N {m.x:.1f} E {m.y:.1f}")

    def wait_statustext(self, text: str, regex: bool = False, check_seen: bool = False,
                        sim_timeout_s: float = 10.0) -> str:
        """A STATUSTEXT containing ``text`` (or matching it, ``regex``); ``check_seen``: one
        already received counts too."""
        match = (lambda s: re.search(text, s) is not None) if regex else (lambda s: text in s)
        if check_seen:
            self.poll()
            for s in self.texts:
                if match(s):
                    return s
        m = self.wait_message("STATUSTEXT", lambda m: match(m.text), sim_timeout_s,
                              what=f"STATUSTEXT {text!r}", value=lambda m: m.text)
        return m.text

    # -- answers (no sim time passes) --------------------------------------------------------
    def _answer(self, send, types: str, condition, what: str, attempts: int):
        """``send(attempt)`` until the frame of ``types`` for which ``condition`` holds comes back
        (frames received before are forgotten), in wall time; that frame."""
        self.drain()
        for attempt in range(attempts):
            send(attempt)
            deadline = time.monotonic() + self.answer_wall_s
            while time.monotonic() < deadline:
                self._read()
                while self.queue:
                    m = self.queue.popleft()
                    if m.get_type() == types and condition(m):
                        return m
                self._readable(min(0.05, deadline - time.monotonic()))
        raise WaitTimeout(f"no {what} after {attempts} attempt(s) of {self.answer_wall_s:g} s "
                          f"wall; sim time {self.fleet.sim_time_s:.1f} s")

    def run_cmd(self, command: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, p5=0.0, p6=0.0, p7=0.0,
                want_result: int | None = ACCEPTED, attempts: int = 3):
        """COMMAND_LONG; its COMMAND_ACK (result asserted unless ``want_result`` is None)."""
        ack = self._answer(lambda k: self.send(self.mav.command_long_encode(
            self.target, 1, command, k, p1, p2, p3, p4, p5, p6, p7)), "COMMAND_ACK",
            lambda m: m.command == command, f"COMMAND_ACK of command {command}", attempts)
        if want_result is not None and ack.result != want_result:
            raise AssertionError(f"command {command}: result {ack.result}, wanted {want_result}"
                                 f" (sim time {self.fleet.sim_time_s:.1f} s; last STATUSTEXT "
                                 f"{self.texts[-1] if self.texts else None!r})")
        return ack

    def set_parameter(self, name: str, value: float, attempts: int = 3) -> float:
        """PARAM_SET, confirmed by the PARAM_VALUE echo (the value the vehicle now has)."""
        got = self._param(self.mav.param_set_encode(self.target, 1, name.encode(), float(value), 9),
                          name, attempts)
        if not math.isclose(got, float(value), rel_tol=1e-6, abs_tol=1e-6):
            raise AssertionError(f"set_parameter {name}={value}: the vehicle has {got}")
        return got

    def get_parameter(self, name: str, attempts: int = 3) -> float:
        return self._param(self.mav.param_request_read_encode(self.target, 1, name.encode(), -1),
                           name, attempts)

    def _param(self, request, name: str, attempts: int) -> float:
        """``request`` sent until the PARAM_VALUE of ``name`` comes back; its value."""
        return self._answer(lambda k: self.send(request), "PARAM_VALUE",
                            lambda m: m.param_id == name, f"PARAM_VALUE {name}",
                            attempts).param_value

    # -- actions ---------------------------------------------------------------------------
    def change_mode(self, name: str, sim_timeout_s: float = 10.0):
        """DO_SET_MODE by the firmware's mode name, then wait for the HEARTBEAT showing it."""
        copter = self.autopilot == "ardupilot"
        modes = COPTER_MODES if copter else PX4_MODES
        if name not in modes:
            raise ValueError(f"unknown {'ArduCopter' if copter else 'PX4'} mode {name!r} "
                             f"(one of {sorted(modes)})")
        self.run_cmd(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *modes[name])
        return self.wait_mode(name, sim_timeout_s)

    def arm(self, force: bool = False, sim_timeout_s: float = 10.0):
        """autotest's arm_vehicle: arm, then the HEARTBEAT saying armed."""
        self.run_cmd(MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_MAGIC if force else 0)
        return self.wait_armed(sim_timeout_s)

    def disarm(self, force: bool = False, sim_timeout_s: float = 10.0):
        self.run_cmd(MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_MAGIC if force else 0)
        return self.wait_disarmed(sim_timeout_s)

    def takeoff(self, alt_m: float, sim_timeout_s: float = 60.0, tolerance_m: float = 1.0,
                wait: bool = True):
        """Arm if needed and climb to ``alt_m`` above home: ArduCopter in GUIDED (NAV_TAKEOFF
        param7 relative), PX4 through NAV_TAKEOFF (param7 AMSL).  ``wait=False``: return once
        the takeoff is accepted (several vehicles then climb together: ``Fleet.run_until``)."""
        if self.autopilot == "ardupilot":
            hb = self.last.get("HEARTBEAT")
            if hb is None or self.mode_of(hb) != "GUIDED":
                self.change_mode("GUIDED")
        if not (self.last.get("HEARTBEAT") and self.last["HEARTBEAT"].base_mode & 128):
            self.arm()
        p7 = alt_m if self.autopilot == "ardupilot" else self.fleet.home[2] + alt_m
        ack = self.run_cmd(MAV_CMD_NAV_TAKEOFF, p7=p7)
        if not wait:
            return ack
        return self.wait_altitude(alt_m - tolerance_m, alt_m + tolerance_m,
                                  sim_timeout_s=sim_timeout_s)

    def goto(self, north_m: float, east_m: float, alt_m: float, radius_m: float = 2.0,
             sim_timeout_s: float = 120.0, wait: bool = True):
        """DO_REPOSITION to a point of the local frame (lat/lon from the scenario's home),
        ``alt_m`` above home; wait until within ``radius_m`` (``wait=False``: the ACK only)."""
        lat, lon, amsl = ned_to_geodetic(north_m, east_m, -alt_m, *self.fleet.home)
        ack = self.run_cmd(MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, lon, amsl)
        return self.wait_position(north_m, east_m, radius_m, sim_timeout_s) if wait else ack

    def land(self, sim_timeout_s: float = 120.0, wait: bool = True):
        """NAV_LAND, then wait until the vehicle has landed and disarmed (``wait=False``: the
        ACK only)."""
        ack = self.run_cmd(MAV_CMD_NAV_LAND)
        return self.wait_disarmed(sim_timeout_s) if wait else ack

    def rtl(self):
        return self.run_cmd(MAV_CMD_NAV_RETURN_TO_LAUNCH)

    def reboot(self, sim_timeout_s: float = 30.0, want_result: int | None = ACCEPTED):
        """autotest's reboot_sitl: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN param1 1, its COMMAND_ACK
        (``want_result`` asserted; a refusal returns at once), then wait until the vehicle is
        back: a frame whose ``time_boot_ms`` is over a second behind the clock it had before
        (SYSTEM_TIME asked for with REQUEST_MESSAGE, before and after each HEARTBEAT: an
        ArduCopter streams nothing until asked).  Returns the ACK."""
        before = self._answer(self._ask_time, "SYSTEM_TIME", lambda m: True, "SYSTEM_TIME",
                              3).time_boot_ms
        ack = self.run_cmd(MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, want_result=want_result)
        if ack.result != ACCEPTED:
            return ack
        t_ack = self.fleet.sim_time_s

        def restarted(m) -> bool:
            if m.get_type() == "HEARTBEAT":     # alive: ask for its clock
                self._ask_time()
                return False
            unbooted_ms = before + 1000.0 * (self.fleet.sim_time_s - t_ack)
            return m.time_boot_ms < unbooted_ms - 1000.0
        self.wait_message(("HEARTBEAT", "SYSTEM_TIME", "ATTITUDE", "LOCAL_POSITION_NED",
                           "GLOBAL_POSITION_INT"), restarted, sim_timeout_s,
                          what=f"system {self.target} back from its reboot (time_boot_ms "
                               f"restarted)", value=lambda m: m.get_type())
        return ack

    def _ask_time(self, attempt: int = 0) -> None:
        self.send(self.mav.command_long_encode(self.target, 1, MAV_CMD_REQUEST_MESSAGE, attempt,
                                               MSG_SYSTEM_TIME, 0, 0, 0, 0, 0, 0))
