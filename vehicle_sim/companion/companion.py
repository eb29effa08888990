"""``Companion``: our fire world as the sensor source beside real autopilots (``swarmfire sense``;
docs/hil.md, "The sensing companion", says what it does and why it sits on the link).

For each vehicle k (system id k + 1 by default) the companion connects to its autopilot
(``links.AutopilotLink``) and opens a UDP port of its own (``--base-port`` + k) where the mission
layer connects instead; every frame is passed through unchanged both ways, as a companion
computer's MAVLink router passes the ground link.  Beside that it

* reads the vehicle's position: LOCAL_POSITION_NED (x north, y east), else GLOBAL_POSITION_INT
  converted with the scenario's home (``[area] home_*``); an ArduCopter (HEARTBEAT autopilot 3),
  which streams nothing until asked, is asked for the POSITION stream group (REQUEST_DATA_STREAM:
  no ACK to confuse the mission layer's command waits) while no position comes;
* runs the scenario's fire world there (``fireworld.FireWorld``) and sends, as component
  ``COMPANION_COMPID`` (191) of the vehicle's system, its HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER)
  once a wall second to both sides, and to the mission side (and ``gcs_out``) what our simulated
  vehicle sends (``vehicle_sim.sitl.sensing``): THERMAL_READING and FIRE_REPORT at
  ``sensor_rate_hz``, the fire STATUSTEXTs, and FIRE_OUT every 5 s once a fire is out;
* takes the sprayer command, MAV_CMD_DO_SET_ACTUATOR actuator 1 of set 0, seen on its way to the
  autopilot (target component 1 or 0) or addressed to component 191 (then ACKed here): > 0.5 on,
  else off, NaN unchanged.  The autopilot's own answer does not matter; the water is unlimited.
"""
from __future__ import annotations

import math
import selectors
import time
from dataclasses import InitVar, dataclass, field
from types import SimpleNamespace

import numpy as np

from vehicle_sim.companion.fireworld import FireWorld, Report
from vehicle_sim.companion.links import COMPANION_COMPID, AutopilotLink, MissionPort
from vehicle_sim.companion.safe_stop import safe_stop
from vehicle_sim.protocol import (
    MAV_AUTOPILOT_ARDUPILOTMEGA, MISSION_SYSID, SPRAY_ACTUATOR_INDEX, geodetic_to_ned, load_dialect,
    ned_to_scenario, port_of, sysid_of,
)
from vehicle_sim.protocol.intake import Intake
from vehicle_sim.protocol.loop import LoopThread
from vehicle_sim.scenario import Scenario
from vehicle_sim.sitl import sensing
from vehicle_sim.sitl.commands import MAV_CMD_DO_SET_ACTUATOR
from vehicle_sim.sitl.modes import (
    MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_STATE_ACTIVE, MAV_TYPE_ONBOARD_CONTROLLER,
)
from vehicle_sim.sitl.sensing import MAV_SEVERITY_NOTICE
from vehicle_sim.sitl.server import fire_out_text

__all__ = ["Companion", "COMPANION_COMPID"]

MAV_AUTOPILOT_INVALID = 8
MAV_DATA_STREAM_POSITION = 6
FIRE_OUT_EVERY_S = 5.0                 # as the simulator's FIRE_OUT stream
LOCAL_FRESH_WALL_S = 2.0               # GLOBAL_POSITION_INT is used only without a recent LOCAL
STALE_WALL_S = 3.0                     # no position this long: not alive in the world (MAVSDK's 3 s)
STREAM_ASK_WALL_S = 2.0                # ArduCopter without positions: ask again this often


@dataclass(eq=False)
class CompanionVehicle:
    """One vehicle's companion state; ``instance``, ``mav``, ``announced`` and ``statustext``
    are what ``vehicle_sim.sitl.sensing`` asks of a vehicle.  Each side has its own encoder, hence
    its own MAVLink sequence numbers, as an autopilot numbers each of its links: a receiver on one
    side never sees gaps left by frames that went only to the other."""
    instance: int
    sysid: int
    ap: AutopilotLink
    port: MissionPort
    gcs_out: tuple | None = None              # gets the mission side's frames too (same sequence)
    dialect: InitVar[object] = None
    autopilot: int | None = None              # HEARTBEAT.autopilot of component 1
    local_wall: float = -math.inf             # wall time of the last LOCAL_POSITION_NED
    report_wall: float = -math.inf            # wall time of the last position report
    asked_wall: float = -math.inf             # wall time streams were last asked for
    announced: dict = field(default_factory=dict)
    next_due: dict = field(default_factory=dict)    # message name -> world time due
    forwarded_up: int = 0                     # datagrams autopilot -> mission side
    forwarded_down: int = 0                   # datagrams mission side -> autopilot
    tx: int = 0                               # frames of our own sent
    spray_commands: int = 0
    cmd_mav: object = field(default=None, repr=False)   # the safe stop's encoder (safe_stop.py)
    stop_acks: dict | None = None             # the safe stop's COMMAND_ACKs: command -> result

    def __post_init__(self, dialect) -> None:
        ids = dict(srcSystem=self.sysid, srcComponent=COMPANION_COMPID)
        self.mav = dialect.MAVLink(SimpleNamespace(write=self._to_mission), **ids)  # and gcs_out's
        self.ap_mav = dialect.MAVLink(SimpleNamespace(write=self._to_autopilot), **ids)
        self.ap_intake = Intake(dialect, src_system=self.sysid, src_component=COMPANION_COMPID)
        self.gcs_intake = Intake(dialect, src_system=self.sysid, src_component=COMPANION_COMPID)

    def _to_mission(self, buf: bytes) -> None:
        self.tx += 1
        self.port.send(buf)
        if self.gcs_out is not None:
            self.port.send_to(buf, self.gcs_out)

    def _to_autopilot(self, buf: bytes) -> None:
        self.tx += 1
        self.ap.send(buf)

    def statustext(self, severity: int, text: str, **_) -> None:
        self.mav.send(self.mav.statustext_encode(severity, text.encode("ascii", "replace")[:50]))


class Companion(LoopThread):
    THREAD_NAME = "swarmfire-sense"

    def __init__(self, scenario: Scenario, masters: list[str], *, seed: int = 1,
                 base_port: int, bind: str = "127.0.0.1", sysids: list[int] | None = None,
                 sensor_rate_hz: float = 1.0, stream_rate_hz: float = 10.0, dialect=None,
                 gcs_out: tuple[str, int] | None = None):
        n = len(masters)
        if n < 1:
            raise ValueError("the companion needs at least one autopilot URL")
        for option, hz in (("--sensor-rate", sensor_rate_hz), ("--stream-rate", stream_rate_hz)):
            if not (hz > 0 and math.isfinite(hz)):
                raise ValueError(f"{option} must be a positive number, got {hz}")
        sysids = [sysid_of(i) for i in range(n)] if sysids is None else list(sysids)
        if len(sysids) != n or len(set(sysids)) != n or not all(1 <= s <= 250 for s in sysids):
            raise ValueError(f"system ids must be {n} distinct values in 1..250, got {sysids}")
        self.dialect = dialect if dialect is not None else load_dialect()
        self.fw = FireWorld(scenario, n, seed)
        self.world = self.fw.world       # (sensing reads sim.world, sim.obs and sim.t)
        self.physics = self.fw.physics
        area = scenario.section("area")
        self.home = (area.float("home_lat_deg", lo=-90, hi=90),
                     area.float("home_lon_deg", lo=-180, hi=180), area.float("home_alt_m"))
        self.sensor_iv_s = 1.0 / float(sensor_rate_hz)
        self.stream_rate_hz = float(stream_rate_hz)
        self.gcs_out = gcs_out           # a ground station that gets the mission side's frames
        self.tcp: list[CompanionVehicle] = []    # autopilots over TCP: no selector watches them
        self._out_announced: set[int] = set()
        super().__init__()
        self._sel = selectors.DefaultSelector()
        self.vehicles: list[CompanionVehicle] = []
        try:
            for i, (url, sid) in enumerate(zip(masters, sysids)):
                ap = AutopilotLink(url)
                cv = CompanionVehicle(i, sid, ap, MissionPort(bind, port_of(i, base_port)), gcs_out,
                                      self.dialect)
                self.vehicles.append(cv)
                self._sel.register(cv.port.sock, selectors.EVENT_READ, (cv, "port"))
                if cv.ap.kind == "tcp":
                    self.tcp.append(cv)
                else:
                    self._sel.register(cv.ap.sock, selectors.EVENT_READ, (cv, "ap"))
        except OSError:
            self.close()
            raise

    # -- what vehicle_sim.sitl.sensing asks of its ``sim`` ----------------------------------
    @property
    def obs(self):
        return self.fw.obs

    @property
    def t(self) -> float:
        return self.fw.t

    def time_boot_ms(self) -> int:
        return self.fw.time_boot_ms() & 0xFFFFFFFF

    def tick_number(self) -> int:
        return 0

    # -- the loop (start / stop / with: LoopThread) ---------------------------------------------
    def close(self) -> None:
        self.stop()
        for cv in self.vehicles:
            cv.port.close()
            cv.ap.close()
        self.vehicles = []

    def run(self, duration_wall_s: float | None = None) -> None:
        wall0 = next_second = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if duration_wall_s is not None and now - wall0 >= duration_wall_s:
                break
            self.poll(0.05)
            now = time.monotonic()
            if now >= next_second:
                next_second = now + 1.0
                self._every_wall_second(now)
            self._advance(now)

    def _every_wall_second(self, now: float) -> None:
        for cv in self.vehicles:
            beat = cv.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                           MAV_STATE_ACTIVE)
            cv.mav.send(beat)               # each side through its own encoder
            cv.ap_mav.send(beat)
            self._ask_streams(cv, now)

    def _ask_streams(self, cv: CompanionVehicle, now: float) -> None:
        """ArduCopter streams nothing on a new link until asked (GCS_Common.cpp, SRx_* = 0):
        the POSITION group (LOCAL_POSITION_NED, GLOBAL_POSITION_INT) while no position comes."""
        if cv.autopilot != MAV_AUTOPILOT_ARDUPILOTMEGA or now - cv.report_wall < STREAM_ASK_WALL_S \
                or now - cv.asked_wall < STREAM_ASK_WALL_S:
            return
        cv.asked_wall = now
        cv.ap_mav.send(cv.ap_mav.request_data_stream_encode(
            cv.sysid, 1, MAV_DATA_STREAM_POSITION, int(round(self.stream_rate_hz)), 1))

    def poll(self, timeout: float, mission_side: bool = True) -> None:
        """Read what came, waiting up to ``timeout`` s (0.01 with TCP autopilots, read every
        call); ``mission_side`` False: the autopilots' side only (the safe stop: the mission
        layer's traffic is no longer passed on)."""
        for key, _ in self._sel.select(min(timeout, 0.01) if self.tcp else timeout):
            cv, side = key.data
            if side == "ap":
                self._from_autopilot(cv)
            elif mission_side:
                self._from_mission(cv)
        for cv in self.tcp:
            self._from_autopilot(cv)

    def safe_stop(self) -> dict:
        """Sprayers off (the world's and the autopilots'), confirmed, then Hold (safe_stop.py)."""
        return safe_stop(self)

    # -- the autopilot's side ------------------------------------------------------------------
    def _from_autopilot(self, cv: CompanionVehicle) -> None:
        now = time.monotonic()
        for data in cv.ap.recv():
            cv.port.send(data)              # passed on unchanged
            cv.forwarded_up += 1
            for m in cv.ap_intake.parse(data):
                if m.get_srcSystem() != cv.sysid or m.get_srcComponent() != 1:
                    continue
                name = m.get_type()
                if name == "COMMAND_ACK" and cv.stop_acks is not None and \
                        m.target_system == MISSION_SYSID and m.target_component == COMPANION_COMPID:
                    cv.stop_acks[int(m.command)] = int(m.result)
                elif name == "HEARTBEAT":
                    cv.autopilot = int(m.autopilot)
                elif name == "LOCAL_POSITION_NED":
                    self._report(cv, int(m.time_boot_ms), ned_to_scenario(m.x, m.y)[:2],
                                 ned_to_scenario(m.vx, m.vy)[:2], now)
                    cv.local_wall = now
                elif name == "GLOBAL_POSITION_INT" and now - cv.local_wall > LOCAL_FRESH_WALL_S:
                    n, e, _ = geodetic_to_ned(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, *self.home)
                    self._report(cv, int(m.time_boot_ms), ned_to_scenario(n, e)[:2],
                                 ned_to_scenario(m.vx / 100.0, m.vy / 100.0)[:2], now)

    def _report(self, cv, t_ms: int, p, v, now: float) -> None:
        if not all(math.isfinite(c) for c in (*p, *v)):
            return
        self.fw.report(cv.instance, Report(t_ms, tuple(map(float, p)), tuple(map(float, v))))
        cv.report_wall = now

    # -- the mission layer's side -----------------------------------------------------------------
    def _from_mission(self, cv: CompanionVehicle) -> None:
        for data, addr, new in cv.port.recv():
            cv.ap.send(data)                # passed on unchanged
            cv.forwarded_down += 1
            if new and self._out_announced:
                self._tell_out(cv, self._out_announced)
            for m in cv.gcs_intake.parse(data):
                if m.get_type() in ("COMMAND_LONG", "COMMAND_INT") and m.command == MAV_CMD_DO_SET_ACTUATOR:
                    self._spray_command(cv, m)

    def _spray_command(self, cv: CompanionVehicle, m) -> None:
        if m.target_system not in (0, cv.sysid) or m.target_component not in (0, 1, COMPANION_COMPID):
            return
        ok = not math.isfinite(m.param7) or int(m.param7) == 0         # actuator set 0
        value = getattr(m, f"param{SPRAY_ACTUATOR_INDEX}")
        if ok and math.isfinite(value):
            self.fw.set_spray(cv.instance, value > 0.5)
            cv.spray_commands += 1
        if m.target_component == COMPANION_COMPID:       # addressed to us: we answer it
            cv.mav.send(cv.mav.command_ack_encode(
                m.command, MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED, 0, 0,
                m.get_srcSystem(), m.get_srcComponent()))

    def _tell_out(self, cv: CompanionVehicle, fires) -> None:
        """The ``FIRE j OUT`` STATUSTEXT of each of ``fires``, then their FIRE_OUT (also how a new
        station learns which fires are already out, as the simulator tells it)."""
        f = self.fw.world.fires
        for j in sorted(fires):
            cv.statustext(MAV_SEVERITY_NOTICE, fire_out_text(j, self._out_s(f, j), float(f.peak_area[j])))
        for msg in self._fire_out_msgs(cv, fires):
            cv.mav.send(msg)

    # -- the world -------------------------------------------------------------------------------
    def _advance(self, now: float) -> None:
        fw = self.fw
        if not fw.try_start():
            return
        live = np.array([now - cv.report_wall <= STALE_WALL_S for cv in self.vehicles])
        while fw.due(live):
            self._after_step(fw.step(live))

    def _out_s(self, f, j: int) -> float:
        """A fire's out time on the autopilots' clock (the mission layer's time)."""
        return self.fw.t0_ms / 1000.0 + float(f.out_time[j])

    def _fire_out_msgs(self, cv, fires=None):
        f = self.fw.world.fires
        return [cv.mav.fire_out_encode(self.time_boot_ms(), j,
                                       int(round(self._out_s(f, j) * 1000.0)), float(f.peak_area[j]))
                for j in sorted(self._out_announced if fires is None else fires)]

    def _after_step(self, obs) -> None:
        for j in map(int, np.flatnonzero(~self.fw.world.fires.burning)):
            if j not in self._out_announced:
                self._out_announced.add(j)
                for cv in self.vehicles:
                    self._tell_out(cv, (j,))
        t = self.fw.t
        seeing = (obs.P > self.physics.gamma).any(axis=1)
        for cv in self.vehicles:
            if not cv.port.peers and self.gcs_out is None:
                continue
            if seeing[cv.instance]:
                sensing.announce(self, cv)
            for name, build, iv in (("THERMAL_READING", sensing.thermal_reading, self.sensor_iv_s),
                                    ("FIRE_REPORT", sensing.fire_reports, self.sensor_iv_s),
                                    ("FIRE_OUT", Companion._fire_out_msgs, FIRE_OUT_EVERY_S)):
                due = cv.next_due.get(name, 0.0)
                if t + 1e-9 < due:
                    continue
                for msg in build(self, cv):
                    cv.mav.send(msg)
                due += iv
                cv.next_due[name] = due if due > t else t + iv

    def endpoints(self) -> list[dict]:
        return [{"instance": cv.instance, "sysid": cv.sysid, "autopilot_url": cv.ap.url,
                 "port": cv.port.port} for cv in self.vehicles]

    def counts(self) -> dict:
        return {"world_steps": self.fw.steps, "world_t_s": round(self.fw.t, 3),
                "fires_out": sorted(self._out_announced),
                "forwarded_up": sum(cv.forwarded_up for cv in self.vehicles),
                "forwarded_down": sum(cv.forwarded_down for cv in self.vehicles),
                "frames_sent": sum(cv.tx for cv in self.vehicles),
                "spray_commands": sum(cv.spray_commands for cv in self.vehicles)}

